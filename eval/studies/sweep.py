"""Sweeps: the Cartesian product of config values, every point on the same randomised trials.

Each point's rows are written atomically (temporary file + rename) to ``points/NNNN.parquet``
once the point is done, with ``sweep.json`` holding the base config and the grid. A re-run with
the same folder skips every finished point, so a killed sweep resumes without losing or
repeating a trial (the point it was in is run again whole); a different config or grid for the
same folder is refused.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import pandas as pd

from eval import configargs
from eval.config import MACHINE_FIELDS, RunConfig, RunConfigError
from eval.progress import progress
from eval.results import trials_frame, write_atomic
from eval.trial.protocol import ProtocolConfig


def parse_grid(items: list[str]) -> dict[str, list]:
    """``NAME=V1,V2,...`` strings to {field: [values]}, each value parsed as the field's type."""
    hints = configargs.field_types(RunConfig)
    grid: dict[str, list] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values.strip():
            raise RunConfigError(f"--grid {item!r}: write NAME=V1,V2,...")
        if name not in hints or name in (*MACHINE_FIELDS, "backend"):
            raise RunConfigError(f"--grid {name!r}: not a sweepable run field")
        if name in grid:
            raise RunConfigError(f"--grid {name!r} given twice")
        grid[name] = [
            configargs.parse_value(v.strip(), hints[name], name) for v in values.split(",")
        ]
    if not grid:
        raise RunConfigError("give at least one --grid NAME=V1,V2,...")
    return grid


def points(base: RunConfig, grid: dict[str, list]) -> list[RunConfig]:
    """Every combination of the grid values applied to ``base`` (checked like any run)."""
    names = list(grid)
    return [
        dataclasses.replace(base, **dict(zip(names, combo, strict=True)))
        for combo in itertools.product(*(grid[n] for n in names))
    ]


def _describe(base: RunConfig, grid: dict[str, list]) -> dict:
    return {"config": base.identity(), "grid": {k: list(v) for k, v in grid.items()}}


def run_sweep(
    base: RunConfig, grid: dict[str, list], out: Path, protocol: ProtocolConfig | None = None
) -> pd.DataFrame:
    """Runs (or resumes) the sweep in ``out``; returns every row, one column per swept field."""
    from eval.execution.dispatch import run_trials

    configs = points(base, grid)
    for config in configs:  # every point refused now, not after the first has run
        config.check_planner_fields()
    description = json.loads(json.dumps(_describe(base, grid)))
    index = out / "sweep.json"
    if index.exists():
        previous = json.loads(index.read_text())
        if previous != description:
            raise RunConfigError(
                f"{out} holds a sweep with another config or grid; use a new --out folder"
            )
    else:
        write_atomic(index, lambda p: p.write_text(json.dumps(description, indent=2)))
    frames = []
    for number, config in enumerate(progress(configs, desc="points", unit="point")):
        path = out / "points" / f"{number:04d}.parquet"
        if not path.exists():
            rows, _ = run_trials(config, protocol)
            frame = trials_frame(rows).assign(point=number, **_values(config, grid))
            write_atomic(path, lambda p, f=frame: f.to_parquet(p, index=False))
        frames.append(pd.read_parquet(path))
    combined = pd.concat(frames, ignore_index=True)
    write_atomic(out / "trials.parquet", lambda p: combined.to_parquet(p, index=False))
    return combined


def _values(config: RunConfig, grid: dict[str, list]) -> dict:
    return {
        name: (",".join(map(str, value)) if isinstance(value, tuple) else value)
        for name in grid
        for value in [getattr(config, name)]
    }
