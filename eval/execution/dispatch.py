"""A run end to end: for each trial render -> plan (each method) -> IK -> protocol -> backend ->
classify, one row per (trial, method). The one place that chooses between one process, local
worker processes and a Ray cluster."""

from __future__ import annotations

import sys
from pathlib import Path

from tqdm import tqdm

from eval.config import RunConfig
from eval.execution.batches import Simulation
from eval.progress import progress
from eval.timer import Timer
from eval.trial.prepare import prepare_objects, prepare_trials, trial_specs, warn_fewer_poses
from eval.trial.protocol import ProtocolConfig


def run_trials(
    config: RunConfig, protocol: ProtocolConfig | None = None, out: Path | None = None
) -> tuple[list[dict], Timer]:
    """Runs every trial of ``config``; returns the rows (dicts) and the time per stage.

    With ``config.ray`` the trials run as shards on a Ray cluster, kept in ``out/shards``.
    """
    config.check_planner_fields()  # refused before any object is built
    protocol = protocol or ProtocolConfig()
    timer = Timer()
    prepared = prepare_objects(config, timer)
    warn_fewer_poses(config, prepared)
    trials = trial_specs(config, prepared)
    if config.ray:
        from eval.execution.cluster import run_on_ray

        with timer.stage("ray"):
            rows = run_on_ray(config, trials, out or Path("runs") / "ray", protocol)
        return ordered(rows, config), timer
    from eval.execution.local import process_count, run_in_processes

    # One backend for all objects: MJX keeps its compilations.
    simulation = Simulation.for_run(prepared, config, protocol, timer)
    processes = process_count(config, len(trials))
    rows: list[dict] = []
    rows_to_make = len(trials) * len(config.methods)
    with progress(total=rows_to_make, desc="trials", unit="trial") as bar:
        if processes > 1:
            rows = run_in_processes(config, simulation, trials, bar, processes)
        else:
            pending = []
            for name, item in prepared.items():
                done, ready = prepare_trials(
                    item, [t for t in trials if t.object == name], config, protocol, timer
                )
                rows += done
                bar.update(len(done))
                pending += ready
            rows += simulation.run(pending, bar)
    timer.backend = simulation.backend.record()
    return ordered(rows, config), timer


def ordered(rows: list[dict], config: RunConfig) -> list[dict]:
    """``rows`` by trial, then in the order of ``config.methods``."""
    return sorted(rows, key=lambda r: (r["trial"], config.methods.index(r["method"])))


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
