"""How a run names its objects: names, files, folders, globs and object-spec files.

Wherever objects are named (``run``, ``sweep``, ``tune``, ``objects build``), each item is

- a built-in name (``tube``) or a mesh or URDF file;
- a folder (every mesh and URDF in it and its subfolders; other files are ignored) or a glob
  (``ycb/*/textured.obj``; ``**`` recurses);
- ``pybullet:N``, N of the 1,000 random objects the ``pybullet`` wheel ships (``pip install
  'graspeval[objects]'``), drawn by the run's seed (the same seed, the same N), or
  ``pybullet:all``; one of them by name: ``random_NNN``;
- an object-spec file, ``.toml`` (``[[objects]]`` tables) or ``.csv`` (a header row), one item
  per entry: ``path`` (relative to the spec file; a file, folder or glob) or ``name``, and
  optionally ``scale``, ``mass`` (kg), ``friction`` and ``reflectivity`` (near-infrared, 0-1),
  for a dataset of one's own.

An object with its own values is written ``PATH#scale=0.001,mass=0.3`` (what a spec file
expands to, and what the ``object`` column of the results holds); its values win over the
run-wide ``--scale``, ``--mass`` and ``--friction``. A set written so (``meshes_in_mm#scale=0.001``,
``pybullet:all#friction=0.8``) gives its values to each of its objects; an object's own values
in a spec file win over its set's.
"""

from __future__ import annotations

import csv
import functools
import math
import random
import re
import tomllib
from collections.abc import Iterable
from pathlib import Path

from mjcf import BUILTIN_NAMES
from mjcf.errors import ObjectError
from mjcf.objects import MESH_SUFFIXES

OVERRIDES = ("scale", "mass", "friction", "reflectivity")
SPEC_SUFFIXES = (".toml", ".csv")
MODEL_SUFFIXES = (*MESH_SUFFIXES, ".urdf")
PYBULLET_NAME = re.compile(r"^random_(\d{3})$")
PYBULLET_SAMPLE = re.compile(r"^pybullet:(-?\d+|all)$")  # a sign, to say its range


@functools.cache  # the wheel's files do not change in a process, and globbing 1,000 folders costs
def pybullet_objects() -> dict[str, Path]:
    """``random_NNN`` URDFs of the installed ``pybullet`` wheel's data, or nothing (one dict
    shared by all callers: read it, do not change it)."""
    try:
        import pybullet_data  # type: ignore[import-not-found]
    except ImportError:
        return {}
    root = Path(pybullet_data.getDataPath()) / "random_urdfs"
    return {f"random_{p.stem}": p for p in sorted(root.glob("*/*.urdf"))} if root.is_dir() else {}


def pybullet_sample(item: str, seed: int) -> list[str]:
    """The names ``pybullet:N`` (N drawn by ``seed``, in name order) or ``pybullet:all`` stand for.

    Raises:
        ObjectError: pybullet is not installed, N is 0 or more than it has, or the seed is
            negative.
    """
    if seed < 0:  # random.Random takes one, numpy's and the run's do not
        raise ObjectError(f"{item}: the seed must be 0 or more, got {seed}")
    names = sorted(pybullet_objects())
    if not names:
        raise ObjectError(f"{item}: needs the pybullet wheel: pip install 'graspeval[objects]'")
    count = PYBULLET_SAMPLE.match(item).group(1)
    if count == "all":
        return names
    if not 1 <= int(count) <= len(names):
        raise ObjectError(f"{item}: pybullet has {len(names)} objects; ask for 1 to {len(names)}")
    return sorted(random.Random(seed).sample(names, int(count)))


def split_entry(entry: str) -> tuple[str, dict[str, float]]:
    """``PATH#key=value,...`` as the path (or name) and its own values. A path may hold ``#``
    itself (``part#2.obj``): the values follow the last one, and an existing file's whole path
    has none.

    Raises:
        ObjectError: an unknown key, or a value that is not a positive number (reflectivity:
            in [0, 1]).
    """
    if Path(entry).exists():
        return entry, {}
    base, _, tail = entry.rpartition("#") if "#" in entry else (entry, "", "")
    values: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in tail.split(","))):
        key, _, text = item.partition("=")
        if key not in OVERRIDES:
            raise ObjectError(f"{entry}: unknown object value {key!r}; use {', '.join(OVERRIDES)}")
        try:
            value = float(text)
        except ValueError as exc:
            raise ObjectError(f"{entry}: {key} must be a number, got {text!r}") from exc
        good = 0 <= value <= 1 if key == "reflectivity" else 0 < value < math.inf
        if not good:
            raise ObjectError(f"{entry}: {key} out of range ({value})")
        values[key] = value
    return base, values


def join_entry(base: str, values: dict[str, float]) -> str:
    """The entry naming ``base`` with its own ``values`` (the inverse of ``split_entry``)."""
    if not values:
        return base
    return base + "#" + ",".join(f"{key}={values[key]:g}" for key in OVERRIDES if key in values)


def entry_key(entry: str) -> tuple[str, tuple[tuple[str, float], ...]]:
    """What ``entry`` names, the same however its path is written (``./a.obj``, ``a.obj``,
    absolute): its file resolved (a built-in's name as is) and its own values."""
    base, values = split_entry(entry)
    path = Path(base)
    return str(path.resolve()) if path.exists() else base, tuple(sorted(values.items()))


def distinct_names(items: list[str]) -> list[str]:
    """A name for each object item (a built-in, or a file path with or without its own
    ``#values``) that no other item has: the file's stem, with as many of its folders before it
    as tell the items apart (``ycb/002_can/textured.obj`` -> ``002_can_textured``), and a
    count after it where only the values differ."""
    stems = [Path(split_entry(item)[0]).with_suffix("").parts for item in items]
    deepest = max((len(parts) for parts in stems), default=1)
    for depth in range(1, deepest + 1):
        names = ["_".join(parts[-depth:]) for parts in stems]
        if len(set(names)) == len(names):
            return names
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        seen[name] = seen.get(name, 0) + 1
        names[i] = name if seen[name] == 1 else f"{name}_{seen[name]}"
    return names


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
            rows = _csv_rows(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ObjectError(f"{path}: cannot read the object spec ({exc})") from exc
    if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows):
        raise ObjectError(f"{path}: objects must be [[objects]] tables, one an object")
    if not rows:
        raise ObjectError(f"{path}: the object spec lists no object ([[objects]] or CSV rows)")
    return [_spec_entry(path, number, row) for number, row in enumerate(rows, start=1)]


def _csv_rows(path: Path) -> list[dict]:
    """A CSV spec's rows: comma, semicolon or tab separated (as spreadsheets save them, a
    byte-order mark included), the header's names in any case."""
    with path.open(newline="", encoding="utf-8-sig") as stream:
        text = stream.read()
    try:
        dialect = csv.Sniffer().sniff(text.partition("\n")[0], delimiters=",;\t")
    except csv.Error:  # one column: nothing to tell the separator by
        dialect = csv.excel
    reader = csv.DictReader(text.splitlines(), dialect=dialect)
    if reader.fieldnames:  # a spreadsheet's header: "Path", " scale "
        reader.fieldnames = [name.strip().lower() for name in reader.fieldnames]
    rows = list(reader)
    for number, row in enumerate(rows, start=1):
        if None in row:
            raise ValueError(f"row {number} has more values than the header has fields")
    return rows


def _spec_entry(path: Path, number: int, row: dict) -> str:
    """Entry ``number`` (from 1) of spec file ``path`` as an item, ``PATH#values``."""
    where = f"{path}: entry {number}"
    unknown = set(row) - {"path", "name", *OVERRIDES}
    if unknown:
        fields = ", ".join(("path", "name", *OVERRIDES))
        raise ObjectError(f"{where} has unknown fields {sorted(unknown)}; the fields are {fields}")
    if bool(row.get("path")) == bool(row.get("name")):
        raise ObjectError(f"{where} needs a path or a name (one of them)")
    if row.get("path"):
        base = str(path.parent / row["path"])
        if is_object_name(str(row["path"])) and not Path(base).exists():
            raise ObjectError(f"{where}: {row['path']!r} is a name, not a file: write it as name")
    else:
        base = str(row["name"])
    values = {}
    for key in OVERRIDES:
        if row.get(key) in (None, ""):
            continue
        try:
            values[key] = float(row[key])
        except (TypeError, ValueError):
            raise ObjectError(f"{where}: {key} must be a number, got {row[key]!r}") from None
    entry = join_entry(base, values)
    try:
        split_entry(entry)  # the values checked as any entry's
    except ObjectError as exc:
        raise ObjectError(f"{where}: {exc}") from exc
    return entry


def is_object_name(text: str) -> bool:
    """Whether ``text`` names a built-in or pybullet object rather than a file."""
    return text in BUILTIN_NAMES or bool(PYBULLET_NAME.match(text))


def expand(items: tuple[str, ...] | list[str], seed: int = 0) -> list[str]:
    """Every object of ``items``: folders, globs, spec files (their entries expanded in turn)
    and pybullet samples (drawn by ``seed``) replaced by what they name.

    Raises:
        ObjectError: a folder, glob or spec file that names no object; a spec file that names
            itself; a bad pybullet sample.
    """
    return _expand(items, seed, reading=())


def _expand(items, seed: int, reading: tuple[Path, ...]) -> list[str]:
    """``expand`` inside the spec files ``reading`` (outermost first)."""
    expanded = []
    for item in items:
        base, values = split_entry(item)
        path = Path(base)
        if PYBULLET_SAMPLE.match(base):
            members = pybullet_sample(base, seed)
        elif path.suffix.lower() in SPEC_SUFFIXES and path.is_file():
            if path.resolve() in reading:
                chain = " -> ".join(str(p) for p in (*reading, path.resolve()))
                raise ObjectError(f"{path}: the object spec names itself ({chain})")
            members = _expand(read_spec(path), seed, (*reading, path.resolve()))
        elif any(mark in base for mark in "*?[") and not path.exists():
            members = _glob(base)
        elif path.is_dir():
            files = _model_files(path.rglob("*"))
            if not files:
                raise ObjectError(f"{path}: the folder holds no mesh or URDF file {MODEL_SUFFIXES}")
            members = [str(p) for p in files]
        else:
            expanded.append(item)
            continue
        expanded.extend(_with_values(member, values) for member in members)
    return expanded


def _with_values(entry: str, values: dict[str, float]) -> str:
    """``entry`` given its set's ``values`` where it has none of its own."""
    base, own = split_entry(entry)
    return join_entry(base, {**values, **own})


def _model_files(paths: Iterable[Path]) -> list[Path]:
    """The meshes and URDFs among ``paths``, sorted: files only (a link to nothing or a folder
    named like a mesh is no object)."""
    return sorted(p for p in paths if p.suffix.lower() in MODEL_SUFFIXES and p.is_file())


def _glob(pattern: str) -> list[str]:
    path = Path(pattern)
    root = Path(path.anchor or ".")
    relative = str(path.relative_to(root)) if path.anchor else pattern
    files = _model_files(root.glob(relative))
    if not files:
        raise ObjectError(f"{pattern}: the pattern matches no mesh or URDF file {MODEL_SUFFIXES}")
    return [str(p) for p in files]
