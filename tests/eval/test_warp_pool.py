"""The pool of MuJoCo Warp worlds (on the CPU here): worlds that take the next trial when theirs
ends, and trials moved into a narrower or wider set of worlds mid-way, step exactly as in a chunk
of their own; the steps stepped are the hand-counted ones."""

from __future__ import annotations

import dataclasses
import gc
import itertools
import queue

import numpy as np
import pytest

from eval.backends.mjx_device import state_slices
from mjcf import scene
from tests.eval.test_mjx_parity import close_and_lift_batch

pytest.importorskip("warp")
mjx_backend = pytest.importorskip("eval.backends.mjx")

# Blocks of 64 steps here, as in test_mjx_warp (a GPU's 256 would make a trial one block long);
# its autouse fixture, imported, shortens this module's blocks too.
from tests.eval.test_mjx_warp import SHORT_BLOCK as BLOCK  # noqa: E402
from tests.eval.test_mjx_warp import short_blocks  # noqa: E402, F401


@pytest.fixture(scope="module")
def trials():
    """Two close-and-lift batches of two 256-step trials: the bars on the table, and dropped
    from 5 cm (other motions); in the first, trial 0 cut to its first block."""
    model, batch = close_and_lift_batch()
    cut = [np.minimum(batch.checkpoints[0], BLOCK - 1), batch.checkpoints[1]]
    first = dataclasses.replace(
        batch, controls=[batch.controls[0][:BLOCK], batch.controls[1]], checkpoints=np.stack(cut)
    )
    states = batch.initial_states.copy()
    z = state_slices(model)["qpos"].start + model.joint(scene.OBJECT_JOINT).qposadr[0] + 2
    states[:, z] += 0.05
    return first, dataclasses.replace(batch, initial_states=states)


@pytest.fixture(scope="module")
def alone(trials) -> tuple[np.ndarray, np.ndarray]:
    """Each batch's sensors from a chunk of its own (graph mode native, no pool)."""
    backend = mjx_backend.MjxBackend(impl="warp", graph_mode="native", pool=0)
    return tuple(backend.run(batch) for batch in trials)


class _Trickle(queue.Queue):
    """Jobs that come while the pool steps: item i is handed out from get call ``at[i]`` on
    (before it, a get finds the queue empty)."""

    def __init__(self, items: list, at: list[int]) -> None:
        super().__init__()
        self.items, self.at, self.calls = list(items), list(at), 0

    def get(self, block=True, timeout=None):
        self.calls += 1
        if not self.items or self.calls < self.at[0]:
            raise queue.Empty
        self.at.pop(0)
        return self.items.pop(0)


def test_worlds_refilled_and_narrowed_step_their_trials_as_a_chunk_would(trials, alone):
    (first, second), (first_alone, second_alone) = trials, alone
    both = dataclasses.replace(
        second,
        controls=[*second.controls, first.controls[0]],
        initial_states=np.concatenate([second.initial_states, first.initial_states[:1]]),
        checkpoints=np.concatenate([second.checkpoints, first.checkpoints[:1]]),
        models=[*second.models, first.models[0]],
    )
    backend = mjx_backend.MjxBackend(impl="warp", graph_mode="native", pool=2)
    ours = backend.run(both)
    np.testing.assert_allclose(ours[:2], second_alone, atol=1e-6)
    np.testing.assert_allclose(ours[2:], first_alone[:1], atol=1e-6)
    # Two worlds for four blocks; then the third trial alone, in a pool narrowed to one world
    # (the first of the two: no new worlds).
    assert backend.stats.pool_widths == [2, 1] and backend.stats.pool_sets == [2]
    assert backend.stats.world_steps == 4 * 2 * BLOCK + BLOCK
    assert backend.stats.trial_steps == 256 + 256 + BLOCK


def test_trials_moved_into_new_worlds_mid_way_carry_on_as_if_never_moved(
    trials, alone, monkeypatch
):
    # Iteration 1: the first batch in two worlds; its trial 0 ends after one block. 2: the pool
    # narrows to one world, trial 1 moved from world 1 to 0. 3: the second batch comes, the pool
    # widens to three worlds (trial 1 moved again). After two more blocks trial 1 ends and the
    # pool narrows to two worlds, the second batch's trial in world 2 moved to world 0. Only
    # widening past the worlds there are allocates new ones (2, then 4 worlds: twice as many).
    (first, second), (first_alone, second_alone) = trials, alone
    jobs = _Trickle([("first", first), ("second", second), None], at=[1, 4, 4])
    results = {}
    backend = mjx_backend.MjxBackend(impl="warp", graph_mode="native", pool=4)
    collecting_while_capturing = _watch_captures(monkeypatch)
    monkeypatch.setattr(mjx_backend, "TIMELINE_SECONDS", 0.0)  # an entry every round
    backend.run_queue(jobs, results.__setitem__)
    np.testing.assert_allclose(results["first"], first_alone, atol=1e-6)
    np.testing.assert_allclose(results["second"], second_alone, atol=1e-6)
    assert backend.stats.pool_widths == [2, 1, 3, 2] and backend.stats.pool_sets == [2, 4]
    blocks = [2, 1, 3, 3, 2, 2]  # worlds stepped in each block
    assert backend.stats.world_steps == sum(blocks) * BLOCK == backend.stats.trial_steps
    # The collector is off during each capture of a width's step, and no full collection
    # comes before it: one costs more than a block of steps, and a pool takes many widths.
    assert collecting_while_capturing == [False] * len(backend.stats.pool_widths)
    assert gc.isenabled()
    # The timeline: worlds, trials running and waiting after each round (trials that ended in
    # its block no longer running), then once more at the end; the last batch came in round 3.
    # Its last column: the world steps so far, the blocks' worlds summed.
    timeline = backend.stats.timeline
    counts = [entry[1:4] for entry in timeline]
    assert counts == [[2, 1, 0], [1, 1, 0], [3, 3, 0], [3, 2, 0], [2, 2, 0], [2, 0, 0], [2, 0, 0]]
    steps_so_far = [entry[4] for entry in timeline]
    assert steps_so_far == [BLOCK * s for s in itertools.accumulate(blocks)] + [sum(blocks) * BLOCK]
    assert timeline[1][0] <= backend.stats.fed_seconds <= timeline[2][0]
    # The drain: the world steps from the last batch's round (3) on, out to the pool's end.
    record = backend.stats.record()
    assert record["drain_world_steps"] == sum(blocks[2:]) * BLOCK
    assert record["pool_seconds"] == timeline[-1][0]
    # Its sixth column the GPU seconds so far: none timed on a CPU. The host's seconds until
    # the last batch came, by part, add up to them.
    assert [entry[5] for entry in timeline] == [0.0] * len(timeline)
    feeding = backend.stats.feed_host_seconds
    assert {"taking batches", "loading trials", "queueing blocks", "reading out"} <= set(feeding)
    assert sum(feeding.values()) == pytest.approx(backend.stats.fed_seconds, abs=1e-9)
    assert min(feeding.values()) >= -1e-3


@pytest.mark.parametrize("pool_block", [BLOCK, BLOCK // 2])
def test_a_trial_settled_at_a_stop_is_read_out_a_block_later_and_the_other_runs_on(
    trials, alone, monkeypatch, pool_block
):
    # The second batch's trials in two worlds, a stop at checkpoint 1 (step 50: in the first
    # block of 64 steps, the second of 32): the trial whose bar lies at y > 0 does not go on.
    # Its stop's sensors are looked at once the next block is queued, and it is read out after
    # that block; the other runs on alone, in the pool narrowed to one world.
    from eval.backends import Stops, mjx_device

    monkeypatch.setattr(mjx_device, "POOL_BLOCK_STEPS", pool_block)

    (_, second), (_, second_alone) = trials, alone
    y = second.models[0].sensor("object_pos").adr[0] + 1
    assert second_alone[0, 1, y] > 0 > second_alone[1, 1, y]
    stopping = dataclasses.replace(second, stops=Stops((1,), lambda sensors: sensors[..., y] < 0))
    backend = mjx_backend.MjxBackend(impl="warp", graph_mode="native", pool=2)
    ours = backend.run(stopping)
    np.testing.assert_allclose(ours[0, :2], second_alone[0, :2], atol=1e-6)
    assert np.isnan(ours[0, 2:]).all()
    np.testing.assert_allclose(ours[1], second_alone[1], atol=1e-6)
    assert backend.stats.pool_widths == [2, 1]
    together = (second.checkpoints[0, 1] // pool_block + 2) * pool_block  # to the next block's end
    assert backend.stats.world_steps == 2 * together + (256 - together)
    assert backend.stats.trial_steps == 256 + 51  # the settled one's steps to its stop


def test_a_stop_looked_at_after_its_trial_moved_world_finds_it_where_it_went(trials, alone):
    # A one-block trial in world 0 and a 256-step one in world 1, both passing their stop in
    # the first block: the short one has ended by the time its stop is looked at, and the other
    # has moved to world 0 of the pool narrowed to one world. It settles there all the same.
    from eval.backends import Stops

    (first, second), (first_alone, second_alone) = trials, alone
    pair = dataclasses.replace(
        second,
        models=[first.models[0], second.models[1]],
        controls=[first.controls[0], second.controls[1]],
        initial_states=np.stack([first.initial_states[0], second.initial_states[1]]),
        checkpoints=np.stack([first.checkpoints[0], second.checkpoints[1]]),
        stops=Stops((1,), lambda sensors: np.zeros(sensors.shape[:-1], bool)),
    )
    backend = mjx_backend.MjxBackend(impl="warp", graph_mode="native", pool=2)
    ours = backend.run(pair)
    assert backend.stats.pool_widths == [2, 1]
    np.testing.assert_allclose(ours[0], first_alone[0], atol=1e-6)
    np.testing.assert_allclose(ours[1, :2], second_alone[1, :2], atol=1e-6)
    assert np.isnan(ours[1, 2:]).all()


def _watch_captures(monkeypatch) -> list[bool]:
    """Whether the collector was on at each capture of a width's step, filled in as they
    come; a full collection at any time fails the test."""
    from eval.backends import mjx_device, warp_worlds

    seen: list[bool] = []
    capture = warp_worlds.Worlds._step_function
    collect = mjx_device.gc.collect

    def watched(self, data):
        seen.append(gc.isenabled())
        return capture(self, data)

    def young_only(generation: int = 2):
        assert generation < 2, "a full collection"
        return collect(generation)

    monkeypatch.setattr(warp_worlds.Worlds, "_step_function", watched)
    monkeypatch.setattr(mjx_device.gc, "collect", young_only)
    return seen


def _noted_at_each_block(monkeypatch, note) -> list:
    """``note()`` at each ``WorldPool.advance`` call, before it, filled in as they come."""
    from eval.backends.warp_pool import WorldPool

    seen: list = []
    advance = WorldPool.advance

    def noting(pool) -> None:
        seen.append(note())
        advance(pool)

    monkeypatch.setattr(WorldPool, "advance", noting)
    return seen


def test_a_pool_takes_batches_only_while_fewer_trials_than_its_width_wait(
    trials, alone, monkeypatch
):
    # A pool of two worlds: the first batch (two trials) fills what may wait, so the first block
    # steps with the other batches still queued (a stopped run drops them there); all still run
    # as each would alone.
    (first, second), (first_alone, second_alone) = trials, alone
    jobs: queue.Queue = queue.Queue()
    for job in (("first", first), ("second", second), ("again", second), None):
        jobs.put(job)
    queued_at_block = _noted_at_each_block(monkeypatch, jobs.qsize)
    results = {}
    backend = mjx_backend.MjxBackend(impl="warp", graph_mode="native", pool=2)
    backend.run_queue(jobs, results.__setitem__)
    assert queued_at_block[0] == 3  # "second", "again" and the end
    assert queued_at_block[-1] == 0
    np.testing.assert_allclose(results["first"], first_alone, atol=1e-6)
    np.testing.assert_allclose(results["second"], second_alone, atol=1e-6)
    np.testing.assert_allclose(results["again"], results["second"], atol=1e-6)


def test_the_pool_steps_with_quick_thread_switches_and_leaves_them_as_they_were(
    trials, alone, monkeypatch
):
    import sys

    from eval.backends.mjx_device import SWITCH_SECONDS

    seen = _noted_at_each_block(monkeypatch, sys.getswitchinterval)
    before = sys.getswitchinterval()
    backend = mjx_backend.MjxBackend(impl="warp", graph_mode="native", pool=2)
    np.testing.assert_allclose(backend.run(trials[1]), alone[1], atol=1e-6)
    assert seen == pytest.approx([SWITCH_SECONDS] * len(seen)) and len(seen) == 4  # blocks
    assert sys.getswitchinterval() == before > 10 * SWITCH_SECONDS


def test_host_buffers_are_reused_an_index_arrays_once_waited_for_a_downloads_once_given_back(
    monkeypatch,
):
    # A pinned allocation or free synchronises the device: after a first round of a block's
    # copies (an index array; a download, with its own index array), the rounds after it make
    # no host buffer; a download not yet given back keeps its buffer and what it holds.
    import warp as wp

    from eval.backends.warp_stage import Staging

    made: set[int] = set()
    spare_buffer = Staging._spare_buffer

    def noting(self, size, dtype):
        buffer = spare_buffer(self, size, dtype)
        made.add(buffer.ptr)
        return buffer

    monkeypatch.setattr(Staging, "_spare_buffer", noting)
    staging = Staging(wp.get_device("cpu"), None)
    rows = wp.array(np.arange(8, dtype=np.float32).reshape(4, 2), dtype=wp.float32)
    for _ in range(4):
        got = staging.download(rows, staging.indices([2, 0]))
        staging.wait(staging.mark())
        np.testing.assert_array_equal(got.numpy(), [[4, 5], [0, 1]])
        staging.give_back(got)
        assert len(made) == 3
    held = staging.download(rows, staging.indices([3]))
    staging.wait(staging.mark())
    other = staging.download(rows, staging.indices([1]))  # the spare one is held: a new one
    assert other.ptr != held.ptr
    staging.wait(staging.mark())
    np.testing.assert_array_equal(held.numpy(), [[6, 7]])
    np.testing.assert_array_equal(other.numpy(), [[2, 3]])
    # Uploads of 3, 3, 4 and 4 rows: two slots of 4 serve all four (and hold what they were sent)
    made.clear()
    for n in (3, 3, 4, 4):
        sent = staging.upload("x", np.arange(n, dtype=np.float32)[:, None] + n, wp.float32)
        np.testing.assert_array_equal(sent.numpy()[:, 0], np.arange(n) + n)
        staging.wait(staging.mark())
    assert len(made) == 2


def test_the_timeline_sums_the_gpu_seconds_of_the_blocks_queued_by_each_entry():
    from eval.backends.mjx_stats import MjxStats

    stats = MjxStats(timeline=[[1.0, 2, 2, 0, 10], [2.0, 2, 1, 0, 20], [3.5, 1, 0, 0, 25]])
    # queued at 0.5 and 1.0 s (by the first entry, the second on its time), 1.7 s, 3.6 s
    stats.add_gpu_seconds([(0.5, 0.2), (1.0, 0.3), (1.7, 0.4), (3.6, 0.5)])
    assert [entry[5] for entry in stats.timeline] == [0.5, 0.9, 0.9]
    assert stats.gpu_seconds == pytest.approx(1.4)


def test_the_feeds_host_seconds_add_up_to_its_seconds_as_the_manifest_says_them():
    from eval.backends.mjx_stats import MjxStats

    stats = MjxStats()
    # four parts of 100.4 ms each, said as 0.100 s: the rest is what those leave of the 1.000 s
    parts = {"loading trials": 0.1004, "queueing blocks": 0.1004, "reading out": 0.1004}
    stats.note_feed_host(1.0, 0.1004, parts)
    assert stats.feed_host_seconds["taking batches"] == 0.1
    assert stats.feed_host_seconds["the loop's rest"] == 0.6
    assert sum(stats.feed_host_seconds.values()) == pytest.approx(1.0, abs=1e-9)


def test_the_width_fits_the_work_to_a_quantum_and_sets_grow_twofold():
    from eval.backends.warp_pool import next_width, set_capacity

    quantum, widest = 256, 16384
    assert next_width(1, quantum, widest) == 256  # never below one quantum
    assert next_width(256, quantum, widest) == 256
    assert next_width(257, quantum, widest) == 512  # rounded up: every trial gets a world
    assert next_width(6019, quantum, widest) == 6144
    assert next_width(40000, quantum, widest) == 16384  # never past the widest
    assert set_capacity(256, 0, widest) == 1024  # the first set: a 16th of the widest
    assert set_capacity(1280, 1024, widest) == 2048  # outgrown: twice the set before
    assert set_capacity(5120, 2048, widest) == 5120  # at least the width asked for
    assert set_capacity(9216, 8192, widest) == 16384  # twice, but never past the widest
    assert set_capacity(3072, 4096, widest) == 4096  # fits: a rebuild for length or contacts


def test_new_worlds_hold_the_models_value_of_each_per_world_field_in_every_row():
    from mujoco.mjx.third_party import mujoco_warp as mjw

    from eval.backends.mjx_device import constraint_rows, warp_model
    from eval.backends.warp_worlds import Worlds

    model = warp_model(close_and_lift_batch()[0])
    fields = ("geom_friction", "geom_rbound", "body_mass")
    rows = constraint_rows(model, 8)
    worlds = Worlds(model, mjw.put_model(model), fields, 3, BLOCK, 1, 8, rows, None, field_rows=5)
    for name in fields:  # as many rows as asked for, more than the worlds (a pool's widest)
        expected = np.repeat(getattr(model, name)[None], 5, axis=0).astype(np.float32)
        np.testing.assert_array_equal(getattr(worlds.model, name).numpy(), expected)


def test_the_first_worlds_of_a_set_look_as_make_data_makes_that_many_in_its_memory():
    import dataclasses

    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw
    from mujoco.mjx.third_party.mujoco_warp._src import types

    from eval.backends.mjx_device import constraint_rows, warp_model
    from eval.backends.warp_worlds import first_worlds

    model = warp_model(close_and_lift_batch()[0])
    njmax = constraint_rows(model, 8)
    six = mjw.make_data(model, nworld=6, naconmax=6 * 8, njmax=njmax)
    two = mjw.make_data(model, nworld=2, naconmax=2 * 8, njmax=njmax)
    view = first_worlds(six, 2, 8)

    def compare(ours, theirs, whole, kind) -> int:
        arrays = 0
        for spec in dataclasses.fields(kind):
            mine, made, full = (getattr(x, spec.name) for x in (ours, theirs, whole))
            if dataclasses.is_dataclass(spec.type):
                arrays += compare(mine, made, full, spec.type)
            elif isinstance(made, wp.array):
                assert mine.shape == made.shape, spec.name
                assert not mine.size or mine.ptr == full.ptr, spec.name  # a view, not a copy
                arrays += 1
            else:
                assert mine == made, spec.name
        return arrays

    assert compare(view, two, six, types.Data) > 100
    assert (view.nworld, view.naconmax, view.qpos.shape) == (2, 16, (2, model.nq))
