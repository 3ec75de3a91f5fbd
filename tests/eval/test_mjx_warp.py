"""The mjx backend's MuJoCo Warp implementation (on the CPU here) against C MuJoCo, and its
contact buffers: an overflow is detected, the chunk re-run with larger buffers, and a trial that
still overflows is reported as lost (NaN, hence sim_error), never silently kept."""

from __future__ import annotations

import dataclasses
import json
import queue

import numpy as np
import pytest

from eval.backends import mjx_device, warp_native
from eval.backends.cpu import CpuBackend
from eval.backends.mjx_device import state_slices
from eval.config import RunConfig
from eval.execution.dispatch import run_trials
from eval.trial.protocol import ProtocolConfig
from mjcf import scene
from tests.eval.test_mjx_parity import close_and_lift_batch

pytest.importorskip("warp")
mjx_backend = pytest.importorskip("eval.backends.mjx")
mjx_chunks = pytest.importorskip("eval.backends.mjx_chunks")


# Trials step in whole blocks; MuJoCo Warp on a CPU takes ~0.05 s a step, so blocks here are
# shorter than the GPU's 256 steps and a 20-step trial steps 64, not 256.
SHORT_BLOCK = 64


@pytest.fixture(scope="module", autouse=True)
def short_blocks():
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(mjx_device, "BLOCK_STEPS", SHORT_BLOCK)
        patch.setattr(mjx_device, "POOL_BLOCK_STEPS", SHORT_BLOCK)
        yield


@pytest.fixture(scope="module")
def batch():
    return close_and_lift_batch()


def _first_steps(batch, steps: int):
    """The trials cut to their first ``steps`` steps: the bar resting on the table, 4 contacts."""
    return dataclasses.replace(
        batch,
        controls=[c[:steps] for c in batch.controls],
        checkpoints=np.minimum(batch.checkpoints, steps - 1),
    )


def _noting(calls: list, function):
    """``function``, each call's arguments noted in ``calls`` first."""

    def noted(*args, **kwargs):
        calls.append(args)
        return function(*args, **kwargs)

    return noted


# The ways of driving MuJoCo Warp: under JAX (MJX's step in a jitted scan), and native (Warp's
# own arrays and kernels, one step captured as a CUDA graph on a GPU, plain launches here) in
# chunks or in a pool of one world that takes the trials in turn (``test_warp_pool``: more).
WAYS = {
    "jax": {"graph_mode": None},
    "chunks": {"graph_mode": "native", "pool": 0},
    "pool": {"graph_mode": "native", "pool": 1},
}


@pytest.mark.parametrize("way", ["jax", "chunks"])  # the pool against chunks: test_warp_pool
def test_warp_follows_c_mujoco_through_close_and_lift(batch, way):
    model, trials = batch
    backend = mjx_backend.MjxBackend(impl="warp", **WAYS[way])
    ours = backend.run(trials)
    reference = CpuBackend(workers=1).run(trials)
    adr = model.sensor("object_pos").adr[0]
    ref_pos, our_pos = reference[..., adr : adr + 3], ours[..., adr : adr + 3]
    np.testing.assert_allclose(our_pos[:, :4], ref_pos[:, :4], atol=5e-3)
    assert np.all(our_pos[:, -1, 2] > 0.07)  # both lift the bar
    assert backend.stats.overflow_retries == 0
    assert backend.stats.compiles == (way == "jax")  # native has no JAX to compile


def test_chunks_take_trials_by_length_and_step_only_as_long_as_their_longest(batch):
    model, trials = batch
    short = 50  # trial 1 cut short: it goes first, in a chunk of its own
    mixed = dataclasses.replace(
        trials,
        controls=[trials.controls[0], trials.controls[1][:short]],
        checkpoints=np.stack([trials.checkpoints[0], np.minimum(trials.checkpoints[1], short - 1)]),
    )
    backend = mjx_backend.MjxBackend(impl="warp", chunk=1)
    ours = backend.run(mixed)
    reference = CpuBackend(workers=1).run(mixed)
    adr = model.sensor("object_pos").adr[0]
    # each trial's readings come back in its own row (the lifted bar may settle differently)
    np.testing.assert_allclose(
        ours[:, :4, adr : adr + 3], reference[:, :4, adr : adr + 3], atol=5e-3
    )
    # 50 steps run as one block, 256 as four: not both to the batch's longest.
    assert backend.stats.world_steps == SHORT_BLOCK + 256
    assert json.loads(json.dumps(backend.record()))["world_steps"] == SHORT_BLOCK + 256


@pytest.mark.parametrize("way", ["jax", "pool"])
def test_contact_overflow_is_retried_with_larger_buffers(batch, way):
    _, trials = batch
    short = _first_steps(trials, 20)
    ample = mjx_backend.MjxBackend(impl="warp").run(short)
    cramped = mjx_backend.MjxBackend(impl="warp", contacts_per_world=1, **WAYS[way])
    retried = cramped.run(short)
    assert cramped.stats.overflow_retries >= 2  # 1 -> 2 -> 4 contacts a world at least
    assert cramped.stats.contacts_per_world >= 4 and cramped.stats.overflowed_trials == 0
    np.testing.assert_allclose(retried, ample, atol=1e-6)


def test_only_the_trials_that_overflowed_run_again(batch, monkeypatch):
    # Contact overflow is flagged in every world (the worlds share one contact pool), the
    # constraint rows per world: rows for as many as the contact capacity overflow the bar on
    # the table (17 rows in C MuJoCo: 4 contacts of condim 4 and a joint limit) at 8 and at 16
    # and fit at 32; trial 1's bar, 1.5 m up, is still falling at the end of its block, with
    # 2 rows.
    model, trials = batch
    short = _first_steps(trials, 20)
    states = short.initial_states.copy()
    z = state_slices(model)["qpos"].start + model.joint(scene.OBJECT_JOINT).qposadr[0] + 2
    states[1, z] += 1.5
    mixed = dataclasses.replace(short, initial_states=states)
    ample = mjx_backend.MjxBackend(impl="warp").run(mixed)
    monkeypatch.setattr(mjx_chunks, "constraint_rows", lambda model, contacts: contacts)
    cramped = mjx_backend.MjxBackend(impl="warp", contacts_per_world=8)
    retried = cramped.run(mixed)
    np.testing.assert_allclose(retried, ample, atol=1e-6)
    assert cramped.stats.overflow_retries == 2 and cramped.stats.contacts_per_world == 32
    assert cramped.stats.world_steps == SHORT_BLOCK * (2 + 1 + 1)  # trial 0 alone ran again


@pytest.mark.parametrize("way", ["jax", "pool"])
def test_a_trial_still_overflowing_is_lost_not_kept(batch, monkeypatch, way):
    _, trials = batch
    for module in (mjx_chunks, mjx_backend):  # the chunks' retries, and the pool's
        monkeypatch.setattr(module, "CAPACITY_RETRIES", 0)
    backend = mjx_backend.MjxBackend(impl="warp", contacts_per_world=1, **WAYS[way])
    out = backend.run(_first_steps(trials, 20))
    assert np.isnan(out).all() and backend.stats.overflowed_trials == 2


def test_queued_batches_step_side_by_side_as_each_would_alone(batch, monkeypatch):
    model, trials = batch
    first = _first_steps(trials, 2 * SHORT_BLOCK - 20)  # two blocks a chunk: to take turns
    states = first.initial_states.copy()
    z = state_slices(model)["qpos"].start + model.joint(scene.OBJECT_JOINT).qposadr[0] + 2
    states[:, z] += 0.05  # the bars dropped from 5 cm: another batch, other motions
    second = dataclasses.replace(first, initial_states=states)
    alone = [mjx_backend.MjxBackend(impl="warp", **WAYS["chunks"]).run(b) for b in (first, second)]
    turns = []  # the chunks themselves, kept alive: a freed chunk's id could come back
    monkeypatch.setattr(
        warp_native.ChunkRun, "advance", _noting(turns, warp_native.ChunkRun.advance)
    )
    jobs = queue.Queue()
    for item in (("first", first), ("second", second), None):
        jobs.put(item)
    results = {}
    backend = mjx_backend.MjxBackend(impl="warp", chunk=1, streams=3, **WAYS["chunks"])
    backend.run_queue(jobs, lambda key, sensors: results.setdefault(key, sensors))
    np.testing.assert_allclose(results["first"], alone[0], atol=1e-6)
    np.testing.assert_allclose(results["second"], alone[1], atol=1e-6)
    # four one-trial chunks, three at a time: each queued two blocks and saw it had no third
    assert len({id(c) for (c,) in turns}) == 4 and len(turns) == 4 * 3
    assert len({id(c) for (c,) in turns[:3]}) == 3  # the first three took turns from the start
    assert backend.stats.world_steps == 4 * 2 * SHORT_BLOCK


def test_an_empty_batch_gives_no_rows(batch):
    model, trials = batch
    empty = dataclasses.replace(
        trials,
        initial_states=trials.initial_states[:0],
        controls=[],
        checkpoints=trials.checkpoints[:0],
    )
    out = mjx_backend.MjxBackend(impl="warp", **WAYS["pool"]).run(empty)
    assert out.shape == (0, trials.checkpoints.shape[1], model.nsensordata)


def test_a_short_run_on_warp_gives_the_rows_of_the_cpu_backend(monkeypatch):
    # The whole pipeline (render, plan, IK, protocol, backend, classify) on both backends, with
    # the phases shortened and the arm at its full speed, so MuJoCo Warp on a CPU gets through
    # them in about a minute. Graph mode native with a pool, a GPU's default (no JAX to compile;
    # the JAX path is the close-and-lift and padded-scene tests'). The two objects share one
    # pool of their padded scene on warp; each has its own model on the cpu.
    # A firm grasp, so the backends are compared on physics both should get right, not on a
    # marginal grasp that either may lose: the EZGripper placed by its palm and holding at full
    # effort wraps the lying duct tape roll (6 seeds of 6 hold it on the cpu backend; under the
    # paper's reading or the maker's 13 % holding torque it is marginal in this short shake).
    config = RunConfig(
        objects=("duct_tape", "gloves"), poses=1, reps=1, methods=("denoun",), seed=2,
        hold_force=1.0, tool_point="palm",
    )  # fmt: skip
    protocol = ProtocolConfig(
        close_time=1.0,
        settle_time=0.1,
        hold_time=0.2,
        shake_time=0.5,
        shake_amplitude=0.15,
        speed_fraction=1.0,
        approach_speed=0.25,
    )
    reference, _ = run_trials(dataclasses.replace(config, backend="cpu"), protocol)
    pools = []
    monkeypatch.setattr(mjx_backend, "WorldPool", _noting(pools, mjx_backend.WorldPool))
    warp = dataclasses.replace(
        config, backend="mjx", mjx_impl="warp", mjx_graph_mode="native", mjx_pool=2
    )
    ours, timer = run_trials(warp, protocol)
    assert [r["outcome"] for r in ours] == [r["outcome"] for r in reference]
    assert "success" in {r["outcome"] for r in reference}
    np.testing.assert_allclose(
        [r["object_z_moved"] for r in ours], [r["object_z_moved"] for r in reference], atol=0.01
    )
    assert len(pools) == 1 and timer.backend["pool_widths"][0] == 2  # both objects together
    assert timer.backend["impl"] == "warp" and timer.backend["overflowed_trials"] == 0
    assert timer.backend["graph_mode"] == "native" and timer.backend["compiles"] == 0
    import jax

    assert timer.backend["device_kind"] == jax.devices()[0].device_kind  # the card, for speeds


@pytest.fixture(scope="module")
def tumbling():
    """Two objects (8 and 2 hulls) tumbling onto the table: (the objects, their scenes' models,
    initial states, controls and checkpoints, the object position sensor indices, and each
    one's sensors alone in its own scene: the reference)."""
    import mujoco

    from eval.backends import Batch, initial_state
    from mjcf import library

    assets = [library.resolve(name) for name in ("tube", "gloves")]
    scenes = [scene.build_scene(a) for a in assets]
    states, controls = [], []
    for k, built in enumerate(scenes):
        data = built.home_data()
        data.joint(scene.OBJECT_JOINT).qpos = [0.55 + 0.05 * k, 0.1, 0.25, 0.9, 0.3, 0.2, 0.1]
        data.joint(scene.OBJECT_JOINT).qvel = [0, 0, 0, 2, 1, 0]
        mujoco.mj_forward(built.model, data)
        states.append(initial_state(built.model, data))
        controls.append(np.tile(data.ctrl, (300, 1)))
    checkpoints = np.array([[50, 150, 299]] * 2)
    models = [s.model for s in scenes]
    alone = [
        mjx_backend.MjxBackend(impl="warp").run(
            Batch([model], np.array(states[k : k + 1]), controls[k : k + 1], checkpoints[:1])
        )[0]
        for k, model in enumerate(models)
    ]
    pos = scenes[0].model.sensor("object_pos").adr[0] + np.arange(3)
    return assets, models, np.array(states), controls, checkpoints, pos, alone


def _together(tumbling, mesh_slots: bool):
    """A batch of both tumbling objects in their padded scene."""
    from eval.backends import Batch, SharedModel
    from mjcf.padded import pad_scenes

    assets, models, states, controls, checkpoints, _, _ = tumbling
    padded = pad_scenes(assets, mesh_slots=mesh_slots)
    values = [padded.values(a.name, m) for a, m in zip(assets, models, strict=True)]
    return Batch(models, states, controls, checkpoints, SharedModel(padded.model, values))


@pytest.mark.parametrize(
    ("mesh_slots", "way"),
    [*((False, way) for way in WAYS), (True, "chunks"), (True, "pool")],
)
def test_objects_padded_into_one_batch_move_as_in_their_own_models(tumbling, mesh_slots, way):
    # The same trajectory as each object alone, to float32 rounding (in the pool, one world
    # takes the second object after the first: its per-world fields replaced; with mesh slots,
    # its hull geoms pointed at the other object's meshes).
    *_, pos, alone = tumbling
    backend = mjx_backend.MjxBackend(impl="warp", **WAYS[way])
    ours = backend.run(_together(tumbling, mesh_slots))
    assert backend.stats.compiles == (way == "jax")
    for k, reference in enumerate(alone):
        np.testing.assert_allclose(ours[k][:, pos], reference[:, pos], atol=1e-5)
        assert ours[k][-1, pos[2]] < 0.1  # it fell onto the table, not through it


def test_a_pool_keeps_one_row_count_for_its_per_world_fields_at_every_width(tumbling, monkeypatch):
    # MuJoCo Warp compiles its broadphase for each row count of the per-world fields: a pool
    # whose fields followed its width compiled it again at every new width. Here the short
    # batch comes while the full one runs in 2 worlds: the pool grows to 4 (new worlds); the
    # short batch's worlds end after one block and it narrows back to 2 (within the 4).
    from eval.backends import warp_pool
    from tests.eval.test_warp_pool import _Trickle

    rows = []

    class Noted(warp_pool.Worlds):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            rows.append({getattr(self.model, name).shape[0] for name in self.fields})

    monkeypatch.setattr(warp_pool, "Worlds", Noted)
    *_, pos, alone = tumbling
    full = _together(tumbling, mesh_slots=True)
    short = dataclasses.replace(
        full,
        controls=[c[:SHORT_BLOCK] for c in full.controls],
        checkpoints=np.minimum(full.checkpoints, SHORT_BLOCK - 1),
    )
    jobs = _Trickle([("full", full), ("short", short), None], at=[1, 3, 3])
    results = {}
    backend = mjx_backend.MjxBackend(impl="warp", **{**WAYS["pool"], "pool": 4})
    backend.run_queue(jobs, results.__setitem__)
    assert backend.stats.pool_widths == [2, 4, 2] and backend.stats.pool_sets == [2, 4]
    assert rows == [{4}, {4}]
    for k, reference in enumerate(alone):
        np.testing.assert_allclose(results["full"][k][:, pos], reference[:, pos], atol=1e-5)
        np.testing.assert_allclose(results["short"][k][0, pos], reference[0, pos], atol=1e-5)


def test_chunks_of_every_size_keep_one_row_count_for_their_per_world_fields(tumbling, monkeypatch):
    # As in the pool: three trials in chunks of two make a chunk of two and one of one, and
    # the one's per-world fields keep two rows (a new count would compile the broadphase again).
    from eval.backends import warp_native

    rows, with_values = [], warp_native._with_world_values

    def noted(*args, **kwargs):
        model = with_values(*args, **kwargs)
        rows.append({getattr(model, name).shape[0] for name in args[1].shared.values[0]})
        return model

    monkeypatch.setattr(warp_native, "_with_world_values", noted)
    *_, pos, alone = tumbling
    both = _together(tumbling, mesh_slots=True)
    three = dataclasses.replace(
        both,
        models=[*both.models, both.models[0]],
        initial_states=np.concatenate([both.initial_states, both.initial_states[:1]]),
        controls=[*both.controls, both.controls[0]],
        checkpoints=np.concatenate([both.checkpoints, both.checkpoints[:1]]),
        shared=dataclasses.replace(
            both.shared, values=[*both.shared.values, both.shared.values[0]]
        ),
    )
    backend = mjx_backend.MjxBackend(impl="warp", **WAYS["chunks"], chunk=2, streams=1)
    ours = backend.run(three)
    assert rows == [{2}, {2}]
    for k, reference in enumerate([*alone, alone[0]]):
        np.testing.assert_allclose(ours[k][:, pos], reference[:, pos], atol=1e-5)


def test_mesh_slots_are_refused_where_meshes_cannot_change_per_world(tumbling):
    backend = mjx_backend.MjxBackend(impl="warp", **WAYS["jax"])
    assert not backend.mesh_slots and mjx_backend.MjxBackend(impl="warp", **WAYS["pool"]).mesh_slots
    with pytest.raises(mjx_backend.MjxUnavailableError, match="native graph mode"):
        backend.run(_together(tumbling, mesh_slots=True))


def test_a_cuda_graph_mode_is_refused_without_a_gpu():
    import jax

    if jax.default_backend() == "gpu":
        pytest.skip("on a GPU every graph mode is allowed")
    with pytest.raises(mjx_backend.MjxUnavailableError, match="needs a GPU"):
        mjx_backend.MjxBackend(impl="warp", graph_mode="warp_staged")
    assert mjx_backend.MjxBackend(impl="warp", graph_mode="none").graph_mode == "none"
    with pytest.raises(mjx_backend.MjxUnavailableError, match="impl warp"):
        mjx_backend.MjxBackend(impl="jax", graph_mode="native")
