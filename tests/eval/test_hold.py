"""A closed gripper holds the tube and the screwdriver handle against gravity, arm still.

The EZGripper is placed by its palm (``tool_point="palm"``), the reading that puts its fingers
deepest: only there do the fingers close below a lying tube's middle. Under the paper's
reading (``eg_manipulator``) its straight fingertips stop at the centroid, and on a lying tube or
screwdriver handle they close over the top; the sweep of ``tool_point`` measures that.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import graspgen
from eval.trial.ik import ArmIK
from eval.trial.render import DepthCamera
from mjcf import library, poses, scene

LIFT = 0.15


@pytest.mark.parametrize(
    ("name", "gripper"), [("tube", "ezgripper"), ("tube", "parallel"), ("screwdriver", "parallel")]
)
def test_grasped_object_does_not_slip_out_for_3_s(name, gripper):
    asset = library.resolve(name)
    built = scene.build_scene(asset, gripper)
    model = built.model
    data = built.home_data()
    built.place_object(data, poses.stable_poses(asset)[0], (0.55, 0.0), 0.3)  # lying
    with DepthCamera(model) as camera:
        points = camera.view(data).points
    config = graspgen.GraspConfig(
        crop=built.cell.workspace, finger_length=built.gripper.finger_length
    )
    grasp = graspgen.plan(points, "denoun", config)
    assert grasp.kind == "top"
    ik = ArmIK(model, built.gripper.tool_site("palm"))
    at_grasp = ik.solve(grasp.position, grasp.rotation, data.qpos)
    lifted = ik.solve(grasp.position + np.array([0.0, 0.0, LIFT]), grasp.rotation, data.qpos)
    assert at_grasp.position_error < 0.01 and lifted.converged

    data.qpos[:6] = data.ctrl[:6] = at_grasp.q
    mujoco.mj_forward(model, data)
    data.actuator("gripper").ctrl = 1.0
    for _ in range(int(1.5 / model.opt.timestep)):  # close
        mujoco.mj_step(model, data)
    assert data.sensor("touch_left").data[0] > 1.0 and data.sensor("touch_right").data[0] > 1.0
    steps = int(1.0 / model.opt.timestep)
    for i in range(steps):  # lift in a second
        data.ctrl[:6] = at_grasp.q + (lifted.q - at_grasp.q) * (i + 1) / steps
        mujoco.mj_step(model, data)
    held = data.sensor("object_in_tcp_pos").data.copy()
    lowest = np.inf
    for _ in range(int(3.0 / model.opt.timestep)):  # hold still
        mujoco.mj_step(model, data)
        lowest = min(lowest, data.sensor("object_pos").data[2])
    assert lowest > built.cell.table_top + 0.1
    assert np.linalg.norm(data.sensor("object_in_tcp_pos").data - held) < 0.02
