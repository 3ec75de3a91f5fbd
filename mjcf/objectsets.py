"""How a run names its objects: names, files, folders, globs and object-spec files.

Wherever objects are named (``run``, ``sweep``, ``tune``, ``objects build``), each item is

- a built-in name (``tube``) or a mesh or URDF file;
- a folder (every mesh and URDF in it) or a glob (``ycb/*/textured.obj``; ``**`` recurses);
- an object-spec file, ``.toml`` (``[[objects]]`` tables) or ``.csv`` (a header row), one object
  per entry: ``path`` (relative to the spec file) or ``name``, and optionally ``scale``,
  ``mass`` (kg), ``friction`` and ``reflectivity`` (near-infrared, 0-1), for a dataset of one's
  own.

An object with its own values is written ``PATH#scale=0.001,mass=0.3`` (what a spec file
expands to, and what the ``object`` column of the results holds); its values win over the
run-wide ``--scale``, ``--mass`` and ``--friction``.
"""

from __future__ import annotations

import csv
import tomllib
from pathlib import Path

from mjcf.errors import ObjectError
from mjcf.objects import MESH_SUFFIXES

OVERRIDES = ("scale", "mass", "friction", "reflectivity")
SPEC_SUFFIXES = (".toml", ".csv")
MODEL_SUFFIXES = (*MESH_SUFFIXES, ".urdf")


def split_entry(entry: str) -> tuple[str, dict[str, float]]:
    """``PATH#key=value,...`` as the path (or name) and its own values.

    Raises:
        ObjectError: an unknown key, or a value that is not a positive number (reflectivity:
            in [0, 1]).
    """
    base, _, tail = entry.partition("#")
    values: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in tail.split(","))):
        key, _, text = item.partition("=")
        if key not in OVERRIDES:
            raise ObjectError(f"{entry}: unknown object value {key!r}; use {', '.join(OVERRIDES)}")
        try:
            value = float(text)
        except ValueError as exc:
            raise ObjectError(f"{entry}: {key} must be a number, got {text!r}") from exc
        good = 0 <= value <= 1 if key == "reflectivity" else value > 0
        if not good:
            raise ObjectError(f"{entry}: {key} out of range ({value})")
        values[key] = value
    return base, values


def join_entry(base: str, values: dict[str, float]) -> str:
    """The entry naming ``base`` with its own ``values`` (the inverse of ``split_entry``)."""
    if not values:
        return base
    return base + "#" + ",".join(f"{key}={values[key]:g}" for key in OVERRIDES if key in values)


def read_spec(path: Path) -> list[str]:
    """The entries of an object-spec file (see the module docstring).

    Raises:
        ObjectError: an unreadable file, an entry without ``path`` or ``name``, an unknown
            column, or a bad value.
    """
    try:
        if path.suffix.lower() == ".toml":
            rows = tomllib.loads(path.read_text()).get("objects", [])
        else:
            with path.open(newline="") as stream:
                rows = list(csv.DictReader(stream))
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ObjectError(f"{path}: cannot read the object spec ({exc})") from exc
    if not rows:
        raise ObjectError(f"{path}: the object spec lists no object ([[objects]] or CSV rows)")
    entries = []
    for number, row in enumerate(rows, start=1):
        unknown = set(row) - {"path", "name", *OVERRIDES}
        if unknown:
            raise ObjectError(f"{path}: entry {number} has unknown fields {sorted(unknown)}")
        if bool(row.get("path")) == bool(row.get("name")):
            raise ObjectError(f"{path}: entry {number} needs a path or a name (one of them)")
        base = str(path.parent / row["path"]) if row.get("path") else str(row["name"])
        values = {k: row[k] for k in OVERRIDES if row.get(k) not in (None, "")}
        try:
            entry = join_entry(base, {k: float(v) for k, v in values.items()})
            split_entry(entry)  # the values checked as any entry's
        except (ObjectError, ValueError) as exc:
            raise ObjectError(f"{path}: entry {number}: {exc}") from exc
        entries.append(entry)
    return entries


def expand(items: tuple[str, ...] | list[str]) -> list[str]:
    """Every object of ``items``: folders, globs and spec files replaced by what they name.

    Raises:
        ObjectError: a folder, glob or spec file that names no object.
    """
    expanded = []
    for item in items:
        base, _ = split_entry(item)
        path = Path(base)
        if path.suffix.lower() in SPEC_SUFFIXES and path.is_file():
            expanded.extend(read_spec(path))
        elif any(mark in base for mark in "*?[") and not path.exists():
            expanded.extend(_glob(base))
        elif path.is_dir():
            files = sorted(p for p in path.iterdir() if p.suffix.lower() in MODEL_SUFFIXES)
            if not files:
                raise ObjectError(f"{path}: the folder holds no mesh or URDF file {MODEL_SUFFIXES}")
            expanded.extend(str(p) for p in files)
        else:
            expanded.append(item)
    return expanded


def _glob(pattern: str) -> list[str]:
    path = Path(pattern)
    root = Path(path.anchor or ".")
    relative = str(path.relative_to(root)) if path.anchor else pattern
    files = sorted(p for p in root.glob(relative) if p.suffix.lower() in MODEL_SUFFIXES)
    if not files:
        raise ObjectError(f"{pattern}: the pattern matches no mesh or URDF file {MODEL_SUFFIXES}")
    return [str(p) for p in files]
