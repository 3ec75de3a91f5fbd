"""The mjx backend against the cpu backend (C MuJoCo) on the same trial inputs, on CPU JAX.

MJX on a CPU takes about 0.15 s a step of a grasp scene, so this runs the contact-rich core of
a trial only: from the grasp pose, close the gripper and lift (256 steps, one block), two
trials batched.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

import graspgen
from eval.backends import Batch, initial_state
from eval.backends.cpu import CpuBackend
from eval.config import RunConfig
from eval.trial.ik import ArmIK
from eval.trial.render import DepthCamera
from mjcf import objects, poses, scene

mjx_backend = pytest.importorskip("eval.backends.mjx")


STEPS = 256  # one block of the mjx backend


def close_and_lift_batch():
    """Two close-and-lift trials of a 10 cm bar: (model, Batch)."""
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
            points = camera.view(data).points
        grasp = graspgen.plan(points, "denoun", RunConfig().grasp_config(built.gripper))
        at = ik.solve(grasp.position, grasp.rotation, data.qpos)
        up = ik.solve(grasp.position + np.array([0, 0, 0.1]), grasp.rotation, data.qpos)
        assert at.converged and up.converged
        data.qpos[:6] = data.ctrl[:6] = at.q
        states.append(initial_state(model, data))
        ctrl = np.tile(data.ctrl, (STEPS, 1))
        ctrl[:, model.actuator("gripper").id] = np.minimum(1.0, np.arange(STEPS) / 100)
        lift = np.clip((np.arange(STEPS) - 130) / 100, 0, 1)[:, None]  # 10 cm in 0.2 s
        ctrl[:, :6] = at.q + lift * (up.q - at.q)
        controls.append(ctrl)
    checkpoints = np.array([[0, 50, 100, 130, STEPS - 1]] * 2)  # closing, closed, lifting, up
    return model, Batch([model, model], np.array(states), controls, checkpoints)


@pytest.fixture(scope="module")
def close_and_lift():
    model, batch = close_and_lift_batch()
    backend = mjx_backend.MjxBackend(impl="jax")
    ours = backend.run(batch)
    assert backend.stats.compiles == 1
    return model, batch, ours


def test_mjx_on_a_cpu_says_it_is_for_checking(capsys):
    import jax

    mjx_backend.MjxBackend(impl="jax")
    said = "mjx on a CPU is for checking the GPU path" in capsys.readouterr().err
    assert said == (jax.default_backend() != "gpu")  # on a GPU it says nothing


def test_mjx_follows_c_mujoco_through_close_and_lift(close_and_lift):
    model, batch, ours = close_and_lift
    reference = CpuBackend(workers=1).run(batch)
    adr = model.sensor("object_pos").adr[0]
    ref_pos, our_pos = reference[..., adr : adr + 3], ours[..., adr : adr + 3]
    assert np.all(np.isfinite(our_pos))
    # While the jaws close, the bar follows the same path within 5 mm; once lifted, contact
    # details (float32, solver) may let it settle differently in the hand, but both hold it.
    np.testing.assert_allclose(our_pos[:, :4], ref_pos[:, :4], atol=5e-3)
    assert np.all(ref_pos[:, -1, 2] > 0.07) and np.all(our_pos[:, -1, 2] > 0.07)
    touch = model.sensor("touch_left").adr[0]
    assert np.all(ours[:, 2:, touch] > 0.5)  # the jaws are in contact after closing


SHARDED = """
import numpy as np, sys
from tests.eval.test_mjx_parity import close_and_lift_batch
from eval.backends.mjx import MjxBackend
import jax
assert len(jax.devices()) == 2, jax.devices()
model, batch = close_and_lift_batch()
np.save(sys.argv[1], MjxBackend(impl="jax").run(batch))
"""


def test_two_devices_split_the_batch_and_agree_with_one(close_and_lift, tmp_path):
    model, _, single = close_and_lift
    out = tmp_path / "sharded.npy"
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-c", SHARDED, str(out)], env=env, cwd=root, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    sharded = np.load(out)
    # Per-device batches compile to other float32 reduction orders, so contact forces differ in
    # the last digits; where the bar is, and whether it is held, does not.
    adr = model.sensor("object_pos").adr[0]
    np.testing.assert_allclose(sharded[..., adr : adr + 3], single[..., adr : adr + 3], atol=1e-3)
    touch = model.sensor("touch_left").adr[0]
    np.testing.assert_allclose(sharded[..., touch], single[..., touch], rtol=0.05, atol=0.1)
