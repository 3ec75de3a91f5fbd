"""How planned trials are grouped into backend batches, and what a worker process builds."""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import time
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest

from eval.config import RunConfig
from eval.execution import dispatch, feeding, host_worker, local, spawning, whereabouts
from eval.execution.dispatch import run_points
from eval.execution.points import point_tasks
from eval.execution.whereabouts import Whereabouts
from eval.timer import Timer
from eval.trial import objects
from eval.trial.objects import prepare_objects
from eval.trial.prepare import prepare_trials, trial_specs
from eval.trial.protocol import ProtocolConfig


def test_only_full_batches_are_taken_and_the_rest_waits():
    ready = list(range(37))
    batches = feeding.take_full_batches(ready, 16)
    assert batches == [list(range(16)), list(range(16, 32))]
    assert ready == [32, 33, 34, 35, 36]
    assert feeding.take_full_batches(ready, 16) == [] and len(ready) == 5


def test_controls_come_in_float32_for_the_mjx_backend_as_its_paths_would_cast_them():
    config = RunConfig(objects=("tube",), poses=1, reps=1, methods=("denoun",))
    item = prepare_objects(config, Timer())["tube"]
    trials = trial_specs(config, {"tube": item})
    _, cpu = prepare_trials(item, trials, config, ProtocolConfig(), Timer())
    mjx_config = dataclasses.replace(config, backend="mjx")
    _, mjx = prepare_trials(item, trials, mjx_config, ProtocolConfig(), Timer())
    assert cpu and len(mjx) == len(cpu)
    for ours, theirs in zip(mjx, cpu, strict=True):
        assert theirs.controls.dtype == np.float64 and ours.controls.dtype == np.float32
        np.testing.assert_array_equal(ours.controls, theirs.controls.astype(np.float32))
        np.testing.assert_array_equal(ours.state, theirs.state)
        np.testing.assert_array_equal(ours.checkpoints, theirs.checkpoints)


def test_a_worker_plans_from_the_parts_it_is_sent_without_rebuilding_them(monkeypatch):
    config = RunConfig(objects=("tube",), poses=1, reps=1, methods=("denoun",))
    item = prepare_objects(config, Timer())["tube"]
    trials = trial_specs(config, {"tube": item})
    here_done, here = prepare_trials(item, trials, config, ProtocolConfig(), Timer())
    assert here, "the trial must reach the simulation to be compared"

    def rebuild(*_):
        raise AssertionError("the worker rebuilt the parts it was sent")

    monkeypatch.setattr(objects, "object_parts", rebuild)
    monkeypatch.setattr(host_worker, "_worker", {})
    host_worker.start_worker([config], ProtocolConfig(), Whereabouts(1))
    try:
        ((done, pending, seconds),) = host_worker.prepare_task(0, (0,), "tube", item.parts, trials)
    finally:  # the worker's camera, once it has opened it
        if "camera" in host_worker._worker:
            host_worker._worker["camera"][1].close()
    assert len(done) == len(here_done) and len(pending) == len(here)
    np.testing.assert_array_equal(pending[0].state, here[0].state)
    np.testing.assert_array_equal(pending[0].controls, here[0].controls)
    assert seconds["build"] > 0  # the scene, compiled in the worker


def test_a_shard_is_one_task_for_the_points_that_see_its_trials_alike():
    base = RunConfig(objects=("tube",), poses=1, reps=spawning.SHARD_TRIALS, methods=("denoun",))
    item = prepare_objects(base, Timer())["tube"]
    trials = trial_specs(base, {"tube": item})  # one shard
    configs = [
        dataclasses.replace(base, h=0.2),
        dataclasses.replace(base, h=0.3, crop_z_max=0.4),  # what is done with a view
        dataclasses.replace(base, noise="simple"),  # another view
        dataclasses.replace(base, friction=0.8),  # another scene
        dataclasses.replace(base, h=0.35),
    ]
    points = [
        SimpleNamespace(config=c, left=trials, simulation=SimpleNamespace(prepared={"tube": item}))
        for c in configs
    ]
    points.append(  # the first point's trials less one (resumed): another shard
        SimpleNamespace(config=configs[0], left=trials[1:], simulation=points[0].simulation)
    )
    tasks = point_tasks(points)
    assert [numbers for numbers, *_ in tasks] == [(0, 1, 4), (2,), (3,), (5,)]
    assert all(name == "tube" for _, name, _, _ in tasks)
    assert [len(shard) for *_, shard in tasks] == [len(trials)] * 3 + [len(trials) - 1]


class _OneThreadPool(ThreadPoolExecutor):
    """The worker pool as one thread, so the test sees which shards were started."""

    def __init__(self, _processes, mp_context, initializer, initargs):
        super().__init__(1, initializer=initializer, initargs=initargs)


def _ended(worker: multiprocessing.Process) -> bool:
    """Whether a worker process has exited: its pid gone (the pool's own thread may reap it
    first, and then ``is_alive`` can still say yes for a while)."""
    worker.join(timeout=10)
    try:
        os.kill(worker.pid, 0)
    except ProcessLookupError:
        return True
    return worker.exitcode is not None


# Two shards of 8 trials: two workers.
TWO_SHARDS = RunConfig(objects=("tube",), poses=1, reps=16, methods=("denoun",), workers=2)


@pytest.fixture
def no_backend(monkeypatch):
    """Runs whose backend cannot be made: the worker processes spawned since the test began
    (``new``) and those alive when the run asked for its backend (``seen``)."""
    before = set(multiprocessing.active_children())  # another test's, still ending
    seen = []

    def make_backend(config):  # a GPU host's JAX and MuJoCo Warp imports take seconds here
        seen.extend(set(multiprocessing.active_children()) - before)
        raise RuntimeError("no backend here")

    monkeypatch.setattr(dispatch, "make_backend", make_backend)
    new = lambda: set(multiprocessing.active_children()) - before  # noqa: E731
    return new, seen


def test_a_runs_workers_start_before_its_backend_is_made_and_end_when_it_fails(no_backend):
    _, workers = no_backend
    with pytest.raises(RuntimeError, match="no backend here"):
        run_points([TWO_SHARDS])
    assert len(workers) == 2  # both workers spawned
    assert all(_ended(worker) for worker in workers)  # and ended with the run


def test_workers_spawned_ahead_of_a_run_are_the_ones_it_plans_in(no_backend):
    # What ``graspeval run`` does: the workers spawned before its imports; the run, given an
    # equal config, takes them rather than spawning its own.
    new, seen = no_backend
    with spawning.workers_ahead([TWO_SHARDS]):
        ahead = new()
        with pytest.raises(RuntimeError, match="no backend here"):
            run_points([dataclasses.replace(TWO_SHARDS)])
    assert len(ahead) == 2 and set(seen) == ahead  # no other worker spawned
    assert all(_ended(worker) for worker in ahead)


def test_workers_spawned_ahead_for_another_run_are_left_and_end_with_their_block(no_backend):
    new, seen = no_backend
    with spawning.workers_ahead([TWO_SHARDS]):
        ahead = new()
        with pytest.raises(RuntimeError, match="no backend here"):
            run_points([dataclasses.replace(TWO_SHARDS, seed=1)])
        assert all(worker.is_alive() for worker in ahead)  # not the run's: left alone
    assert len(seen) == 4 and ahead < set(seen)  # the run spawned its own two
    assert all(_ended(worker) for worker in ahead)


def test_a_failed_shard_stops_the_run_without_planning_the_shards_still_queued(monkeypatch):
    started = []

    def prepare(task, points, name, parts, trials):
        started.append(name)
        if len(started) == 1:
            raise RuntimeError("the planner crashed")
        time.sleep(2)  # the shard running when the run stops, which it waits for
        return [([], [], {})]

    monkeypatch.setattr(whereabouts, "ProcessPoolExecutor", _OneThreadPool)
    monkeypatch.setattr(local, "prepare_task", prepare)
    config = RunConfig(objects=("tube",), poses=3, reps=8, methods=("denoun",), workers=2)
    shards = math.ceil(config.poses * config.reps / spawning.SHARD_TRIALS)
    with pytest.raises(RuntimeError, match="the planner crashed"):
        run_points([config])
    assert shards > 2 and len(started) <= 2  # the first, and at most the one after it


def test_a_stopped_run_simulates_no_more_than_the_batch_under_way(monkeypatch):
    from eval.backends.cpu import CpuBackend
    from eval.execution.batches import Simulation

    config = RunConfig(
        objects=("tube", "gloves", "duct_tape", "screwdriver"), poses=1, reps=3,
        methods=("denoun",), workers=2,
    )  # fmt: skip
    planned, simulated = [], []

    def prepare(task, points, name, parts, trials):  # each object's shard a batch of its own
        planned.append(name)
        if len(planned) == len(config.objects):
            raise KeyboardInterrupt  # Ctrl-C with three batches handed to the simulation
        return [([], [name], {})]

    def simulate(self, jobs, done) -> float:
        while (job := jobs.get()) is not None:
            simulated.append(job[1])
            time.sleep(1.0)
        return 0.0

    monkeypatch.setattr(whereabouts, "ProcessPoolExecutor", _OneThreadPool)
    monkeypatch.setattr(local, "prepare_task", prepare)
    monkeypatch.setattr(Simulation, "batch", lambda self, group: group)
    monkeypatch.setattr(CpuBackend, "run_queue", simulate)
    with pytest.raises(KeyboardInterrupt):
        run_points([config])
    assert len(planned) == 4 and len(simulated) <= 2  # of the 3: the first, at most another


def test_ctrl_c_while_the_run_waits_for_its_simulation_drops_the_batches_queued():
    import signal
    import threading

    simulated = []

    def loop(jobs) -> None:
        while (job := jobs.get()) is not None:
            simulated.append(job)
            time.sleep(0.5)

    simulator = feeding.Simulator(loop)
    for job in range(5):
        simulator.put(job)
    main = threading.main_thread().ident
    # a real Ctrl-C, handled as Python does from a terminal (a background job ignores SIGINT)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Timer(0.2, signal.pthread_kill, (main, signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt):
            simulator.close()
    finally:
        signal.signal(signal.SIGINT, before)
    # an interrupted join may report the thread ended while it runs on: wait as long as the
    # four jobs left would take, then count
    time.sleep(2.5)
    assert simulated == [0]  # the job under way, then none


def test_a_worker_imports_what_a_shard_needs_not_the_main_process_results():
    # What a spawned worker imports for its task and its start: pandas and scipy.stats (the
    # journal's and the results') are the main process's, 0.6 s of each worker's start here.
    import subprocess
    import sys

    check = (
        "import sys, eval.execution.host_worker, eval.execution.whereabouts; "
        "print(sorted(m for m in ('pandas', 'scipy.stats', 'eval.results') if m in sys.modules))"
    )
    command = [sys.executable, "-c", check]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
