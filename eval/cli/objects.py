"""``graspeval objects``: list the nameable objects, build (decompose and compile) any of them."""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from collections.abc import Container
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from eval.cli.common import set_handler, writable_folder
from eval.errors import RunConfigError

if TYPE_CHECKING:
    from mjcf.decompose import DecompositionParams


def list_objects(args: argparse.Namespace) -> int:
    """Prints every built-in (and pybullet) object name with a description, or, given items,
    the objects they stand for in a run (a folder's, a glob's, a spec file's, a sample's)."""
    from mjcf.library import catalogue, run_objects
    from mjcf.objectsets import MODEL_SUFFIXES, SPEC_SUFFIXES, distinct_names

    if args.objects:
        objects = run_objects(args.objects, args.seed)
        for name, entry in zip(distinct_names(list(objects)), objects, strict=True):
            print(f"{name:28s} {entry}")
        print(f"{len(objects)} object{'s' * (len(objects) != 1)}")
        return 0
    for name, description in catalogue():
        print(f"{name:28s} {description}")
    print(
        f"or any mesh or URDF file ({' '.join(MODEL_SUFFIXES)}; metres, --scale otherwise), a "
        f"folder or glob of them, or an object-spec file ({' '.join(SPEC_SUFFIXES)}) giving "
        "each its own scale, mass, friction and reflectivity"
    )
    return 0


@dataclass(frozen=True)
class _Build:
    """What ``objects build`` does to each object: the flags, picklable for worker processes."""

    scale: float | None
    mass: float | None
    friction: float
    params: DecompositionParams
    export: str | None
    names: dict[str, str]  # item -> the name it is shown and exported under


def _build_one(item: str, build: _Build) -> tuple[bool, str]:
    """Builds, compiles (and exports) one object: (True, its table row) or (False, the error)."""
    from eval.trial.objects import skip_reason
    from mjcf.export import export_object
    from mjcf.library import resolve
    from mjcf.scene import build_scene

    start, name = time.perf_counter(), build.names[item]
    try:
        asset = resolve(
            item, scale=build.scale, mass=build.mass, params=build.params, friction=build.friction
        )
        build_scene(asset)
        if build.export:
            export_object(asset, Path(build.export), name)
    except ValueError as exc:  # ObjectError, or MuJoCo or trimesh refusing the mesh
        return False, f"{item}: {skip_reason(item, exc)}"
    return True, (
        f"{name:24s} {len(asset.hulls):5d} {max(len(h) for h in asset.hulls):9d} "
        f"{asset.mass:8.3f} {asset.friction:5.2f} {time.perf_counter() - start:8.2f}  "
        f"{'hit' if asset.cached else 'built'}"
    )


def _died(item: str, cause: str) -> tuple[bool, str]:
    from eval.execution.object_workers import died_building

    return False, f"{item}: {died_building(item, cause)}"


def build_objects(args: argparse.Namespace) -> int:
    """Builds each object (a dataset's on ``--workers`` processes), compiles it into the cell,
    and prints its collision budget, a row per object as it is done."""
    from tqdm import tqdm

    from eval.execution.object_workers import DATASET_OBJECTS, in_workers
    from eval.progress import progress
    from mjcf.decompose import DecompositionParams
    from mjcf.objects import check_values
    from mjcf.objectsets import distinct_names, expand

    if args.workers < 0:
        raise RunConfigError(f"--workers must be 0 (every core) or more, got {args.workers}")
    check_values(args.scale, args.mass, args.friction)  # once, not per object of a dataset
    if args.export:
        writable_folder(Path(args.export), "--export")
    items = expand(args.objects, args.seed)
    params = DecompositionParams(
        max_hulls=args.max_hulls,
        max_hull_vertices=args.max_hull_vertices,
        timeout=args.decompose_timeout,
    )
    names = dict(zip(items, distinct_names(items), strict=True))
    build = functools.partial(
        _build_one,
        build=_Build(args.scale, args.mass, args.friction, params, args.export, names),
    )
    processes = args.workers or os.cpu_count() or 1
    if processes > 1 and len(items) > DATASET_OBJECTS:
        done = in_workers(build, items, processes, _died)
    else:
        bar = progress(items, desc="objects", unit="obj", enabled=len(items) > 1)
        done = ((item, build(item)) for item in bar)
    header = (
        f"{'object':24s} {'hulls':>5s} {'max verts':>9s} {'mass kg':>8s} {'mu':>5s} "
        f"{'seconds':>8s}  cache"
    )
    failures = rows = 0
    for _, (built, text) in done:
        if built:
            if not rows:  # over the first row: none over errors alone
                tqdm.write(header)
            rows += 1
            tqdm.write(text)
        else:
            failures += 1
            tqdm.write(f"graspeval objects build: error: {text}", file=sys.stderr)
    if args.export:
        print(f"wrote MJCF of each object into {args.export}/")
    return 2 if failures else 0


def add_parsers(commands: argparse._SubParsersAction, flags_for: Container[str]) -> None:
    """``objects list`` and ``objects build`` (their flags if ``objects`` is in ``flags_for``)."""
    objects = commands.add_parser(
        "objects",
        help="list or build objects",
        description="List the objects a run can name, or decompose objects into capped convex "
        "parts (cached) and compile each into the cell.",
    )
    if "objects" in flags_for:
        _objects_flags(objects)


def _objects_flags(objects: argparse.ArgumentParser) -> None:
    from eval.execution.object_workers import DATASET_OBJECTS
    from mjcf.decompose import DecompositionParams

    verbs = objects.add_subparsers(dest="verb", required=True, parser_class=type(objects))
    items = (
        "objects as run --objects names them: built-ins, mesh or URDF files, folders, globs, "
        "object-spec files, pybullet:N, pybullet:all, each with its own #scale=S,... if need be"
    )
    seed = "seed that draws a pybullet:N sample, as run --seed does (default: 0)"
    listing = verbs.add_parser(
        "list", help="list the built-in objects, or the objects that items stand for in a run"
    )
    listing.add_argument("objects", nargs="*", help=f"{items} (none: the built-ins)")
    listing.add_argument("--seed", type=int, default=0, help=seed)
    set_handler(listing, list_objects)
    build = verbs.add_parser(
        "build", help="decompose objects into convex parts (cached) and compile them"
    )
    build.add_argument("objects", nargs="+", help=items)
    build.add_argument(
        "--scale", type=float, default=None, help="factor from mesh units to metres (default: 1)"
    )
    build.add_argument(
        "--workers",
        type=int,
        default=0,
        help=f"processes that build a dataset (more than {DATASET_OBJECTS} objects) side by "
        "side; 0: every core (default)",
    )
    build.add_argument("--seed", type=int, default=0, help=seed)
    build.add_argument(
        "--mass", type=float, default=None, help="mass in kg (default: volume x 500 kg/m^3)"
    )
    build.add_argument(
        "--friction",
        type=float,
        default=0.5,
        help="sliding friction of a mesh object against the pads (built-ins carry their own; "
        "default: 0.5)",
    )
    defaults = DecompositionParams()
    build.add_argument(
        "--max-hulls",
        type=int,
        default=defaults.max_hulls,
        help=f"most convex parts per object (default: {defaults.max_hulls})",
    )
    build.add_argument(
        "--max-hull-vertices",
        type=int,
        default=defaults.max_hull_vertices,
        help=f"most vertices per convex part (default: {defaults.max_hull_vertices})",
    )
    build.add_argument(
        "--decompose-timeout",
        type=float,
        default=defaults.timeout,
        help=f"seconds CoACD may take on one object (default: {defaults.timeout:g})",
    )
    build.add_argument(
        "--export",
        metavar="DIR",
        default=None,
        help="also write each object as MJCF (DIR/NAME.xml: its convex parts, visual mesh, "
        "inertia and friction, loadable by mujoco.MjModel.from_xml_path)",
    )
    set_handler(build, build_objects)
