"""A run end to end: for each trial render -> plan (each method) -> IK -> protocol -> backend ->
classify, one row per (trial, method). The one place that chooses between one process, local
worker processes and a Ray cluster."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from tqdm import tqdm

from eval.backends import make_backend
from eval.config import RunConfig
from eval.execution.points import Point, ordered, prepare_points
from eval.progress import progress
from eval.timer import Timer
from eval.trial.objects import prepare_objects, warn_fewer_poses
from eval.trial.prepare import prepare_trials, trial_specs
from eval.trial.protocol import ProtocolConfig


def run_trials(
    config: RunConfig, protocol: ProtocolConfig | None = None, out: Path | None = None
) -> tuple[list[dict], Timer]:
    """Runs every trial of ``config``; returns the rows (dicts) and the time per stage.

    With ``config.ray`` the trials run as shards on a Ray cluster, kept in ``out/shards``.
    """
    if not config.ray:
        (point,) = run_points([config], protocol)
        return point.ordered(), point.timer
    config.check_planner_fields()  # refused before any object is built
    from eval.execution.cluster import connect, run_on_ray

    connect(config.ray)  # so is a cluster that does not answer
    protocol = protocol or ProtocolConfig()
    timer = Timer()
    prepared = prepare_objects(config, timer)
    warn_fewer_poses(config, prepared)
    trials = trial_specs(config, prepared)

    with timer.stage("ray"):
        rows = run_on_ray(config, trials, out or Path("runs") / "ray", protocol)
    return ordered(rows, config), timer


def run_points(
    configs: list[RunConfig],
    protocol: ProtocolConfig | None = None,
    finished: Callable[[int, list[dict]], None] | None = None,
) -> list[Point]:
    """Runs the trials of several configs together (a sweep's points; their machine fields
    are the first's): one set of workers, one backend (on MJX one pool of worlds for points
    that share their objects). ``finished(number, rows)`` is called as each point completes."""
    for config in configs:  # refused before any object is built
        config.check_planner_fields()
    protocol = protocol or ProtocolConfig()
    from eval.execution.local import process_count, run_in_processes

    backend = make_backend(configs[0])
    points = prepare_points(configs, protocol, backend, finished)
    trials = sum(len(p.trials) for p in points)
    processes = process_count(configs[0], trials)
    with progress(total=sum(p.expected for p in points), desc="trials", unit="trial") as bar:
        if processes > 1:
            run_in_processes(points, bar, processes)
        else:
            for point in points:
                _run_here(point, bar)
    for point in points:
        point.timer.backend = backend.record()
    return points


def _run_here(point: Point, bar) -> None:
    """A point's trials planned and simulated in this process."""
    pending = []
    simulation, config = point.simulation, point.config
    for name, item in simulation.prepared.items():
        mine = [t for t in point.trials if t.object == name]
        done, ready = prepare_trials(item, mine, config, simulation.protocol, point.timer)
        point.add(done)
        bar.update(len(done))
        pending += ready
    point.add(simulation.run(pending, bar))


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
            f"graspeval: planner {method} raised on {count} of {total} views, recorded as "
            f"no_grasp (first: {first[method]})",
            file=sys.stderr,
        )
    return counts
