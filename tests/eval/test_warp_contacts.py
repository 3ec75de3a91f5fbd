"""Where MuJoCo Warp's convex collision and C MuJoCo's part on the same pair of geoms.

On the same 10,020 trials on one H200 host the two backends disagreed most on the duct tape
(denoun 11.6 % success under C MuJoCo, 4.3 % under Warp; README, "Benchmarks"). Replayed on a
CPU, the trials part during the closing. At one of its states (``data/finger_hull_pair.json``,
recorded from trial 3011) the finger's box meets one of the tape's convex parts: C MuJoCo's
multi-contact CCD reports the contact twice, bit for bit the same point, along the box's face
normal, while MuJoCo Warp reports it once along a normal 4 degrees away. These tests hold the
difference as it stands, C MuJoCo the reference: either one changing shows here first.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

PAIR = Path(__file__).parent / "data" / "finger_hull_pair.json"


def _quat(mat: list[float]) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(mat, dtype=float))
    return quat


@pytest.fixture(scope="module")
def pair_model() -> mujoco.MjModel:
    """The recorded hull fixed in the world and the finger's box free beside it."""
    pair = json.loads(PAIR.read_text())
    spec = mujoco.MjSpec()
    hull = spec.add_mesh(name="hull")
    hull.uservert = np.ravel(pair["hull_vertices"]).tolist()
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="hull",
        pos=pair["hull_pos"],
        quat=_quat(pair["hull_mat"]),
    )
    finger = spec.worldbody.add_body(pos=pair["box_pos"], quat=_quat(pair["box_mat"]))
    finger.add_freejoint()
    finger.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=pair["box_half_sizes"])
    return spec.compile()


def _c_contacts(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    contacts = data.contact[: data.ncon]
    return contacts.pos.copy(), contacts.frame[:, :3].copy(), contacts.dist.copy()


def test_c_mujoco_reports_the_finger_hull_contact_twice_along_the_boxs_face(pair_model):
    positions, normals, depths = _c_contacts(pair_model)
    assert len(positions) == 2
    np.testing.assert_array_equal(positions[0], positions[1])
    np.testing.assert_array_equal(normals[0], normals[1])
    box_face = -_box_axes(pair_model)[:, 2]
    np.testing.assert_allclose(normals[0], box_face, atol=1e-9)
    assert depths[0] == pytest.approx(-0.0011046, abs=1e-7)


def test_mujoco_warp_reports_it_once_along_a_normal_4_degrees_away(pair_model):
    wp = pytest.importorskip("warp")
    from mujoco.mjx.third_party import mujoco_warp as mjw

    _, c_normals, c_depths = _c_contacts(pair_model)
    wp.config.quiet = True
    with wp.ScopedDevice("cpu"):
        data = mjw.make_data(pair_model, nworld=1, naconmax=16, njmax=64)
        mjw.forward(mjw.put_model(pair_model), data)
        count = int(data.nacon.numpy()[0])
        normal = data.contact.frame.numpy()[0, 0].astype(float)
        depth = float(data.contact.dist.numpy()[0])
    assert count == 1
    angle = np.degrees(np.arccos(np.clip(normal @ c_normals[0], -1.0, 1.0)))
    assert angle == pytest.approx(4.1, abs=0.3)
    assert depth == pytest.approx(c_depths[0], abs=1e-5)  # the same penetration


def _box_axes(model: mujoco.MjModel) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return data.geom_xmat[1].reshape(3, 3)
