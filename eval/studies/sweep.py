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
import shutil
from pathlib import Path

import pandas as pd

from eval import configargs
from eval.config import MACHINE_FIELDS, RunConfig, RunConfigError, changed_fields
from eval.errors import ConfigValueError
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
from eval.trial.protocol import ProtocolConfig


def parse_grid(items: list[str]) -> dict[str, list]:
    """``NAME=V1,V2,...`` strings to {field: [values]}, each value parsed as the field's type."""
    hints = configargs.field_types(RunConfig)
    sweepable = [n for n in hints if n not in (*MACHINE_FIELDS, "backend")]
    grid: dict[str, list] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values.strip():
            raise RunConfigError(f"--grid {item!r}: write NAME=V1,V2,...")
        if name not in sweepable:
            hint = configargs.did_you_mean(name, sweepable) or f"; one of {', '.join(sweepable)}"
            raise RunConfigError(f"--grid {name!r}: not a sweepable run field{hint}")
        if name in grid:
            raise RunConfigError(f"--grid {name!r} given twice")
        # A value of several (camera_jitter's MM,DEG, a point's objects) holds commas itself.
        texts = values.split(";") if ";" in values else configargs.split_items(values)
        try:
            grid[name] = [configargs.parse_value(v.strip(), hints[name], name) for v in texts]
        except ConfigValueError as error:
            if ";" in values or not configargs.takes_several(hints[name]):
                raise
            raise ConfigValueError(
                f"{error}; a value of several is written with ';' between values "
                f"(--grid {name}=A,B;C,D)"
            ) from None
        if len(set(map(repr, grid[name]))) < len(grid[name]):  # two points, one run
            raise RunConfigError(f"--grid {name}: a value given twice in {values!r}")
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


def grid_text(grid: dict) -> str:
    """A sweep's grid as ``--grid`` writes it: ``h=0.2,0.3 crop_z_max=0.3,0.5``."""
    return " ".join(f"{name}={','.join(map(str, values))}" for name, values in grid.items())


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
        return any((out / "points").rglob("*.parquet"))

    with unclaimed_on_failure(out, (SWEEP_INDEX, "points"), kept):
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

    paths = [out / "points" / f"{number:04d}.parquet" for number in range(len(configs))]
    todo = [number for number, path in enumerate(paths) if not path.exists()]
    # where a point keeps its rows while it runs (its journal, or its Ray shards)
    states = [path.with_suffix("") for path in paths]

    def write(number: int, rows: list[dict]) -> None:
        frame = trials_frame(rows).assign(point=number, **_values(configs[number], grid))
        write_atomic(paths[number], lambda p: frame.to_parquet(p, index=False))
        shutil.rmtree(states[number], ignore_errors=True)

    if base.ray:
        for number in progress(todo, desc="points", unit="point"):
            write(number, run_trials(configs[number], protocol, states[number])[0])
    elif todo:
        journals = [RowJournal(states[n] / JOURNAL, configs[n]) for n in todo]
        try:
            run_points(
                [configs[n] for n in todo],
                protocol,
                lambda i, rows: write(todo[i], rows),
                journals,
            )
        finally:  # stopped too: the rows made so far of each point not written are kept
            for number, journal in zip(todo, journals, strict=True):
                if not paths[number].exists():
                    journal.flush()
    combined = pd.concat([read_trials(path) for path in paths], ignore_index=True)
    write_atomic(out / "trials.parquet", lambda p: combined.to_parquet(p, index=False))
    return combined


def _values(config: RunConfig, grid: dict[str, list]) -> dict:
    return {
        name: (",".join(map(str, value)) if isinstance(value, tuple) else value)
        for name in grid
        for value in [getattr(config, name)]
    }
