"""Sweeps: the Cartesian product of config values, every point on the same randomised trials.

Each point's rows are written atomically (temporary file + rename) to ``points/NNNN.parquet``
once the point is done, with ``sweep.json`` holding the base config and the grid. A re-run with
the same folder skips every finished point, so a killed sweep resumes without losing or
repeating a trial (the point it was in is run again whole); a different config or grid for the
same folder is refused.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import pandas as pd

from eval import configargs
from eval.config import RunConfig, RunConfigError, changed_fields
from eval.progress import progress
from eval.results import trials_frame, write_atomic
from eval.results.files import (
    JOURNAL,
    SWEEP_INDEX,
    read_json,
    read_trials,
    refuse_other_kind,
    unclaimed_on_failure,
)
from eval.results.manifest import manifest, timestamp
from eval.studies.grid import POINTS, grid_text, point_file, points, unwritten
from eval.timer import Timer
from eval.trial.protocol import ProtocolConfig

# What a sweep's manifest.json says of the invocation that last ran points of it (the config,
# versions and machine as a run's say them; each point's seconds; the shared pool's record).
SWEEP_MANIFEST = "manifest.json"


def sweep_points(out: Path) -> list[RunConfig]:
    """The config of every point of the sweep in ``out``, in its points' order (from
    ``sweep.json``: the base config and the grid)."""
    index = out / SWEEP_INDEX
    described = read_json(index)
    if not isinstance(described.get("config"), dict) or not isinstance(described.get("grid"), dict):
        raise RunConfigError(f"{index}: not what graspeval sweep writes (a config and a grid)")
    base = configargs.config_from_entries(described["config"], RunConfig, index)
    hints = configargs.field_types(RunConfig)
    grid = {
        name: [configargs.value_from_file(value, hints[name], name) for value in values]
        for name, values in described["grid"].items()
    }
    return points(base, grid)


def _differences(previous: dict, description: dict) -> str:
    """How the sweep a folder holds (``_describe``) differs from the one asked for."""
    before, now = previous.get("grid") or {}, description["grid"]
    if before != now:
        return f"its grid {grid_text(before)}, not {grid_text(now)}"
    changed = changed_fields(previous.get("config") or {}, description["config"])
    return f"its run fields differ in {', '.join(changed)}"


def _describe(base: RunConfig, grid: dict[str, list]) -> dict:
    return {"config": base.identity(), "grid": {k: list(v) for k, v in grid.items()}}


def run_sweep(
    base: RunConfig, grid: dict[str, list], out: Path, protocol: ProtocolConfig | None = None
) -> pd.DataFrame:
    """Runs (or resumes) the sweep in ``out``; returns every row, one column per swept field.

    The points not yet done run together (``run_points``: one set of workers, one backend, on
    MJX one pool of worlds), each point's rows written as soon as the point is complete; on Ray
    they run one after another."""
    configs = points(base, grid)
    for config in configs:  # every point refused now, not after the first has run
        config.check_planner_fields()
    description = json.loads(json.dumps(_describe(base, grid)))
    index = out / SWEEP_INDEX
    refuse_other_kind(out, "sweep")
    if index.exists():
        previous = read_json(index)
        if previous != description:
            raise RunConfigError(
                f"{out} holds another sweep ({_differences(previous, description)}); use a new "
                "--out folder, or that sweep's own command to resume it"
            )

    def kept() -> bool:  # rows of a point, written or in its journal, to resume from
        return any((out / POINTS).rglob("*.parquet"))

    with unclaimed_on_failure(out, (SWEEP_INDEX, POINTS), kept):
        if not index.exists():
            write_atomic(index, lambda p: p.write_text(json.dumps(description, indent=2)))
        return _run_points(base, grid, configs, out, protocol)


def _run_points(
    base: RunConfig,
    grid: dict[str, list],
    configs: list[RunConfig],
    out: Path,
    protocol: ProtocolConfig | None,
) -> pd.DataFrame:
    """The sweep's points not yet done, run and written; every point's rows."""
    from eval.execution.dispatch import run_points, run_trials
    from eval.execution.journal import RowJournal

    paths = [point_file(out, number) for number in range(len(configs))]
    todo = unwritten(configs, out)
    # where a point keeps its rows while it runs (its journal, or its Ray shards)
    states = [path.with_suffix("") for path in paths]

    def write(number: int, rows: list[dict]) -> None:
        frame = trials_frame(rows).assign(point=number, **_values(configs[number], grid))
        write_atomic(paths[number], lambda p: frame.to_parquet(p, index=False))
        shutil.rmtree(states[number], ignore_errors=True)

    started, start = timestamp(), time.perf_counter()
    ran: dict[int, Timer] = {}
    if base.ray:
        for number in progress(todo, desc="points", unit="point"):
            rows, ran[number] = run_trials(configs[number], protocol, states[number])
            write(number, rows)
    elif todo:
        journals = [RowJournal(states[n] / JOURNAL, configs[n]) for n in todo]
        try:
            done = run_points(
                [configs[n] for n in todo],
                protocol,
                lambda i, rows: write(todo[i], rows),
                journals,
            )
        finally:  # stopped too: the rows made so far of each point not written are kept
            for number, journal in zip(todo, journals, strict=True):
                if not paths[number].exists():
                    journal.flush()
        ran = {number: point.timer for number, point in zip(todo, done, strict=True)}
    combined = pd.concat([read_trials(path) for path in paths], ignore_index=True)
    write_atomic(out / "trials.parquet", lambda p: combined.to_parquet(p, index=False))
    if ran:
        wall = {"wall": time.perf_counter() - start}
        record = _manifest(base, grid, configs, ran, shared=not base.ray, seconds=wall)
        text = json.dumps(record | {"started": started, "finished": timestamp()}, indent=2)
        write_atomic(out / SWEEP_MANIFEST, lambda p: p.write_text(text))
    return combined


def _manifest(
    base: RunConfig,
    grid: dict[str, list],
    configs: list[RunConfig],
    ran: dict[int, Timer],
    shared: bool,
    seconds: dict[str, float],
) -> dict:
    """The manifest of an invocation that ran the points ``ran`` (their timers) in ``seconds``
    (its wall): the base config's fields; each point's values, stage seconds and resumed rows
    (``physics`` and ``host_wall`` are the walls of the points ``shared`` while run together:
    one backend, whose record and milestones it holds; on Ray each point's own); the points
    written before."""
    entries = [
        {
            "point": number,
            "values": _values(configs[number], grid),
            "seconds": {name: round(value, 3) for name, value in timer.seconds.items()},
            "resumed_rows": timer.resumed,
            "skipped_objects": timer.skipped,
        }
        for number, timer in ran.items()
    ]
    first = next(iter(ran.values()))
    together = {"backend": first.backend, "milestones": first.milestones.seconds}
    return manifest(
        base,
        seconds,
        {
            "grid": {name: list(values) for name, values in grid.items()},
            "points": entries,
            "points_written_before": sorted(set(range(len(configs))) - set(ran)),
            **(together if shared else {}),
            "command": sys.argv,
        },
    )


def _values(config: RunConfig, grid: dict[str, list]) -> dict:
    return {
        name: (",".join(map(str, value)) if isinstance(value, tuple) else value)
        for name in grid
        for value in [getattr(config, name)]
    }
