"""``graspeval objects``: list the nameable objects, build (decompose and compile) any of them."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Container
from pathlib import Path


def list_objects(_: argparse.Namespace) -> int:
    """Prints every built-in (and pybullet) object name with a description."""
    from mjcf.library import catalogue

    for name, description in catalogue():
        print(f"{name:28s} {description}")
    print("or any mesh file (.obj .stl .ply .glb .off, metres; --scale otherwise) or .urdf")
    return 0


def build_objects(args: argparse.Namespace) -> int:
    """Builds each object, compiles it into the cell, and prints its collision budget."""
    from tqdm import tqdm

    from eval.progress import progress
    from mjcf.decompose import DecompositionParams
    from mjcf.export import distinct_names, export_object
    from mjcf.library import resolve
    from mjcf.objects import ObjectError
    from mjcf.objectsets import expand
    from mjcf.scene import build_scene

    params = DecompositionParams(
        max_hulls=args.max_hulls,
        max_hull_vertices=args.max_hull_vertices,
        timeout=args.decompose_timeout,
    )
    items = expand(args.objects, args.seed)
    failures = 0
    print(
        f"{'object':24s} {'hulls':>5s} {'max verts':>9s} {'mass kg':>8s} {'mu':>5s} "
        f"{'seconds':>8s}  cache"
    )
    named = list(zip(items, distinct_names(items), strict=True))
    for item, name in progress(named, desc="objects", unit="obj", enabled=len(items) > 1):
        start = time.perf_counter()
        try:
            asset = resolve(
                item, scale=args.scale, mass=args.mass, params=params, friction=args.friction
            )
            build_scene(asset)
            if args.export:
                export_object(asset, Path(args.export), name)
        except ObjectError as exc:
            failures += 1
            tqdm.write(f"graspeval objects build: error: {exc}", file=sys.stderr)
            continue
        seconds = time.perf_counter() - start
        print(
            f"{name:24s} {len(asset.hulls):5d} {max(len(h) for h in asset.hulls):9d} "
            f"{asset.mass:8.3f} {asset.friction:5.2f} {seconds:8.2f}  "
            f"{'hit' if asset.cached else 'built'}"
        )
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
    from mjcf.decompose import DecompositionParams

    verbs = objects.add_subparsers(dest="verb", required=True, parser_class=type(objects))
    verbs.add_parser("list", help="list built-in object names").set_defaults(handler=list_objects)
    build = verbs.add_parser(
        "build", help="decompose objects into convex parts (cached) and compile them"
    )
    build.add_argument(
        "objects",
        nargs="+",
        help="objects as run --objects names them: built-ins, mesh or URDF files, folders, globs, "
        "object-spec files, pybullet:N, pybullet:all, each with its own #scale=S,... if need be",
    )
    build.add_argument(
        "--scale", type=float, default=None, help="factor from mesh units to metres (default: 1)"
    )
    build.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed that draws a pybullet:N sample, as run --seed does (default: 0)",
    )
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
    build.set_defaults(handler=build_objects)
