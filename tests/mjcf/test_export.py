"""MJCF out: an object and a trial's cell written as XML, loaded back by plain MuJoCo and
compared with the models the runs simulate (to the 6 significant digits MuJoCo's XML writer
prints)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from eval.config import RunConfig
from eval.timer import Timer
from eval.trial.objects import prepare_objects
from eval.trial.prepare import prepare_trials, trial_specs
from eval.trial.protocol import ProtocolConfig
from mjcf import library, scene
from mjcf.export import export_cell, export_object


def _object_geoms(model: mujoco.MjModel) -> np.ndarray:
    return np.flatnonzero(model.geom_bodyid == model.body(scene.OBJECT).id)


@pytest.mark.parametrize("name", ["tube", "adversarial"])
def test_an_exported_object_is_the_object_the_runs_simulate(name, tmp_path):
    asset = library.resolve(name)
    loaded = mujoco.MjModel.from_xml_path(str(export_object(asset, tmp_path)))
    ran = scene.build_scene(asset).model  # the cell a run compiles
    body, ran_body = loaded.body(scene.OBJECT), ran.body(scene.OBJECT)
    assert body.mass[0] == pytest.approx(asset.mass)
    np.testing.assert_allclose(body.inertia, ran_body.inertia, rtol=1e-5)
    mine, theirs = _object_geoms(loaded), _object_geoms(ran)
    assert len(mine) == len(theirs) == len(asset.hulls) + 1  # the parts and the visual mesh
    for a, b in zip(mine, theirs, strict=True):
        assert loaded.geom(a).name == ran.geom(b).name
        np.testing.assert_allclose(loaded.geom_friction[a], ran.geom_friction[b])
        assert (loaded.geom_priority[a], loaded.geom_condim[a]) == (
            ran.geom_priority[b], ran.geom_condim[b],
        )  # fmt: skip
        mesh_a, mesh_b = loaded.geom_dataid[a], ran.geom_dataid[b]
        vertices = slice(loaded.mesh_vertadr[mesh_a], loaded.mesh_vertadr[mesh_a] +
                         loaded.mesh_vertnum[mesh_a])  # fmt: skip
        ran_vertices = slice(ran.mesh_vertadr[mesh_b], ran.mesh_vertadr[mesh_b] +
                             ran.mesh_vertnum[mesh_b])  # fmt: skip
        np.testing.assert_allclose(
            loaded.mesh_vert[vertices], ran.mesh_vert[ran_vertices], atol=1e-6
        )  # to a micrometre: 6 printed digits, then re-centred by the compiler
    for hull, geom in zip(asset.hulls, mine, strict=False):
        assert loaded.mesh_vertnum[loaded.geom_dataid[geom]] == len(hull)


def test_an_exported_cell_starts_and_moves_as_the_trial_does(tmp_path):
    config = RunConfig(objects=("tube",), poses=1, reps=1, methods=("denoun",))
    item = prepare_objects(config, Timer())["tube"]
    trial = trial_specs(config, {"tube": item})[0]
    _, pending = prepare_trials(item, [trial], config, ProtocolConfig(), Timer())
    assert pending, "the trial must reach the simulation to be compared"
    planned = pending[0]
    path = export_cell(item.asset, config.gripper, planned.state, planned.controls,
                       tmp_path / "cell.xml")  # fmt: skip
    loaded = mujoco.MjModel.from_xml_path(str(path))
    ran = item.built.model
    for size in ("nq", "nv", "nu", "nbody", "ngeom", "nsensordata", "ncam"):
        assert getattr(loaded, size) == getattr(ran, size), size
    exported, reference = mujoco.MjData(loaded), mujoco.MjData(ran)
    mujoco.mj_resetDataKeyframe(loaded, exported, loaded.key("initial").id)
    mujoco.mj_setState(ran, reference, planned.state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    np.testing.assert_allclose(exported.qpos, reference.qpos, rtol=1e-5, atol=1e-6)
    for ctrl in planned.controls[:500]:  # a second of the trial: the arm leaves home
        exported.ctrl[:], reference.ctrl[:] = ctrl, ctrl
        mujoco.mj_step(loaded, exported)
        mujoco.mj_step(ran, reference)
    np.testing.assert_allclose(exported.qpos, reference.qpos, atol=1e-4)
    assert np.abs(reference.qpos[:6] - planned.state[1:7]).max() > 0.01  # it did move
