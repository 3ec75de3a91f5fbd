"""``graspeval objects``: list the nameable objects, build (decompose and compile) any of them."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tqdm import tqdm

from mjcf.library import catalogue, resolve
from mjcf.objects import MESH_SUFFIXES, DecompositionParams, ObjectError


def expand(items: list[str]) -> list[str]:
    """Names and paths, with each folder replaced by the mesh files in it (sorted)."""
    expanded = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            meshes = sorted(p for p in path.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
            if not meshes:
                raise ObjectError(f"{path}: the folder holds no mesh file {MESH_SUFFIXES}")
            expanded.extend(str(p) for p in meshes)
        else:
            expanded.append(item)
    return expanded


def list_objects(_: argparse.Namespace) -> int:
    """Prints every built-in (and pybullet) object name with a description."""
    for name, description in catalogue():
        print(f"{name:28s} {description}")
    print("or any mesh file (.obj .stl .ply .glb .off, metres; --scale otherwise) or .urdf")
    return 0


def build_objects(args: argparse.Namespace) -> int:
    """Builds each object, compiles it into the cell, and prints its collision budget."""
    from mjcf.scene import build_scene

    params = DecompositionParams(max_hulls=args.max_hulls, max_hull_vertices=args.max_hull_vertices)
    items = expand(args.objects)
    failures = 0
    print(
        f"{'object':24s} {'hulls':>5s} {'max verts':>9s} {'mass kg':>8s} {'mu':>5s} "
        f"{'seconds':>8s}  cache"
    )
    for item in tqdm(items, desc="objects", unit="obj", disable=len(items) < 2, file=sys.stderr):
        start = time.perf_counter()
        try:
            asset = resolve(
                item, scale=args.scale, mass=args.mass, params=params, friction=args.friction
            )
            build_scene(asset)
        except ObjectError as exc:
            failures += 1
            tqdm.write(f"graspeval objects build: error: {exc}", file=sys.stderr)
            continue
        seconds = time.perf_counter() - start
        print(
            f"{asset.name:24s} {len(asset.hulls):5d} {max(len(h) for h in asset.hulls):9d} "
            f"{asset.mass:8.3f} {asset.friction:5.2f} {seconds:8.2f}  "
            f"{'hit' if asset.cached else 'built'}"
        )
    return 2 if failures else 0


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Adds ``objects list`` and ``objects build`` to the CLI."""
    objects = commands.add_parser("objects", help="list or build objects")
    verbs = objects.add_subparsers(dest="verb", required=True, parser_class=type(objects))
    verbs.add_parser("list", help="list built-in object names").set_defaults(handler=list_objects)
    build = verbs.add_parser(
        "build", help="decompose objects into convex parts (cached) and compile them"
    )
    build.add_argument("objects", nargs="+", help="built-in names, mesh files or folders")
    build.add_argument("--scale", type=float, default=None, help="mesh units to metres")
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
        "--max-hulls", type=int, default=defaults.max_hulls, help="most convex parts per object"
    )
    build.add_argument(
        "--max-hull-vertices",
        type=int,
        default=defaults.max_hull_vertices,
        help="most vertices per convex part",
    )
    build.set_defaults(handler=build_objects)
