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
import dataclasses
import math
import os
import time

from tqdm import tqdm

from eval.config import RunConfig
from eval.execution.batches import SHARD_TRIALS, shards
from eval.execution.feeding import Batcher
from eval.execution.points import Point, objects_key
from eval.execution.solo import SoloWorker
from eval.execution.whereabouts import WatchedTimer, Whereabouts, watched_pool
from eval.execution.worker_deaths import Isolation
from eval.trial.objects import ObjectParts, prepare_objects
from eval.trial.prepare import Pending, open_camera, prepare_trials
from eval.trial.protocol import ProtocolConfig
from eval.trial.render import DepthCamera
from eval.trial.sampling import TrialSpec
from graspgen.planners import BUILTINS

_worker: dict = {}


def process_count(config: RunConfig, trials: int) -> int:
    """Worker processes for ``trials``: ``config.workers`` (0: every core), at most one a task."""
    wanted = config.workers or os.cpu_count() or 1
    return max(1, min(wanted, math.ceil(trials / SHARD_TRIALS)))


def plans_in_workers(configs: list[RunConfig], processes: int) -> bool:
    """Whether trials are prepared in worker processes rather than here: with more than one,
    and with one where a plug-in planner is run (a plug-in's crash, a segfault in its C
    extension, must not take the run with it: a first small run of a new planner is one
    shard) unless ``--workers 1`` asked for this process."""
    plugins = any(m not in BUILTINS for c in configs for m in c.methods)
    return processes > 1 or (plugins and configs[0].workers != 1)


def _start_worker(
    configs: list[RunConfig], protocol: ProtocolConfig, whereabouts: Whereabouts
) -> None:
    whereabouts.claim()
    _worker.update(configs=configs, protocol=protocol, objects={}, whereabouts=whereabouts)


def _prepare_task(
    task: int,
    point: int,
    name: str,
    parts: ObjectParts,
    trials: list[TrialSpec],
    methods: tuple[str, ...] | None = None,
) -> tuple[list[dict], list[Pending], dict]:
    """Shard ``task``: ``trials`` of object ``name`` of point ``point`` (its ``methods`` only,
    when given), its whereabouts kept as it goes."""
    config, protocol, objects = _worker["configs"][point], _worker["protocol"], _worker["objects"]
    whereabouts = _worker["whereabouts"]
    whereabouts.task(task)
    timer = WatchedTimer(whereabouts=whereabouts, plan_timeout=config.plan_timeout)
    key = objects_key(config), name  # points that share their objects build them once
    if key not in objects:
        one = dataclasses.replace(config, objects=(name,))
        objects[key] = prepare_objects(one, timer, show_progress=False, parts={name: parts})[name]
    if methods is not None:
        config = dataclasses.replace(config, methods=methods)
    done, pending = prepare_trials(
        objects[key], trials, config, protocol, timer, _camera(key), whereabouts.trial
    )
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


def run_in_processes(points: list[Point], bar: tqdm, processes: int) -> None:
    """Every row of every point, into its ``Point``: host stages in ``processes`` workers,
    physics on the points' one backend here.

    Batches hold one object's trials of one point, or those of a point's objects on one padded
    scene. Each point's timer gets the workers' summed seconds per stage of its trials (process
    time, not wall time); every timer the wall time until the last trial was planned
    (``host_wall``) and the physics wall time. A worker process that dies takes its pool with it:
    the trials it was in are prepared again alone (``worker_deaths``) and the rest in a new pool.
    """
    batches = Batcher(points, bar)
    tasks = dict(
        enumerate(
            (number, name, point.simulation.prepared[name].parts, shard)
            for number, point in enumerate(points)
            for name, shard in shards(tuple(point.simulation.prepared), point.left)
        )
    )
    batches.expect((number, name, len(shard)) for number, name, _, shard in tasks.values())
    initargs = [p.config for p in points], points[0].simulation.protocol
    start = time.perf_counter()
    try:
        isolation = Isolation(points, SoloWorker(_start_worker, initargs, _prepare_task))
        try:
            while tasks:
                left, where = _prepare_in_pool(tasks, processes, initargs, batches)
                tasks = isolation.retry(left, where, batches.add) if left else {}
        finally:
            isolation.close()
        for point in points:
            point.timer.seconds["host_wall"] += time.perf_counter() - start
    except BaseException:  # stopped, or failed: nor simulate the batches still waiting
        batches.abandon()
        raise
    finally:
        batches.close()


def _prepare_in_pool(
    tasks: dict[int, tuple], processes: int, initargs: tuple, batches: Batcher
) -> tuple[dict[int, tuple], dict[int, tuple[int, str]]]:
    """Runs ``tasks`` in a pool of ``processes`` workers, each one's result handed to
    ``batches`` as it comes; returns the tasks left unfinished by a worker's death (none when
    all finished) and where each worker was when it died."""
    left, where = dict(tasks), {}
    # the workers start and build their scenes before the first trial is counted
    batches.bar.set_postfix_str(f"{processes} workers starting")
    pool = watched_pool(_prepare_task, tasks, processes, _start_worker, initargs, where)
    with contextlib.closing(pool) as done:
        for task, result in done:
            number, name, _, trials = left.pop(task)
            batches.add(number, name, result, len(trials))
    return left, where
