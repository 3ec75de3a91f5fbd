"""Grasp friction is the object's: a finger-object contact at a held state carries the object's
coefficient (times the trial's friction scale), on C MuJoCo and on the padded MuJoCo Warp model,
and a block held with a known squeeze slips at the load Coulomb's law gives."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from eval.backends import initial_state
from eval.execution.batches import trial_model
from eval.trial.objects import PreparedObject
from eval.trial.sampling import TrialSpec
from mjcf import library, objects, scene
from mjcf.padded import pad_scenes

CUBE = 0.05  # m: wider than the straight fingers' 3.8 cm gap, so they wrap it
MU = 0.45


def _cube(mu: float = MU) -> objects.ObjectAsset:
    mesh = objects.prepare_mesh(trimesh.creation.box((CUBE, CUBE, CUBE)), "cube")
    return objects.build_object(mesh, "cube", "test", mass=0.1, friction=mu)


def _held(model: mujoco.MjModel, built: scene.Scene, depth: float) -> mujoco.MjData:
    """The gripper closed on the cube, floating ``depth`` ahead of the palm, gravity off."""
    model.opt.gravity[:] = 0.0
    data = built.home_data()
    palm = data.site("palm")
    qpos = data.joint(scene.OBJECT_JOINT).qpos
    qpos[:3] = palm.xpos + depth * palm.xmat.reshape(3, 3)[:, 2]
    qpos[3:] = [1, 0, 0, 0]
    data.ctrl[:6] = data.qpos[:6]
    data.actuator("gripper").ctrl = 1.0
    for _ in range(750):
        mujoco.mj_step(model, data)
    return data


def _finger_object_frictions(model: mujoco.MjModel, geoms: np.ndarray, friction: np.ndarray):
    """Sliding friction of the contacts between a finger and an object hull."""
    hulls = np.flatnonzero(model.geom_bodyid == model.body(scene.OBJECT).id)
    fingers = {model.geom(f"{s}_{link}_geom").id for s in ("left", "right")
               for link in ("proximal", "distal", "distal_tip")}  # fmt: skip
    pairs = [(int(a), int(b)) for a, b in geoms]
    touching = [i for i, (a, b) in enumerate(pairs)
                if {a, b} & fingers and {a, b} & set(hulls.tolist())]  # fmt: skip
    return friction[touching, 0]


@pytest.fixture(scope="module")
def held():
    asset = _cube()
    built = scene.build_scene(asset, "ezgripper")
    data = _held(built.model, built, depth=0.12)
    return asset, built, data


def test_a_held_contact_slides_at_the_objects_coefficient(held):
    _, built, data = held
    contacts = data.contact[: data.ncon]
    mu = _finger_object_frictions(built.model, contacts.geom, contacts.friction)
    assert len(mu) >= 2  # both fingers touch the cube
    np.testing.assert_allclose(mu, MU)  # the pads' own 1.0 does not win


@pytest.mark.parametrize("scale", [0.5, 1.6])
def test_the_trials_friction_scale_multiplies_it(held, scale):
    asset, built, _ = held
    trial = TrialSpec(0, "cube", 0, 0, 0, (0.5, 0.0), 0.0, 1.0, scale, 0)
    model = trial_model(PreparedObject(asset, [], {}, built), trial)
    data = _held(model, built, depth=0.12)
    contacts = data.contact[: data.ncon]
    np.testing.assert_allclose(
        _finger_object_frictions(model, contacts.geom, contacts.friction), MU * scale
    )


def test_the_padded_warp_model_keeps_each_worlds_friction(held):
    pytest.importorskip("warp")
    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw

    from eval.backends import warp_native
    from eval.backends.mjx_device import warp_model

    asset, built, data = held
    padded = pad_scenes([asset, library.resolve("tube")])
    scales = (1.0, 0.5)
    states, worlds = [], []
    for scale in scales:
        trial = TrialSpec(0, "cube", 0, 0, 0, (0.5, 0.0), 0.0, 1.0, scale, 0)
        own = trial_model(PreparedObject(asset, [], {}, built), trial)
        worlds.append(padded.values("cube", own))
        states.append(initial_state(padded.model, data))
    model = warp_model(padded.model)
    model.opt.gravity[:] = 0.0
    wp.init()
    with wp.ScopedDevice("cpu"):
        device_model = mjw.put_model(model)
        for name in worlds[0]:
            stacked = np.stack([w[name] for w in worlds]).astype(np.float32)
            like = getattr(device_model, name)
            setattr(device_model, name, wp.array(stacked, dtype=like.dtype))
        warp_data = warp_native.worlds_at(model, np.array(states), 64, 64 * 12)
        mjw.forward(device_model, warp_data)
        count = int(warp_data.nacon.numpy()[0])
        world = warp_data.contact.worldid.numpy()[:count]
        geoms = warp_data.contact.geom.numpy()[:count]
        friction = warp_data.contact.friction.numpy()[:count]
    for index, scale in enumerate(scales):
        mine = world == index
        mu = _finger_object_frictions(model, geoms[mine], friction[mine])
        assert len(mu) >= 2
        np.testing.assert_allclose(mu, MU * scale, rtol=1e-6)


def test_a_squeezed_block_slips_at_twice_mu_times_the_squeeze():
    asset = _cube(mu=0.5)
    built = scene.build_scene(asset, "parallel")
    model = built.model
    data = _held(model, built, depth=0.115)  # between the jaw pads
    body = model.body(scene.OBJECT).id
    jaws = {model.geom("left_jaw_geom").id, model.geom("right_jaw_geom").id}
    squeeze, force = {}, np.zeros(6)
    for i in range(data.ncon):
        pair = {int(data.contact.geom1[i]), int(data.contact.geom2[i])}
        if pair & jaws and model.geom_bodyid[next(iter(pair - jaws))] == body:
            mujoco.mj_contactForce(model, data, i, force)
            side = (pair & jaws).pop()
            squeeze[side] = squeeze.get(side, 0.0) + force[0]  # normal component
    assert len(squeeze) == 2
    normal = float(np.mean(list(squeeze.values())))
    # pull the block out along the approach with a slowly rising force until it slides
    approach = data.site("palm").xmat.reshape(3, 3)[:, 2]
    start = data.body(scene.OBJECT).xpos.copy() - data.site("palm").xpos
    slip_load = None
    for step in range(4000):
        load = 4.0 * 0.5 * normal * step / 4000
        data.xfrc_applied[body, :3] = load * approach
        mujoco.mj_step(model, data)
        moved = data.body(scene.OBJECT).xpos - data.site("palm").xpos - start
        if moved @ approach > 0.002:
            slip_load = load
            break
    assert slip_load is not None
    assert slip_load == pytest.approx(2 * 0.5 * normal, rel=0.15)
