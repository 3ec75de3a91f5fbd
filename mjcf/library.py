"""Named objects: the paper's five as procedural meshes, optional pybullet ones, or any file.

The paper names its objects (a cardboard tube, a screwdriver, a pair of thick plastic gloves,
duct tape, one of Dex-Net's adversarial objects) but gives no sizes; each built-in is a common
real item of that kind, say which below. Friction is the coefficient of the item's surface
against the gripper's pads (rubber-like; the Gen2's pad material is not in the lab's files):
typical dry static values of the material, not measurements of the paper's items, so runs
should carry a ``friction_scale`` sweep or ``friction_jitter`` (tabulated coefficients are
system-dependent, Blau 2001, Tribology International 34). Reflectivity is the surface's
near-infrared (850 nm, the Kinect v2's) reflectance, typical for the material: it sets the
depth drop-out of dark surfaces (``eval.trial.noise``).

- ``tube``: a cardboard postal tube, 5 cm across, 3 mm wall, cut to 20 cm, 40 g (kraft board:
  mu 0.6, reflectivity 0.5).
- ``screwdriver``: a No. 2 screwdriver, 3.2 cm x 10 cm plastic handle and a 6 mm x 10 cm shaft,
  120 g (the handle's plastic: mu 0.7, reflectivity 0.3).
- ``gloves``: a pair of black heavy-duty rubber gloves folded flat, 25 x 12 x 3 cm rounded slab,
  200 g (rubber: mu 0.9; black: reflectivity 0.05, so the Kinect loses much of it).
- ``duct_tape``: a part-used roll, 10 cm outside, 7.6 cm core (the standard 3-inch core), 5 cm
  wide (48 mm tape), 250 g (the tape's cloth back: mu 0.8, silver-grey: reflectivity 0.4).
- ``adversarial``: a 9 cm star-shaped polyhedron with lobes and concavities between them, in
  the spirit of Dex-Net's 3D-printed adversarial objects, 150 g (PLA: mu 0.6, white:
  reflectivity 0.7).
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from mjcf import objectsets
from mjcf.decompose import DecompositionParams
from mjcf.objects import (
    ObjectAsset,
    ObjectError,
    build_object,
    check_values,
    load_mesh,
    prepare_mesh,
)


@dataclass(frozen=True)
class Builtin:
    """A procedural object: mesh maker, mass, friction, reflectivity and one line about it."""

    make: Callable[[], trimesh.Trimesh]
    mass: float
    friction: float
    reflectivity: float
    description: str


def _tube() -> trimesh.Trimesh:
    return trimesh.creation.annulus(r_min=0.022, r_max=0.025, height=0.20, sections=32)


def _screwdriver() -> trimesh.Trimesh:
    handle = trimesh.creation.cylinder(radius=0.016, height=0.10, sections=24)
    shaft = trimesh.creation.cylinder(radius=0.003, height=0.10, sections=12)
    shaft.apply_translation([0, 0, 0.099])  # sunk 1 mm into the handle
    return trimesh.util.concatenate([handle, shaft])


def _superellipsoid(half: tuple[float, float, float], power: float, subdivisions: int = 4):
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    directions = np.asarray(sphere.vertices)
    radius = np.sum(np.abs(directions / np.asarray(half)) ** power, axis=1) ** (-1.0 / power)
    return trimesh.Trimesh(directions * radius[:, None], sphere.faces)


def _gloves() -> trimesh.Trimesh:
    return _superellipsoid((0.125, 0.06, 0.015), power=4.0)


def _duct_tape() -> trimesh.Trimesh:
    return trimesh.creation.annulus(r_min=0.038, r_max=0.05, height=0.05, sections=40)


def _adversarial() -> trimesh.Trimesh:
    sphere = trimesh.creation.icosphere(subdivisions=2)
    directions = np.asarray(sphere.vertices)
    lobes = np.array([[1, 0.2, 0.1], [-0.3, 1, -0.2], [-0.6, -0.7, 0.5], [0.2, -0.1, -1]])
    lobes /= np.linalg.norm(lobes, axis=1, keepdims=True)
    reach = np.max(np.clip(directions @ lobes.T, 0, None) ** 3, axis=1)
    return trimesh.Trimesh(directions * (0.026 + 0.024 * reach)[:, None], sphere.faces)


BUILTINS: dict[str, Builtin] = {
    "tube": Builtin(_tube, 0.04, 0.6, 0.5, "cardboard postal tube, 5 cm x 20 cm, hollow"),
    "screwdriver": Builtin(
        _screwdriver, 0.12, 0.7, 0.3, "No. 2 screwdriver, 3.2 cm handle, 20 cm long"
    ),
    "gloves": Builtin(
        _gloves, 0.20, 0.9, 0.05, "pair of black heavy-duty rubber gloves, flat, 25 x 12 x 3 cm"
    ),
    "duct_tape": Builtin(_duct_tape, 0.25, 0.8, 0.4, "duct tape roll, 10 cm across, 48 mm wide"),
    "adversarial": Builtin(
        _adversarial, 0.15, 0.6, 0.7, "Dex-Net-style adversarial polyhedron, 9 cm"
    ),
}


def resolve(
    name_or_path: str,
    scale: float | None = None,
    mass: float | None = None,
    params: DecompositionParams | None = None,
    friction: float = 0.5,
) -> ObjectAsset:
    """Builds a built-in by name, a pybullet ``random_NNN``, a URDF, or a mesh file (metres).

    ``friction`` is the coefficient of a file's object (a built-in carries its material's).

    Raises:
        ObjectError: unknown name, a scale, mass or friction that is not a positive finite
            number, or a file that cannot become an object.
    """
    check_values(scale, mass, friction)
    name_or_path, own = objectsets.split_entry(name_or_path)
    scale, mass = own.get("scale", scale), own.get("mass", mass)
    asset = _build(name_or_path, scale, mass, params, own.get("friction"), friction)
    if "reflectivity" in own:
        asset = dataclasses.replace(asset, reflectivity=own["reflectivity"])
    return asset


def _build(
    name_or_path: str,
    scale: float | None,
    mass: float | None,
    params: DecompositionParams | None,
    own_friction: float | None,
    friction: float,
) -> ObjectAsset:
    """The object of a name or path; ``own_friction`` (an entry's own) wins over a built-in's
    material and over the run's ``friction`` for a file."""
    friction = own_friction if own_friction is not None else friction
    if name_or_path in BUILTINS:
        item = BUILTINS[name_or_path]
        mesh = item.make()
        if scale is not None:
            mesh.apply_scale(scale)
        mesh = prepare_mesh(mesh, name_or_path)
        return build_object(
            mesh, name_or_path, "builtin", mass=mass or item.mass,
            friction=own_friction if own_friction is not None else item.friction,
            params=params, reflectivity=item.reflectivity,
        )  # fmt: skip
    if objectsets.PYBULLET_NAME.match(name_or_path):
        urdfs = objectsets.pybullet_objects()
        if name_or_path not in urdfs:
            raise ObjectError(
                f"{name_or_path}: pybullet objects need the pybullet wheel: "
                "pip install 'graspeval[objects]'"
            )
        return load_urdf(urdfs[name_or_path], name_or_path, scale, mass, params, friction)
    check_name(name_or_path)
    path = Path(name_or_path)
    if path.suffix.lower() == ".urdf":
        return load_urdf(path, path.stem, scale, mass, params, friction)
    mesh = load_mesh(path, scale if scale is not None else 1.0)
    return build_object(mesh, path.stem, str(path), mass=mass, friction=friction, params=params)


def check_name(name_or_path: str) -> None:
    """Refuses, before any work, a name that is no built-in, pybullet object or existing file
    (or an entry whose own values are bad)."""
    name_or_path, _ = objectsets.split_entry(name_or_path)
    if objectsets.is_object_name(name_or_path):
        return
    path = Path(name_or_path)
    if path.suffix and not path.exists():
        raise ObjectError(f"{path}: no such mesh file")
    if not path.exists():
        meant = _meant(name_or_path)
        raise ObjectError(
            f"unknown object {name_or_path!r}{f' (did you mean {meant!r}?)' if meant else ''}: "
            f"use a built-in ({', '.join(BUILTINS)}), a mesh or URDF file, a folder, a glob, an "
            "object-spec file (.toml, .csv), pybullet:N, pybullet:all or random_NNN (the last "
            "three with pybullet installed)"
        )


def run_objects(items: tuple[str, ...] | list[str], seed: int = 0) -> tuple[str, ...]:
    """The objects ``items`` stand for in a run (``objectsets.expand``), each checked by
    ``check_name`` and each named once.

    Raises:
        ObjectError: an item that names nothing, or an object named twice (its trials would
            weigh twice in every rate).
    """
    objects = objectsets.expand(items, seed)
    keys = [objectsets.entry_key(entry) for entry in objects]
    repeated = next((objects[i] for i, key in enumerate(keys) if key in keys[:i]), None)
    if repeated is not None:
        raise ObjectError(
            f"{repeated} is named twice (a folder, glob, spec file or pybullet sample may hold it "
            "too); name each object once"
        )
    for entry in objects:
        check_name(entry)
    return tuple(objects)


def _meant(text: str) -> str | None:
    """The object name a mistyped one most likely stands for: a built-in, or a pybullet object
    written without its leading zeros."""
    unpadded = re.fullmatch(r"random_(\d{1,2})", text)
    if unpadded:
        return f"random_{int(unpadded.group(1)):03d}"
    close = difflib.get_close_matches(text, BUILTINS, n=1)
    return close[0] if close else None


def load_urdf(
    path: Path,
    name: str,
    scale: float | None = None,
    mass: float | None = None,
    params: DecompositionParams | None = None,
    friction: float = 0.5,
) -> ObjectAsset:
    """A one-link URDF object: its visual (else collision) mesh, mesh scale and inertial mass
    (0, pybullet's static body: the mass a mesh gets).

    Raises:
        ObjectError: an unreadable URDF, no mesh, a mesh file not found, or a scale or mass
            that is no positive number.
    """
    import xml.etree.ElementTree as ElementTree

    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as exc:
        raise ObjectError(f"{path}: cannot read the URDF ({exc})") from exc
    mesh_tag = root.find(".//visual/geometry/mesh")
    if mesh_tag is None:
        mesh_tag = root.find(".//collision/geometry/mesh")
    if mesh_tag is None or "filename" not in mesh_tag.attrib:
        raise ObjectError(f"{path}: the URDF names no mesh file")
    urdf_scale = _urdf_numbers(path, "mesh scale", mesh_tag.attrib.get("scale", "1 1 1"), 3)
    mass_tag = root.find(".//inertial/mass")
    urdf_mass = None  # a mass of 0 (pybullet's mark of a static body) is none either
    if mass_tag is not None:
        text = mass_tag.attrib.get("value", "")
        urdf_mass = _urdf_numbers(path, "inertial mass", text, 1, zero=True)[0] or None
    factor = np.asarray(urdf_scale) * (scale if scale is not None else 1.0)
    mesh = load_mesh(_urdf_mesh_path(path, mesh_tag.attrib["filename"]), tuple(factor))
    return build_object(
        mesh, name, str(path), mass=mass or urdf_mass, friction=friction, params=params
    )


def _urdf_numbers(path: Path, what: str, text: str, count: int, zero: bool = False) -> list[float]:
    """The ``count`` positive (or, if ``zero``, also zero) numbers ``text`` holds (a URDF
    attribute's value)."""
    try:
        numbers = [float(word) for word in text.split()]
    except ValueError:
        numbers = []
    allowed = [number < np.inf and (number > 0 or (zero and number == 0)) for number in numbers]
    if len(numbers) != count or not all(allowed):
        wanted = "a positive number" if count == 1 else f"{count} positive numbers"
        wanted += " or 0" if zero else ""
        raise ObjectError(f"{path}: the URDF's {what} must be {wanted}, got {text!r}")
    return numbers


def _urdf_mesh_path(path: Path, filename: str) -> Path:
    """The mesh file a URDF names: relative to the URDF, ``file://`` absolute, or
    ``package://PKG/REST``, looked for as REST under a folder named PKG above the URDF (a ROS
    package's root), else beside the URDF (a package's own URDF folder)."""
    if filename.startswith("file://"):
        return Path(filename.removeprefix("file://"))
    if not filename.startswith("package://"):
        return path.parent / filename
    package, _, rest = filename.removeprefix("package://").partition("/")
    candidates = [root / rest for root in path.resolve().parents if root.name == package]
    candidates += [path.parent / rest, path.parent / package / rest]
    found = next((candidate for candidate in candidates if candidate.is_file()), None)
    if found is None:
        looked = ", ".join(str(candidate) for candidate in candidates)
        raise ObjectError(f"{path}: no mesh file {filename} (looked for {looked})")
    return found


def catalogue() -> list[tuple[str, str]]:
    """(name, description) of every object that can be named."""
    items = [(name, b.description) for name, b in BUILTINS.items()]
    urdfs = objectsets.pybullet_objects()
    if urdfs:
        items.append(
            (
                f"random_000 .. random_{len(urdfs) - 1:03d}",
                "pybullet random objects (pybullet:N draws N of them by --seed; pybullet:all)",
            )
        )
    return items
