"""A run end to end: for each trial render -> plan (each method) -> IK -> protocol -> backend ->
classify, one row per (trial, method). The one place that chooses between one process, local
worker processes and a Ray cluster."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from tqdm import tqdm

from eval.backends import make_backend
from eval.config import RunConfig
from eval.errors import RunConfigError
from eval.execution.journal import RowJournal
from eval.execution.points import Point, attach_backend, ordered, point_tasks, prepare_points
from eval.execution.spawning import most_trials, plans_in_workers, process_count, start_workers
from eval.progress import progress
from eval.results.files import JOURNAL
from eval.timer import Milestones, Timer
from eval.trial.objects import objects_key, prepare_objects, warn_fewer_poses
from eval.trial.prepare import Pending, open_camera, prepare_for_points, trial_specs
from eval.trial.protocol import ProtocolConfig

# What a run holds in memory until its rows are written (measured on a 42-column run, Python
# 3.11: a trial's spec 560 B; a row's dict 2.4 KB and its share of the frame 0.4 KB).
TRIAL_BYTES = 600
ROW_BYTES = 3_000


def physical_memory() -> int | None:
    """This machine's memory in bytes (None where the OS does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # Windows has no sysconf
        return None


def refuse_oversized(configs: list[RunConfig]) -> None:
    """Refuses runs (a sweep's points, held together) whose rows cannot fit in this machine's
    memory, before any object is built: they would fail hours in, or swap.

    Raises:
        RunConfigError: naming the trials, the memory they need and the machine's.
    """
    trials = most_trials(configs)
    rows = sum(len(c.objects) * c.poses * c.reps * len(c.methods) for c in configs)
    needed, memory = trials * TRIAL_BYTES + rows * ROW_BYTES, physical_memory()
    if memory is not None and needed > memory:
        raise RunConfigError(
            f"{trials:,} trials ({rows:,} rows) need about {_size(needed)} to hold their rows, "
            f"more than this machine's {_size(memory)}; split them into runs of fewer --reps "
            "or --objects, each with its own --seed"
        )


def _size(count: int) -> str:
    return f"{count / 1e9:,.1f} GB" if count >= 1e9 else f"{count / 1e6:,.1f} MB"


def run_trials(
    config: RunConfig, protocol: ProtocolConfig | None = None, out: Path | None = None
) -> tuple[list[dict], Timer]:
    """Runs every trial of ``config``; returns the rows (dicts) and the time per stage.

    With ``out``, the rows are kept in ``out/journal`` as they come, and a run that finds rows
    of its own there runs only the trials they lack; with ``config.ray`` the trials run as
    shards on a Ray cluster, kept in ``out/shards``.
    """
    if not config.ray:
        journal = None if out is None else RowJournal(out / JOURNAL, config)
        try:
            (point,) = run_points([config], protocol, journals=[journal])
        finally:  # stopped too: the rows made so far are kept for the re-run
            if journal is not None:
                journal.flush()
        return point.ordered(), point.timer
    config.check_planner_fields()  # refused before any object is built
    refuse_oversized([config])
    from eval.execution.cluster import connect, run_on_ray

    connect(config.ray)  # so is a cluster that does not answer
    protocol = protocol or ProtocolConfig()
    timer = Timer()
    prepared = prepare_objects(config, timer)
    warn_fewer_poses(config, prepared)
    trials = trial_specs(config, prepared)

    with timer.stage("ray"), tempfile.TemporaryDirectory(prefix="graspeval-ray-") as scratch:
        rows = run_on_ray(config, trials, out or Path(scratch), protocol)  # no out: no resume
    return ordered(rows, config), timer


def run_points(
    configs: list[RunConfig],
    protocol: ProtocolConfig | None = None,
    finished: Callable[[int, list[dict]], None] | None = None,
    journals: list[RowJournal | None] | None = None,
) -> list[Point]:
    """Runs the trials of several configs together (a sweep's points; their machine fields
    are the first's): one set of workers, one backend (on MJX one pool of worlds for points
    that share their objects). ``finished(number, rows)`` is called as each point completes;
    ``journals`` (one a config, or None) keep each point's rows and resume from them."""
    for config in configs:  # refused before any object is built
        config.check_planner_fields()
    refuse_oversized(configs)
    protocol = protocol or ProtocolConfig()
    from eval.execution.local import run_in_processes

    milestones = Milestones()
    spawned = start_workers(configs, protocol)
    milestones.reach("workers spawned")
    try:
        points = prepare_points(configs, protocol, None, finished, journals)
        milestones.reach("objects ready")
        for point in points:
            point.timer.milestones = milestones
            point.timer.resumed = len(point.rows)
            if not point.left and point.finished is not None:  # every row resumed
                point.finished(point.ordered())
        resumed = sum(len(p.rows) for p in points)
        if resumed:
            tqdm.write(f"graspeval: resuming: {resumed:,} rows kept from before", file=sys.stderr)

        def on_backend() -> None:  # with workers: made once they have their tasks, as they plan
            attach_backend(points, make_backend(configs[0]))
            milestones.reach("backend made")

        processes = process_count(configs[0], sum(len(p.left) for p in points))
        with progress(total=sum(p.expected for p in points), desc="trials", unit="trial") as bar:
            bar.update(resumed)
            if plans_in_workers(configs, processes):
                run_in_processes(points, bar, processes, spawned, on_backend)
            else:
                on_backend()
                _run_here(points, bar)
            milestones.reach("physics done")
    finally:
        if spawned is not None:  # ends them if unused or the run failed before its pool took
            spawned.close()  # them over; once that pool has ended them, it does nothing
    for point in points:
        padded = point.simulation.padded
        structures = {} if padded is None else {"objects_per_structure": list(padded.sizes)}
        point.timer.backend = point.simulation.backend.record() | structures
    return points


def _run_here(points: list[Point], bar) -> None:
    """The points' trials planned in this process a shard at a time (so a planner past its
    time limit on too many trials stops the run there, not an object later), those of points
    that see them alike together; then each point's simulated."""
    pending: list[list[Pending]] = [[] for _ in points]
    for numbers, results in plan_here(points):
        for number, (done, ready) in zip(numbers, results, strict=True):
            points[number].add(done)
            bar.update(len(done))
            pending[number] += ready
    for point, ready in zip(points, pending, strict=True):
        point.add(point.simulation.run(ready, bar))


def plan_here(points: list[Point]) -> Iterator[tuple[tuple[int, ...], list]]:
    """Each task of the points' trials left (``point_tasks``: a shard, for the points that see
    it alike) planned in this process as a worker plans it (a camera kept open for an object's
    shards): the task's point numbers and, for each, its rows that ended before simulation
    and its trials to simulate."""
    camera, opened_for = None, None
    try:
        for numbers, name, _, shard in point_tasks(points):
            lead = points[numbers[0]]
            item, scene = lead.simulation.prepared[name], (objects_key(lead.config), name)
            if opened_for != scene:
                if camera is not None:
                    camera.close()
                camera, opened_for = open_camera(item), scene
            runs = [(points[n].config, points[n].timer) for n in numbers]
            yield numbers, prepare_for_points(item, shard, runs, lead.simulation.protocol, camera)
    finally:
        if camera is not None:
            camera.close()


def warn_planner_errors(rows: list[dict]) -> dict[str, int]:
    """One stderr line per method whose planner failed (other than "no grasp in this view");
    returns the count of such trials per method."""
    counts: dict[str, int] = {}
    first: dict[str, str] = {}
    for row in rows:
        if row.get("planner_error"):
            counts[row["method"]] = counts.get(row["method"], 0) + 1
            first.setdefault(row["method"], row["detail"])
    for method, count in counts.items():
        total = sum(r["method"] == method for r in rows)
        tqdm.write(
            f"graspeval: planner {method} failed on {count} of {total} views, recorded as "
            f"no_grasp (first: {first[method]})",
            file=sys.stderr,
        )
    return counts
