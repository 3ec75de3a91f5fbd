"""A sweep's grid: the ``--grid`` items parsed, the points they make and which of them are yet
to run. Light to import (no results, pandas or backend module), so that ``graspeval sweep`` can
spawn the workers of the points it will run before its own imports, as ``run`` does."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

from eval import configargs
from eval.config import MACHINE_FIELDS, RunConfig, RunConfigError
from eval.errors import ConfigValueError

# Where a sweep keeps each point's rows once the point is done (``POINTS/NNNN.parquet``).
POINTS = "points"


def parse_grid(items: list[str]) -> dict[str, list]:
    """``NAME=V1,V2,...`` strings to {field: [values]}, each value parsed as the field's type."""
    hints = configargs.field_types(RunConfig)
    sweepable = [n for n in hints if n not in (*MACHINE_FIELDS, "backend")]
    grid: dict[str, list] = {}
    for item in items:
        name, values = configargs.assignment(item, "--grid", "NAME=V1,V2,...")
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


def grid_text(grid: dict) -> str:
    """A sweep's grid as ``--grid`` writes it: ``h=0.2,0.3 crop_z_max=0.3,0.5``."""
    return " ".join(f"{name}={','.join(map(str, values))}" for name, values in grid.items())


def point_file(out: Path, number: int) -> Path:
    """Where the sweep in ``out`` writes the rows of its point ``number``."""
    return out / POINTS / f"{number:04d}.parquet"


def unwritten(configs: list[RunConfig], out: Path) -> list[int]:
    """The numbers of the points of the sweep in ``out`` whose rows are not yet written."""
    return [number for number in range(len(configs)) if not point_file(out, number).exists()]
