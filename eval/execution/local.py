"""Render, plan and IK in worker processes while the backend simulates the trials already planned.

The main process keeps the one backend (its compilations, the GPU); each worker builds the scenes
it needs once, from the object parts the main process already has (sent with each task: an
object's are a few kilobytes), and returns the rows that ended before simulation, the trials
ready to simulate and its seconds per stage. A simulation thread takes batches as they fill (one
object's, or those of objects padded into one structure), so physics overlaps the host work of
the next trials.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

from tqdm import tqdm

from eval.execution.feeding import Batcher
from eval.execution.host_worker import prepare_task, start_worker
from eval.execution.points import Point, point_tasks
from eval.execution.solo import SoloWorker
from eval.execution.whereabouts import SpawnedWorkers, WatchedPool
from eval.execution.worker_deaths import Isolation


def run_in_processes(
    points: list[Point],
    bar: tqdm,
    processes: int,
    spawned: SpawnedWorkers | None = None,
    backend: Callable[[], None] | None = None,
) -> None:
    """Every row of every point, into its ``Point``: host stages in ``processes`` workers (the
    first of them ``spawned``, when given: started by ``start_workers`` with these points'
    configs), physics on the points' one backend here. ``backend()``, when given, puts the
    points on their backend once the workers have their tasks: they plan while it is made
    (the mjx backend's JAX, MuJoCo Warp and device: 3.6-4.5 s on a GPU host).

    Batches hold one object's trials of one point, or those of a point's objects on one padded
    scene. Each point's timer gets the workers' summed seconds per stage of its trials (process
    time, not wall time); every timer the wall time until the last trial was planned
    (``host_wall``) and the physics wall time. A worker process that dies takes its pool with it:
    the trials it was in are prepared again alone (``worker_deaths``) and the rest in a new pool.
    """
    tasks = dict(enumerate(point_tasks(points)))
    initargs = [p.config for p in points], points[0].simulation.protocol
    start = time.perf_counter()
    where: dict[int, tuple[int, str]] = {}
    pool = _pool(tasks, processes, initargs, where, spawned, bar) if tasks else None
    try:
        if backend is not None:
            backend()
        batches = Batcher(points, bar)
    except BaseException:
        if pool is not None:
            pool.close()
        raise
    batches.expect(
        (number, name, len(shard))
        for numbers, name, _, shard in tasks.values()
        for number in numbers
    )
    try:
        isolation = Isolation(points, SoloWorker(start_worker, initargs, prepare_task))
        try:
            while pool is not None:
                left = _prepare_in_pool(pool, tasks, batches)
                tasks = isolation.retry(left, where, batches.add) if left else {}
                where = {}  # a pool after a worker's death starts afresh
                pool = _pool(tasks, processes, initargs, where, None, bar) if tasks else None
        finally:
            isolation.close()
        for point in points:
            point.timer.seconds["host_wall"] += time.perf_counter() - start
        points[0].timer.milestones.reach("all trials planned")
    except BaseException:  # stopped, or failed: nor simulate the batches still waiting
        if pool is not None:
            pool.close()
        batches.abandon()
        raise
    finally:
        batches.close()


def _pool(
    tasks: dict[int, tuple],
    processes: int,
    initargs: tuple,
    where: dict[int, tuple[int, str]],
    spawned: SpawnedWorkers | None,
    bar: tqdm,
) -> WatchedPool:
    """``tasks`` handed to a pool of ``processes`` workers (or ``spawned``'s), ``where`` to
    hold where each was if one dies."""
    # the workers start and build their scenes before the first trial is counted
    bar.set_postfix_str(f"{processes} workers starting")
    return WatchedPool(prepare_task, tasks, processes, start_worker, initargs, where, spawned)


def _prepare_in_pool(
    pool: WatchedPool, tasks: dict[int, tuple], batches: Batcher
) -> dict[int, tuple]:
    """The results of ``pool``'s ``tasks``, each handed to ``batches`` as it comes; returns the
    tasks left unfinished by a worker's death (none when all finished)."""
    left = dict(tasks)
    with contextlib.closing(pool) as done:
        for task, results in done:
            numbers, name, _, trials = left.pop(task)
            for number, result in zip(numbers, results, strict=True):
                batches.add(number, name, result, len(trials))
    return left
