"""The UR5 model against its DH parameters, masses, limits, and servo behaviour."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjcf import arm, library, scene


@pytest.fixture(scope="module")
def tube_scene():
    return scene.build_scene(library.resolve("tube"))


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


@pytest.mark.parametrize("seed", range(5))
def test_flange_pose_matches_the_dh_product(tube_scene, seed):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, 6)
    model = tube_scene.model
    data = mujoco.MjData(model)
    data.qpos[:6] = q
    mujoco.mj_kinematics(model, data)
    expected = np.diag([-1.0, -1.0, 1.0, 1.0])  # the base is turned half a turn about z
    for k in range(6):
        expected = expected @ _dh(q[k], arm.DH_D[k], arm.DH_A[k], arm.DH_ALPHA[k])
    flange = model.body("flange").id
    np.testing.assert_allclose(data.xpos[flange], expected[:3, 3], atol=1e-9)
    np.testing.assert_allclose(data.xmat[flange].reshape(3, 3), expected[:3, :3], atol=1e-9)


def test_zero_pose_reach_is_the_published_one(tube_scene):
    data = mujoco.MjData(tube_scene.model)
    mujoco.mj_kinematics(tube_scene.model, data)
    # a2 + a3 = -0.81725 along DH x, turned to +x; d4 + d6 sideways; d1 - d5 up
    np.testing.assert_allclose(
        data.body("flange").xpos, [0.81725, 0.10915 + 0.0823, 0.089159 - 0.09465], atol=1e-9
    )


def test_link_masses_and_torque_limits(tube_scene):
    model = tube_scene.model
    masses = [model.body(f"link_{k + 1}").mass[0] for k in range(6)]
    np.testing.assert_allclose(masses, arm.LINK_MASSES, rtol=1e-6)
    limits = [model.actuator(f"{n}_servo").forcerange[1] for n in arm.JOINT_NAMES]
    assert limits == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]


def test_servos_hold_home_under_gravity_and_track_a_step(tube_scene):
    model = tube_scene.model
    data = tube_scene.home_data()
    data.joint(scene.OBJECT_JOINT).qpos[:3] = [2.0, 2.0, 0.1]  # out of the way
    for _ in range(1000):
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(data.qpos[:6], arm.HOME, atol=2e-3)
    target = np.array(arm.HOME) + 0.2
    data.ctrl[:6] = target
    peak = 0.0
    for _ in range(500):  # 1 s
        mujoco.mj_step(model, data)
        peak = max(peak, float(np.max(data.qpos[:6] - target)))
    np.testing.assert_allclose(data.qpos[:6], target, atol=5e-3)
    assert peak < 0.05  # no large overshoot: smooth tracking
