"""Both grippers: frames, closing under the one actuator, and the underactuated wrap."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjcf import grippers, library, scene


@pytest.fixture(scope="module", params=sorted(grippers.GRIPPERS))
def free_gripper(request):
    """A scene with the object far away, so the fingers close on nothing."""
    built = scene.build_scene(library.resolve("tube"), request.param)
    data = built.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]
    mujoco.mj_forward(built.model, data)
    return built, data


def test_tcp_is_finger_length_ahead_of_the_palm_along_the_approach(free_gripper):
    built, data = free_gripper
    palm, tcp = data.site(built.gripper.palm_site), data.site(built.gripper.tcp_site)
    approach = palm.xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(tcp.xpos, palm.xpos + built.gripper.finger_length * approach)
    flange = data.body("flange").xmat.reshape(3, 3)
    np.testing.assert_allclose(palm.xmat.reshape(3, 3), flange, atol=1e-12)


def test_fingers_sit_on_either_side_of_the_closing_axis(free_gripper):
    _, data = free_gripper
    palm = data.site("palm")
    closing = palm.xmat.reshape(3, 3)[:, 0]
    left = data.site("left_pad").xpos - palm.xpos
    right = data.site("right_pad").xpos - palm.xpos
    assert left @ closing > 0.02 and right @ closing < -0.02


def _pad_gap(data: mujoco.MjData) -> float:
    return float(np.linalg.norm(data.site("left_pad").xpos - data.site("right_pad").xpos))


def test_control_one_closes_and_zero_reopens(free_gripper):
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
    assert _pad_gap(data) == pytest.approx(open_gap, abs=0.01)


def test_ezgripper_proximal_links_lead_and_distal_links_follow():
    built = scene.build_scene(library.resolve("tube"), "ezgripper")
    model, data = built.model, built.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]
    data.actuator("gripper").ctrl = 1.0
    for _ in range(150):  # 0.3 s
        mujoco.mj_step(model, data)
    proximal = data.joint("left_proximal_joint").qpos[0]
    distal = data.joint("left_distal_joint").qpos[0]
    assert proximal > distal > 0.0  # stiffer distal springs: the proximal link closes first
    np.testing.assert_allclose(
        data.joint("left_proximal_joint").qpos, data.joint("right_proximal_joint").qpos, atol=1e-6
    )


def test_parallel_jaws_move_together():
    built = scene.build_scene(library.resolve("tube"), "parallel")
    model, data = built.model, built.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]
    data.actuator("gripper").ctrl = 0.6
    for _ in range(500):
        mujoco.mj_step(model, data)
    left, right = data.joint("left_slide").qpos[0], data.joint("right_slide").qpos[0]
    assert left == pytest.approx(right, abs=1e-4)
    assert left == pytest.approx(grippers.PJ_STROKE * 0.6, abs=2e-3)  # position servo target
