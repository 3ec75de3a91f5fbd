"""Render, plan and IK in worker processes while the backend simulates the trials already planned.

The main process keeps the one backend (its compilations, the GPU); each worker builds the scenes
it needs once (objects come from the decomposition cache) and returns the rows that ended before
simulation, the trials ready to simulate and its seconds per stage. A simulation thread takes
batches as they fill (one object's, or any objects' on a padded scene), so physics overlaps the
host work of the next trials.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import queue
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager

from tqdm import tqdm

from eval.config import RunConfig
from eval.protocol import ProtocolConfig
from eval.render import DepthCamera
from eval.runner import (
    Pending,
    PreparedObject,
    make_batch,
    open_camera,
    prepare_objects,
    prepare_trials,
    record_traces,
    simulate,
)
from eval.sampling import TrialSpec
from eval.timer import Timer
from mjcf.padded import PaddedScene

TASK_TRIALS = 8  # trials per task: small enough to spread, large enough to amortise a camera
_SINGLE_THREADED = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

_worker: dict = {}


def process_count(config: RunConfig, trials: int) -> int:
    """Worker processes for ``trials``: ``config.workers`` (0: every core), at most one a task."""
    wanted = config.workers or os.cpu_count() or 1
    return max(1, min(wanted, math.ceil(trials / TASK_TRIALS)))


def _start_worker(config: RunConfig, protocol: ProtocolConfig) -> None:
    _worker.update(config=config, protocol=protocol, objects={})


def _prepare_task(name: str, trials: list[TrialSpec]) -> tuple[list[dict], list[Pending], dict]:
    config, protocol, objects = _worker["config"], _worker["protocol"], _worker["objects"]
    timer = Timer()
    if name not in objects:
        objects[name] = prepare_objects(dataclasses.replace(config, objects=(name,)), timer)[name]
    rows: list[dict] = []
    camera = _camera(name)
    pending = prepare_trials(objects[name], trials, config, protocol, timer, rows, camera=camera)
    return rows, pending, dict(timer.seconds)


def _camera(name: str) -> DepthCamera:
    """The worker's camera on object ``name``'s scene, kept open for the next task (tasks come
    object by object; opening an OpenGL context costs ~70 ms). One at a time: with several open,
    rendering took 40 % longer on a CPU (Mesa)."""
    current = _worker.get("camera")
    if current is None or current[0] != name:
        if current is not None:
            current[1].close()
        _worker["camera"] = name, open_camera(_worker["objects"][name])
    return _worker["camera"][1]


@contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Workers inherit one BLAS thread each: N processes, not N times the cores in threads."""
    saved = {name: os.environ.get(name) for name in _SINGLE_THREADED}
    os.environ.update(dict.fromkeys(_SINGLE_THREADED, "1"))
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def take_full_batches(ready: list[Pending], size: int) -> list[list[Pending]]:
    """The batches of ``size`` trials that ``ready`` holds, taken out of it; the rest waits
    (a batch a little over the backend's chunk would cost it a second, mostly padded chunk)."""
    full = len(ready) // size * size
    batches = [ready[i : i + size] for i in range(0, full, size)]
    del ready[:full]
    return batches


class _Simulator:
    """A thread that simulates the queued batches on the backend: one after another, or
    handed to a backend that takes a queue (``run_queue``) as they come."""

    def __init__(self, loop: Callable[[queue.Queue], None]) -> None:
        self.jobs: queue.Queue = queue.Queue()
        self.error: BaseException | None = None
        self._loop = loop
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self._loop(self.jobs)
        except BaseException as exc:  # re-raised in the main thread by close()
            self.error = exc
            while self.jobs.get() is not None:  # let the producer finish
                pass

    def close(self) -> None:
        self.jobs.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error


def run_in_processes(
    config: RunConfig,
    protocol: ProtocolConfig,
    prepared: dict[str, PreparedObject],
    trials: list[TrialSpec],
    backend,
    timer: Timer,
    bar: tqdm,
    processes: int,
    padded: PaddedScene | None = None,
) -> list[dict]:
    """Every trial's row: host stages in ``processes`` workers, physics on ``backend`` here.

    Batches hold one object's trials, or any objects' on the ``padded`` scene. ``timer`` gets
    the workers' summed seconds per stage (process time, not wall time), the wall time until
    the last trial was planned (``host_wall``) and the physics wall time.
    """
    rows: list[dict] = []
    tasks = [
        (name, group[i : i + TASK_TRIALS])
        for name in prepared
        for group in [[t for t in trials if t.object == name]]
        for i in range(0, len(group), TASK_TRIALS)
    ]

    def group(name: str) -> str | None:  # the batch a trial of ``name`` joins
        return None if padded else name

    tasks_left = Counter(group(name) for name, _ in tasks)
    ready: dict[str | None, list[Pending]] = defaultdict(list)
    batch_size = backend.chunk
    queued = hasattr(backend, "run_queue")

    def one_by_one(jobs: queue.Queue) -> None:
        while (pending := jobs.get()) is not None:
            simulate(prepared, pending, config, protocol, timer, rows, bar, backend, padded)

    def as_they_come(jobs: queue.Queue) -> None:
        def done(group: list[Pending], traces) -> None:
            record_traces(prepared, group, traces, protocol, rows, bar)

        timer.seconds["physics"] += backend.run_queue(jobs, done)

    simulator = _Simulator(as_they_come if queued else one_by_one)

    def submit(pending: list[Pending]) -> None:  # pending: one batch's trials (see group)
        job = (pending, make_batch(prepared, pending, padded)) if queued else pending
        simulator.jobs.put(job)

    start = time.perf_counter()
    try:
        with (
            _single_threaded_children(),
            ProcessPoolExecutor(
                processes,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_worker,
                initargs=(config, protocol),
            ) as pool,
        ):
            futures = {pool.submit(_prepare_task, name, shard): name for name, shard in tasks}
            for future in as_completed(futures):
                key = group(futures[future])
                done, pending, seconds = future.result()
                rows.extend(done)
                bar.update(len(done))
                for stage, value in seconds.items():
                    timer.seconds[stage] += value
                ready[key].extend(pending)
                tasks_left[key] -= 1
                for batch in take_full_batches(ready[key], batch_size):
                    submit(batch)
                if ready[key] and not tasks_left[key]:
                    submit(ready.pop(key))
        timer.seconds["host_wall"] += time.perf_counter() - start
    finally:
        simulator.close()
    return rows
