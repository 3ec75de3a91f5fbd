"""IK reaches sampled table targets within 1 mm and 1 degree, and says so when it cannot."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import pytest

from eval.trial.ik import ArmIK, IKConfig
from eval.trial.sampling import reachable_position
from graspgen.grasp import gripper_frame
from mjcf import library, scene
from mjcf.arm import HOME, JOINT_NAMES, JOINT_SPEED
from mjcf.cell import TABLE


@pytest.fixture(scope="module")
def arm():
    built = scene.build_scene(library.resolve("tube"))
    return built, ArmIK(built.model)


def _palm_pose(built: scene.Scene, qpos: np.ndarray, q_arm: np.ndarray):
    data = mujoco.MjData(built.model)
    data.qpos[:] = qpos
    data.qpos[:6] = q_arm
    mujoco.mj_kinematics(built.model, data)
    site = data.site("palm")
    return site.xpos.copy(), site.xmat.reshape(3, 3).copy()


@pytest.mark.parametrize("seed", range(6))
def test_sampled_top_and_side_targets_are_reached_within_tolerance(arm, seed):
    built, ik = arm
    rng = np.random.default_rng(seed)
    start = built.home_data().qpos.copy()
    xy = np.array(reachable_position(rng, built.cell))
    yaw = rng.uniform(-np.pi, np.pi)
    targets = [
        (
            np.r_[xy, 0.03 + 0.115],
            gripper_frame(np.array([0, 0, -1.0]), np.r_[np.cos(yaw), np.sin(yaw), 0]),
        ),
    ]
    radial = np.r_[xy / np.linalg.norm(xy), 0.0]
    if np.linalg.norm(xy) > 0.5:  # side grasps need room between the robot and the object
        targets.append(
            (np.r_[xy, 0.1] - 0.115 * radial, gripper_frame(radial, np.cross(radial, [0, 0, 1])))
        )
    for position, rotation in targets:
        result = ik.solve(position, rotation, start)
        assert result.converged
        reached, frame = _palm_pose(built, start, result.q)
        assert np.linalg.norm(reached - position) <= 1e-3
        angle = np.degrees(np.arccos(np.clip((np.trace(frame.T @ rotation) - 1) / 2, -1, 1)))
        assert angle <= 1.0


def test_unreachable_targets_are_reported(arm):
    built, ik = arm
    start = built.home_data().qpos.copy()
    down = gripper_frame(np.array([0, 0, -1.0]), np.array([1.0, 0, 0]))
    far = ik.solve(np.array([1.4, 0.0, 0.3]), down, start)
    assert not far.converged and far.position_error > 0.1
    # The palm 5 cm into the table: the arm can get there, but not without striking the table.
    into_table = ik.solve(np.array([0.55, 0.0, -0.05]), down, start)
    assert not into_table.converged


def test_a_stuck_descent_stops_at_the_stall_limit_not_the_iteration_cap(arm):
    built, _ = arm
    ik = ArmIK(built.model, config=IKConfig(stall_iterations=25, max_iterations=300))
    start = built.home_data().qpos.copy()
    down = gripper_frame(np.array([0, 0, -1.0]), np.array([1.0, 0, 0]))
    # 1.4 m out is beyond the UR5's 0.85 m reach: the error stops falling once the arm is
    # stretched, and each seed then gives up 25 steps after its last 1 percent gain.
    far = ik._descend(np.array([1.4, 0.0, 0.3]), down, start)
    assert not far.converged
    assert far.iterations < 300
    assert far.position_error > 0.5


def test_a_start_outside_the_joint_limits_gives_way_to_the_canonical_seeds(arm):
    built, ik = arm
    start = built.home_data().qpos.copy()
    start[:6] = built.model.jnt_range[:6, 1] + 0.3  # every arm joint past its upper limit
    down = gripper_frame(np.array([0, 0, -1.0]), np.array([1.0, 0, 0]))
    target = np.array([0.55, 0.0, 0.12])
    # The limit bounds cross (lower above upper): the QP has no step, as mink.solve_ik would say.
    stuck = ik._descend(target, down, start)
    assert not stuck.converged and stuck.iterations == 0
    assert np.array_equal(stuck.q, start[:6])
    reached = ik.solve(target, down, start)
    assert reached.converged and reached.position_error <= ik.config.position_tolerance


def test_a_target_with_the_palm_in_the_table_is_given_up_near_it_after_one_seed(arm, monkeypatch):
    built, ik = arm
    ik = ArmIK(built.model)
    start = built.home_data().qpos.copy()
    down = gripper_frame(np.array([0, 0, -1.0]), np.array([1.0, 0, 0]))
    assert ik.solve(np.array([0.55, 0.0, 0.12]), down, start).converged
    palm_over_site = 0.12 - min(ik._table_distances(ik._palm))  # palm bottom to site height
    # The palm 1 cm into the table: the descent comes within 1 cm and is held there by the
    # table; the palm's pose is the target's, so no other seed is tried.
    descents = []
    monkeypatch.setattr(ik, "_descend", lambda *a: descents.append(ArmIK._descend(ik, *a))
                        or descents[-1])  # fmt: skip
    low = ik.solve(np.array([0.55, 0.0, palm_over_site - 0.01]), down, start)
    assert not low.converged
    assert 1e-3 < low.position_error <= ik.config.near_distance
    assert len(descents) == 1 and low.iterations < ik.config.max_iterations


def _mink_step(ik: ArmIK, qpos: np.ndarray) -> np.ndarray:
    """The arm's displacement from mink.solve_ik itself: the full-model QP with every DoF but
    the arm's frozen by equality rows, the configuration and velocity limits on all joints."""
    model, cfg = ik.model, ik.config
    configuration = mink.Configuration(model, qpos.copy())
    arm = [int(model.joint(n).dofadr[0]) for n in JOINT_NAMES]
    posture_cost = np.zeros(model.nv)
    posture_cost[arm] = cfg.posture_cost
    posture = mink.PostureTask(model, cost=posture_cost)
    home = qpos.copy()
    home[:6] = HOME
    posture.set_target(home)
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, dict.fromkeys(JOINT_NAMES, JOINT_SPEED)),
        mink.CollisionAvoidanceLimit(
            model,
            geom_pairs=[(ik._guarded, [TABLE])],
            minimum_distance_from_collisions=cfg.table_clearance,
            collision_detection_distance=0.05,
        ),
    ]
    frozen = mink.DofFreezingTask(model, dof_indices=[i for i in range(model.nv) if i not in arm])
    velocity = mink.solve_ik(
        configuration, [ik._frame, posture], cfg.step, solver="daqp", damping=1e-4,
        limits=limits, constraints=[frozen],
    )  # fmt: skip
    return velocity[arm] * cfg.step


@pytest.fixture(scope="module")
def held_by_table(arm):
    """Arm angles where the table holds the palm back from a target 5.5 cm below its reach."""
    built, ik = arm
    down = gripper_frame(np.array([0, 0, -1.0]), np.array([1.0, 0, 0]))
    held = ik._descend(np.array([0.55, 0.0, 0.0]), down, built.home_data().qpos.copy())
    assert not held.converged
    return held.q


@pytest.mark.parametrize("at_table", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_each_step_is_the_step_mink_solves_on_the_whole_model(arm, held_by_table, seed, at_table):
    built, ik = arm
    rng = np.random.default_rng(seed)
    qpos = built.home_data().qpos.copy()
    down = gripper_frame(np.array([0, 0, -1.0]), np.array([1.0, 0, 0]))
    if at_table:  # the table's row binds: the target pulls the palm further in
        qpos[:6] = held_by_table + rng.normal(0, 0.003, 6)
        target = np.r_[rng.uniform(0.5, 0.6), rng.uniform(-0.05, 0.05), rng.uniform(-0.03, 0.01)]
    else:  # wrist down, well above the table: joint and velocity limits alone
        qpos[:6] = np.array([0.0, -1.3, 1.6, -1.87, -np.pi / 2, 0.0]) + rng.normal(0, 0.25, 6)
        target = np.r_[rng.uniform(0.4, 0.7), rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.3)]
    ik._frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(down), target))
    ik._configuration.data.qpos[:] = qpos
    ik._forward()
    expected = _mink_step(ik, qpos)
    step = ik._arm_step()
    np.testing.assert_allclose(step, expected, atol=1e-9, rtol=1e-6)
    table = ik._table_limit.compute_qp_inequalities(ik._configuration, ik.config.step)
    near = np.isfinite(table.h)
    slack = table.h[near] - table.G[near][:, ik._arm_dofs] @ step
    assert (near.any() and slack.min() < 1e-9) == at_table
    if not at_table:  # far from the target: a joint moves at its speed limit
        assert np.abs(step).max() == pytest.approx(JOINT_SPEED * ik.config.step)
