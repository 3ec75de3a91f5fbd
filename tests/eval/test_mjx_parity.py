"""The mjx backend against the cpu backend (C MuJoCo) on the same trial inputs, on CPU JAX.

MJX on a CPU steps a grasp scene in tens of milliseconds, so this runs the contact-rich core of
a trial only: from the grasp pose, close the gripper and lift (500 steps), two trials batched.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import graspgen
from eval.backends import Batch, initial_state
from eval.backends.cpu import CpuBackend
from eval.config import RunConfig
from eval.ik import ArmIK
from eval.render import DepthCamera
from mjcf import objects, poses, scene

mjx_backend = pytest.importorskip("eval.backends.mjx")


@pytest.fixture(scope="module")
def close_and_lift():
    mesh = objects.prepare_mesh(trimesh.creation.box([0.1, 0.04, 0.04]), "bar")
    bar = objects.build_object(mesh, "bar", "test", mass=0.1)
    built = scene.build_scene(bar, "parallel")
    model = built.model
    ik = ArmIK(model)
    states, controls = [], []
    for xy, yaw in (((0.6, 0.05), 0.3), ((0.55, -0.1), 1.2)):
        data = built.home_data()
        built.place_object(data, poses.stable_poses(bar)[0], xy, yaw)
        with DepthCamera(model) as camera:
            points = camera.points(data)
        grasp = graspgen.plan(points, "denoun", RunConfig().grasp_config(0.115))
        at = ik.solve(grasp.position, grasp.rotation, data.qpos)
        up = ik.solve(grasp.position + np.array([0, 0, 0.1]), grasp.rotation, data.qpos)
        assert at.converged and up.converged
        data.qpos[:6] = data.ctrl[:6] = at.q
        states.append(initial_state(model, data))
        ctrl = np.tile(data.ctrl, (500, 1))
        ctrl[:, model.actuator("gripper").id] = np.minimum(1.0, np.arange(500) / 200)
        lift = np.clip((np.arange(500) - 300) / 150, 0, 1)[:, None]
        ctrl[:, :6] = at.q + lift * (up.q - at.q)
        controls.append(ctrl)
    checkpoints = np.array([[0, 100, 200, 300, 499]] * 2)
    return model, Batch([model, model], np.array(states), controls, checkpoints)


def test_mjx_follows_c_mujoco_through_close_and_lift(close_and_lift):
    model, batch = close_and_lift
    reference = CpuBackend(workers=1).run(batch)
    backend = mjx_backend.MjxBackend(impl="jax")
    ours = backend.run(batch)
    assert backend.stats.compiles == 1
    adr = model.sensor("object_pos").adr[0]
    ref_pos, our_pos = reference[..., adr : adr + 3], ours[..., adr : adr + 3]
    assert np.all(np.isfinite(our_pos))
    # While the jaws close, the bar follows the same path within 5 mm; once lifted, contact
    # details (float32, solver) may let it settle differently in the hand, but both hold it.
    np.testing.assert_allclose(our_pos[:, :4], ref_pos[:, :4], atol=5e-3)
    assert np.all(ref_pos[:, -1, 2] > 0.07) and np.all(our_pos[:, -1, 2] > 0.07)
    touch = model.sensor("touch_left").adr[0]
    assert np.all(ours[:, 2:, touch] > 0.5)  # the jaws are in contact after closing
