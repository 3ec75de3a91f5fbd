"""Both grippers: the EZGripper Gen2 against its lab's published description and its servo's
data sheet, closing under the one actuator, the underactuated wrap, and the parallel jaw."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjcf import grippers, library, scene
from mjcf.grippers.ezgripper import EZ_APERTURE, EZ_FINGER_LENGTH
from mjcf.grippers.parallel_jaw import PJ_STROKE

# The lab's description (ARQ-CRISP/EZGripper, ezgripper_dual_gen2_articulated.urdf.xacro) and
# the Gen2 meshes: palm link -> knuckles 0.072569 m, knuckles +-0.03 m, L1 0.052 m, joints
# 0 .. 1.94 rad, eg_manipulator 0.083 m; L2 mesh 0.0574 m past its joint; masses 0.3 / 0.025 kg.
KNUCKLE_DEPTH, KNUCKLE_SPAN, L1, L2, RANGE, MANIPULATOR = 0.072569, 0.03, 0.052, 0.0574, 1.94, 0.083


@pytest.fixture(scope="module", params=sorted(grippers.GRIPPERS))
def free_gripper(request):
    """A scene with the object far away, so the fingers close on nothing."""
    built = scene.build_scene(library.resolve("tube"), request.param)
    data = built.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]
    mujoco.mj_forward(built.model, data)
    return built, data


@pytest.fixture(scope="module")
def ezgripper():
    built = scene.build_scene(library.resolve("tube"), "ezgripper")
    data = built.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]
    mujoco.mj_forward(built.model, data)
    return built, data


def _in_palm(data: mujoco.MjData, point: np.ndarray) -> np.ndarray:
    palm = data.site("palm")
    return palm.xmat.reshape(3, 3).T @ (np.asarray(point) - palm.xpos)


def test_tool_points_lie_on_the_approach_axis(free_gripper):
    built, data = free_gripper
    flange = data.body("flange").xmat.reshape(3, 3)
    np.testing.assert_allclose(data.site("palm").xmat.reshape(3, 3), flange, atol=1e-12)
    for site in built.gripper.tool_points.values():
        local = _in_palm(data, data.site(site).xpos)
        np.testing.assert_allclose(local[:2], 0.0, atol=1e-12)
        assert local[2] >= 0.0
    assert (
        built.gripper.tool_site("default")
        == built.gripper.tool_points[built.gripper.default_tool_point]
    )


def test_ezgripper_frames_are_the_labs(ezgripper):
    built, data = ezgripper
    for side, sign in (("left", 1.0), ("right", -1.0)):
        knuckle = _in_palm(data, data.body(f"{side}_proximal").xpos)
        np.testing.assert_allclose(knuckle, [sign * KNUCKLE_SPAN, 0.0, KNUCKLE_DEPTH], atol=1e-9)
        # at joint zero the fingers lie flat open, sideways: L1's end 0.052 m further out
        joint = _in_palm(data, data.body(f"{side}_distal").xpos)
        expected = [sign * (KNUCKLE_SPAN + L1), 0.0, KNUCKLE_DEPTH]
        np.testing.assert_allclose(joint, expected, atol=1e-9)
        for link in ("proximal", "distal"):
            np.testing.assert_allclose(built.model.joint(f"{side}_{link}_joint").range[0], 0.0)
        np.testing.assert_allclose(built.model.joint(f"{side}_proximal_joint").range, [0, RANGE])
    local = _in_palm(data, data.site("eg_manipulator").xpos)
    np.testing.assert_allclose(local, [0.0, 0.0, MANIPULATOR], atol=1e-12)
    masses = {g: built.model.body(g).mass[0] for g in ("palm_body", "left_proximal")}
    assert masses == pytest.approx({"palm_body": 0.3, "left_proximal": 0.025})
    assert built.model.body("left_distal").mass[0] == pytest.approx(0.025)


def test_straight_fingertips_reach_the_fingertips_site(ezgripper):
    built, data = ezgripper
    data = mujoco.MjData(built.model)
    data.qpos[:] = ezgripper[1].qpos
    for side in ("left", "right"):
        data.joint(f"{side}_proximal_joint").qpos = np.pi / 2  # fingers along the approach
    mujoco.mj_forward(built.model, data)
    tip = built.model.geom("left_distal_tip_geom")
    end = data.geom("left_distal_tip_geom").xpos + data.geom("left_distal_tip_geom").xmat.reshape(
        3, 3
    ) @ [tip.size[0], 0, 0]
    local = _in_palm(data, end)
    assert local[2] == pytest.approx(KNUCKLE_DEPTH + L1 + L2, abs=1e-9)
    assert _in_palm(data, data.site("fingertips").xpos)[2] == pytest.approx(local[2])


def test_driver_aperture_and_finger_length():
    # ezgripper.py (43d4dd8): finger_length = -14.25 / (cos(1.94) - 1) cm
    assert EZ_APERTURE == 0.1425
    assert pytest.approx(0.104712, abs=1e-6) == EZ_FINGER_LENGTH


def test_closing_torque_comes_from_the_mx64_stall_torque(ezgripper):
    built, data = ezgripper
    data = mujoco.MjData(built.model)
    data.qpos[:] = ezgripper[1].qpos
    data.act[built.model.actuator("gripper").actadr[0]] = 1.0  # full effort, fingers at rest
    mujoco.mj_forward(built.model, data)
    # 6.0 N m stall x 800/1023 (TORQUE_MAX) x (2500/4096 turn over 1.94 rad) / 2 knuckles
    expected = 6.0 * 800 / 1023 * (2500 / 4096 * 2 * np.pi / 1.94) / 2
    knuckle = built.model.joint("left_proximal_joint").dofadr[0]
    distal = built.model.joint("left_distal_joint").dofadr[0]
    assert data.qfrc_actuator[knuckle] == pytest.approx(expected, rel=1e-9)
    assert data.qfrc_actuator[distal] == pytest.approx(expected * 2 / 3, rel=1e-9)
    assert expected == pytest.approx(4.638, abs=1e-3)


def _pad_gap(data: mujoco.MjData) -> float:
    return float(np.linalg.norm(data.site("left_pad").xpos - data.site("right_pad").xpos))


def test_control_one_closes_and_zero_lets_it_open(free_gripper):
    built, data = free_gripper
    model = built.model
    data = mujoco.MjData(model)
    data.qpos[:] = free_gripper[1].qpos
    data.ctrl[:6] = data.qpos[:6]
    mujoco.mj_forward(model, data)
    open_gap = _pad_gap(data)
    data.actuator("gripper").ctrl = 1.0
    for _ in range(1000):  # 2 s
        mujoco.mj_step(model, data)
    closed_gap = _pad_gap(data)
    data.actuator("gripper").ctrl = 0.0
    for _ in range(1500):
        mujoco.mj_step(model, data)
    assert closed_gap < 0.5 * open_gap
    if built.gripper.name == "parallel":  # its servo drives the jaws open
        assert _pad_gap(data) == pytest.approx(open_gap, abs=0.01)
    else:  # the tendon only pulls: the springs open the fingers, against the idle motor
        assert _pad_gap(data) > closed_gap + 0.02


def test_ezgripper_proximal_links_lead_and_distal_links_wrap_once_stopped(ezgripper):
    built, _ = ezgripper
    model, data = built.model, built.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]
    proximal, distal = data.joint("left_proximal_joint"), data.joint("left_distal_joint")
    swinging = []
    for step in range(1500):  # control ramped to full over 1 s, then held
        data.actuator("gripper").ctrl = min(1.0, step / 500)
        mujoco.mj_step(model, data)
        if proximal.qpos[0] < 1.5 and len(swinging) == step:  # until it first reaches 1.5 rad
            swinging.append(distal.qpos[0])
            other = data.joint("right_proximal_joint").qpos[0]
            assert proximal.qpos[0] == pytest.approx(other, abs=1e-6)  # one tendon, both alike
    # moving freely the tendon's tension stays low: the distal link stays straight
    assert max(swinging) < 0.1
    # stopped (its joint limit, then the other finger), the proximal link lets the tension rise:
    # the distal one wraps
    assert len(swinging) < 1500 and distal.qpos[0] > 0.5


def test_parallel_jaws_move_together():
    built = scene.build_scene(library.resolve("tube"), "parallel")
    model, data = built.model, built.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]
    data.actuator("gripper").ctrl = 0.6
    for _ in range(500):
        mujoco.mj_step(model, data)
    left, right = data.joint("left_slide").qpos[0], data.joint("right_slide").qpos[0]
    assert left == pytest.approx(right, abs=1e-4)
    assert left == pytest.approx(PJ_STROKE * 0.6, abs=2e-3)  # position servo target


def test_an_unknown_tool_point_names_those_there_are():
    built = scene.build_scene(library.resolve("tube"), "parallel")
    with pytest.raises(grippers.ObjectError, match=r"no tool point 'eg_manipulator'.*palm"):
        built.gripper.tool_site("eg_manipulator")
