"""Render, plan and IK in worker processes while the backend simulates the trials already planned.

The main process keeps the one backend (its compilations, the GPU); each worker builds the scenes
it needs once, from the object parts the main process already has (sent with each task: an
object's are a few kilobytes), and returns the rows that ended before simulation, the trials
ready to simulate and its seconds per stage. A simulation thread takes batches as they fill (one
object's, or those of objects padded into one structure), so physics overlaps the host work of
the next trials.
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
from eval.execution.batches import SHARD_TRIALS, shards
from eval.execution.points import Point, objects_key
from eval.timer import Timer
from eval.trial.objects import ObjectParts, prepare_objects
from eval.trial.prepare import Pending, open_camera, prepare_trials
from eval.trial.protocol import ProtocolConfig
from eval.trial.render import DepthCamera
from eval.trial.sampling import TrialSpec

_SINGLE_THREADED = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

_worker: dict = {}


def process_count(config: RunConfig, trials: int) -> int:
    """Worker processes for ``trials``: ``config.workers`` (0: every core), at most one a task."""
    wanted = config.workers or os.cpu_count() or 1
    return max(1, min(wanted, math.ceil(trials / SHARD_TRIALS)))


def _start_worker(configs: list[RunConfig], protocol: ProtocolConfig) -> None:
    _worker.update(configs=configs, protocol=protocol, objects={})


def _prepare_task(
    point: int, name: str, parts: ObjectParts, trials: list[TrialSpec]
) -> tuple[list[dict], list[Pending], dict]:
    config, protocol, objects = _worker["configs"][point], _worker["protocol"], _worker["objects"]
    timer = Timer()
    key = objects_key(config), name  # points that share their objects build them once
    if key not in objects:
        one = dataclasses.replace(config, objects=(name,))
        objects[key] = prepare_objects(one, timer, show_progress=False, parts={name: parts})[name]
    done, pending = prepare_trials(objects[key], trials, config, protocol, timer, _camera(key))
    return done, pending, dict(timer.seconds)


def _camera(key: tuple) -> DepthCamera:
    """The worker's camera on the scene of object ``key``, kept open for the next task (tasks
    come object by object; opening an OpenGL context costs ~70 ms). One at a time: with several
    open, rendering took 40 % longer on a CPU (Mesa)."""
    current = _worker.get("camera")
    if current is None or current[0] != key:
        if current is not None:
            current[1].close()
        _worker["camera"] = key, open_camera(_worker["objects"][key])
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
        except BaseException as exc:  # re-raised in the main thread by close() or put()
            self.error = exc

    def put(self, job: object) -> None:
        """Queues a job (the queue is unbounded: the producer never waits).

        Raises:
            BaseException: the simulation thread's error, once it has failed: planning more
                trials would be for nothing.
        """
        if self.error is not None:
            raise self.error
        self.jobs.put(job)

    def drop_queued(self) -> None:
        """Forgets the jobs not yet started: only the one under way is finished."""
        try:
            while True:
                self.jobs.get_nowait()
        except queue.Empty:
            pass

    def close(self) -> None:
        """Waits for the jobs queued; stopped while waiting (Ctrl-C), drops them and leaves
        the thread to end with the one under way."""
        self.jobs.put(None)
        try:
            self.thread.join()
        except BaseException:
            self.drop_queued()
            self.jobs.put(None)  # the end, dropped with them
            raise
        if self.error is not None:
            raise self.error


def run_in_processes(points: list[Point], bar: tqdm, processes: int) -> None:
    """Every row of every point, into its ``Point``: host stages in ``processes`` workers,
    physics on the points' one backend here.

    Batches hold one object's trials of one point, or those of a point's objects on one padded
    scene. Each point's timer gets the workers' summed seconds per stage of its trials (process
    time, not wall time); every timer the wall time until the last trial was planned
    (``host_wall``) and the physics wall time.
    """
    batches = _Batcher(points, bar)
    tasks = [
        (number, name, point.simulation.prepared[name].parts, shard)
        for number, point in enumerate(points)
        for name, shard in shards(tuple(point.simulation.prepared), point.left)
    ]
    batches.expect(task[:2] for task in tasks)
    start = time.perf_counter()
    try:
        with (
            _single_threaded_children(),
            ProcessPoolExecutor(
                processes,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_worker,
                initargs=([p.config for p in points], points[0].simulation.protocol),
            ) as pool,
        ):
            futures = {pool.submit(_prepare_task, *task): task[:2] for task in tasks}
            # the workers start and build their scenes before the first trial is counted
            bar.set_postfix_str(f"{processes} workers starting")
            planned = 0
            try:
                for future in as_completed(futures):
                    done, pending, seconds = future.result()
                    number, name = futures[future]
                    points[number].add(done)
                    planned += len(done) + len(pending)
                    bar.set_postfix_str(f"planned {planned}", refresh=False)
                    bar.update(len(done))
                    for stage, value in seconds.items():
                        points[number].timer.seconds[stage] += value
                    batches.add(number, name, pending)
            except BaseException:  # a failed worker or backend, Ctrl-C: plan no more shards
                pool.shutdown(wait=False, cancel_futures=True)
                raise
        for point in points:
            point.timer.seconds["host_wall"] += time.perf_counter() - start
    except BaseException:  # stopped, or failed: nor simulate the batches still waiting
        batches.abandon()
        raise
    finally:
        batches.close()


class _Batcher:
    """Fills the backend's batches as the workers' shards come back, and hands each full one
    (or a group's last, once all its shards are in) to the simulation thread. A group is a
    point's trials of one object, or of the objects that share a padded structure."""

    def __init__(self, points: list[Point], bar: tqdm) -> None:
        self.points = points
        self.ready: dict[tuple, list[Pending]] = defaultdict(list)
        self.shards_left: Counter = Counter()
        backend = points[0].simulation.backend
        self._queued = backend.takes_queue

        def one_by_one(jobs: queue.Queue) -> None:
            while (job := jobs.get()) is not None:
                number, pending = job
                points[number].add(points[number].simulation.run(pending, bar))

        def as_they_come(jobs: queue.Queue) -> None:
            def done(key: tuple, traces) -> None:
                number, group = key
                points[number].add(points[number].simulation.record(group, traces, bar))

            seconds = backend.run_queue(jobs, done)
            for point in points:
                point.timer.seconds["physics"] += seconds

        self._simulator = _Simulator(as_they_come if self._queued else one_by_one)

    def _group(self, number: int, name: str) -> tuple:
        """The batch a trial of object ``name`` of point ``number`` joins."""
        return number, self.points[number].simulation.structure(name)

    def expect(self, tasks) -> None:
        """Counts the shards each batch group waits for (``tasks``: point number, object)."""
        self.shards_left.update(self._group(number, name) for number, name in tasks)

    def add(self, number: int, name: str, pending: list[Pending]) -> None:
        """A shard of object ``name`` of point ``number`` is back with ``pending`` trials."""
        key = self._group(number, name)
        self.ready[key].extend(pending)
        self.shards_left[key] -= 1
        chunk = self.points[number].simulation.backend.chunk
        for batch in take_full_batches(self.ready[key], chunk):
            self._submit(number, batch)
        if self.ready[key] and not self.shards_left[key]:
            self._submit(number, self.ready.pop(key))

    def _submit(self, number: int, pending: list[Pending]) -> None:
        if self._queued:
            job = (number, pending), self.points[number].simulation.batch(pending)
        else:
            job = number, pending
        self._simulator.put(job)

    def abandon(self) -> None:
        """Drops the batches queued and not yet started (a run stopped or failed)."""
        self._simulator.drop_queued()

    def close(self) -> None:
        """Waits for the simulation thread (re-raising its error)."""
        self._simulator.close()
