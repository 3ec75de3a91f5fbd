"""The classifier on real rollouts of scripted trials: each outcome class from its cause."""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np
import pytest
from mujoco import rollout

import graspgen
from eval.backends import Batch, initial_state
from eval.backends.cpu import CpuBackend
from eval.config import RunConfig
from eval.trial.ik import ArmIK
from eval.trial.protocol import (
    CHECKPOINTS,
    ProtocolConfig,
    UnreachableError,
    build_plan,
    plan_waypoints,
)
from eval.trial.render import DepthCamera
from eval.trial.verdict import Checkpoint, classify, read_checkpoints
from mjcf import library, poses, scene

PROTOCOL = ProtocolConfig()


@dataclasses.dataclass
class Trial:
    built: scene.Scene
    data: mujoco.MjData
    grasp: graspgen.Grasp
    ik: ArmIK


@pytest.fixture(scope="module")
def lying_tube():
    """A lying tube and the denoun grasp of its rendered view, in the parallel-jaw cell."""
    asset = library.resolve("tube")
    built = scene.build_scene(asset, "parallel")
    data = built.home_data()
    built.place_object(data, poses.stable_poses(asset)[0], (0.6, 0.05), 0.4)
    with DepthCamera(built.model) as camera:
        points = camera.view(data).points
    grasp = graspgen.plan(points, "denoun", RunConfig().grasp_config(built.gripper))
    return Trial(built, data, grasp, ArmIK(built.model))


def _plan(trial: Trial, grasp: graspgen.Grasp, protocol: ProtocolConfig = PROTOCOL):
    model = trial.built.model
    waypoints = plan_waypoints(trial.ik, grasp, trial.data.qpos, protocol)
    return build_plan(
        waypoints, model.opt.timestep, model.nu, model.actuator("gripper").id, protocol
    )


def _checkpoints(model: mujoco.MjModel, rows: np.ndarray):
    return read_checkpoints(model, ("touch_left", "touch_right"), rows)


def _verdict(trial: Trial, plan, state: np.ndarray | None = None) -> str:
    model = trial.built.model
    batch = Batch(
        models=[model],
        initial_states=(initial_state(model, trial.data) if state is None else state)[None],
        controls=[plan.controls],
        checkpoints=plan.checkpoints[None],
    )
    sensors = CpuBackend(workers=1).run(batch)[0]
    return classify(_checkpoints(model, sensors), trial.built.cell.table_top, PROTOCOL)


def _verdict_with_friction_from(trial: Trial, plan, checkpoint: str, scale: float) -> str:
    """Rolls out to ``checkpoint``, then goes on with every friction of the object's contacts
    cut to ``scale`` times the tube's (a grasp coming loose from then on)."""
    model = trial.built.model
    split = int(plan.checkpoints[CHECKPOINTS.index(checkpoint)])
    start = initial_state(model, trial.data)[None]
    states, first = rollout.rollout(model, mujoco.MjData(model), start, plan.controls[None, :split])
    slippery = copy.copy(model)
    slippery.geom_friction[:, 0] = np.minimum(slippery.geom_friction[:, 0], 0.6 * scale)
    _, second = rollout.rollout(
        slippery, mujoco.MjData(slippery), states[:, -1], plan.controls[None, split:]
    )
    sensors = np.concatenate([first[0], second[0]])[plan.checkpoints]
    return classify(_checkpoints(model, sensors), trial.built.cell.table_top, PROTOCOL)


def test_firm_grasp_is_a_success(lying_tube):
    assert _verdict(lying_tube, _plan(lying_tube, lying_tube.grasp)) == "success"


def test_empty_gripper_is_a_failed_attempt(lying_tube):
    beside = np.array([0.0, 0.12, 0.0])  # the fingers close on air 12 cm from the tube
    grasp = dataclasses.replace(
        lying_tube.grasp,
        position=lying_tube.grasp.position + beside,
        pregrasp=lying_tube.grasp.pregrasp + beside,
    )
    assert _verdict(lying_tube, _plan(lying_tube, grasp)) == "failed_attempt"


def test_object_sliding_out_during_the_hold_is_unstable(lying_tube):
    plan = _plan(lying_tube, lying_tube.grasp)
    # No friction at all from the transport on: the jaws' squeeze no longer holds the tube up.
    # (The jaws close at once and press the tube's hull edges in: even half of the friction
    # that balances its weight, 0.6 x 0.01, still holds it through the hold and the shake.)
    assert _verdict_with_friction_from(lying_tube, plan, "moved", 0.0) == "unstable"
    assert _verdict_with_friction_from(lying_tube, plan, "moved", 1.0) == "success"


def test_object_coming_loose_in_the_shake_is_dropped(lying_tube):
    plan = _plan(lying_tube, lying_tube.grasp)
    assert _verdict_with_friction_from(lying_tube, plan, "held", 0.001) == "dropped"


@pytest.mark.parametrize(("effort", "hold", "kept"), [(0.5, 0.13, 0.13), (0.5, 0.8, 0.5)])
def test_the_gripper_closes_at_its_effort_and_then_holds_at_most_that(
    lying_tube, effort, hold, kept
):
    protocol = dataclasses.replace(PROTOCOL, close_effort=effort, hold_force=hold)
    plan = _plan(lying_tube, lying_tube.grasp, protocol)
    grip = plan.controls[:, lying_tube.built.model.actuator("gripper").id]
    closed = int(plan.checkpoints[CHECKPOINTS.index("closed")])
    assert grip.max() == pytest.approx(effort)
    np.testing.assert_allclose(grip[closed:], kept)  # libezgripper: min(TORQUE_HOLD, effort)


def test_nan_state_is_a_sim_error(lying_tube):
    model = lying_tube.built.model
    state = initial_state(model, lying_tube.data)
    state[1 + model.nq + model.joint(scene.OBJECT_JOINT).dofadr[0]] = np.nan  # object velocity
    assert _verdict(lying_tube, _plan(lying_tube, lying_tube.grasp), state) == "sim_error"


def test_the_first_failed_check_settles_the_outcome_whatever_follows():
    def point(z: float, touch: float = 1.0) -> Checkpoint:  # the TCP 2 cm above the object
        above = np.array([0.5, 0.0, z + 0.02])
        return Checkpoint(np.array([0.5, 0.0, z]), above, np.full(2, touch))

    up, down, lost = point(0.3), point(0.02), point(np.nan, np.nan)
    gone = point(1e6)  # far out of the cell: numerically, not physically
    start = [point(0.02), point(0.02)]  # start and closed: on the table
    assert classify([*start, up, up, up], 0.0, PROTOCOL) == "success"
    # after a failed check, a stopped trial's NaN or a later divergence is not read
    assert classify([*start, down, lost, lost], 0.0, PROTOCOL) == "failed_attempt"
    assert classify([*start, down, gone, up], 0.0, PROTOCOL) == "failed_attempt"
    assert classify([*start, up, down, lost], 0.0, PROTOCOL) == "unstable"
    assert classify([*start, up, up, down], 0.0, PROTOCOL) == "dropped"
    # up to the check that decides, a NaN or a divergence is a sim_error
    assert classify([start[0], lost, up, up, up], 0.0, PROTOCOL) == "sim_error"
    assert classify([*start, up, gone, down], 0.0, PROTOCOL) == "sim_error"
    assert classify([*start, up, up, lost], 0.0, PROTOCOL) == "sim_error"


def test_out_of_reach_grasp_is_unreachable(lying_tube):
    far = np.array([1.5, 0.0, 0.0])
    grasp = dataclasses.replace(
        lying_tube.grasp,
        position=lying_tube.grasp.position + far,
        pregrasp=lying_tube.grasp.pregrasp + far,
    )
    with pytest.raises(UnreachableError, match="pregrasp"):
        _plan(lying_tube, grasp)


def test_plan_respects_the_joint_speed_limit_and_marks_the_phases(lying_tube):
    plan = _plan(lying_tube, lying_tube.grasp)
    dt = lying_tube.built.model.opt.timestep
    speeds = np.abs(np.diff(plan.controls[:, :6], axis=0)) / dt
    assert speeds.max() <= np.pi + 1e-9
    assert (
        list(plan.checkpoints) == sorted(plan.checkpoints)
        and plan.checkpoints[-1] == len(plan.controls) - 1
    )
    gripper = plan.controls[:, lying_tube.built.model.actuator("gripper").id]
    assert gripper[0] == 0.0 and gripper[plan.checkpoints[1]] == pytest.approx(1.0)
    held = plan.checkpoints[CHECKPOINTS.index("held")]
    hold_steps = round(PROTOCOL.hold_time / dt)
    assert np.ptp(plan.controls[held - hold_steps + 1 : held + 1, :6], axis=0).max() < 1e-12
