"""Any mesh to a simulation-ready object: repaired surface, capped CoACD convex parts
(``mjcf.decompose``), mass. The object frame is the mesh's centre of mass."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from mjcf.decompose import DecompositionParams, decompose
from mjcf.errors import ObjectError

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
MIN_EXTENT = 0.005  # m: smaller is a mesh in the wrong unit, or degenerate
MAX_EXTENT = 1.0  # m: larger cannot be grasped on a 60 cm table


@dataclass(frozen=True)
class ObjectAsset:
    """A graspable object: visual surface, convex collision parts and mass properties.

    Attributes:
        name: object name (built-in name or file stem).
        vertices: (V, 3) visual mesh vertices, metres, object frame (origin at the centre of mass).
        faces: (F, 3) triangle indices.
        hulls: convex parts, each an (n, 3) vertex array in the object frame.
        mass: kilograms.
        inertia: (3, 3) inertia tensor about the centre of mass (kg m²), of the solid.
        friction: sliding friction coefficient of its surface against the finger pads.
        reflectivity: near-infrared (850 nm) reflectivity of its surface, for depth drop-out.
        source: where the mesh came from.
        cached: whether the decomposition came from the disk cache.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    hulls: tuple[np.ndarray, ...]
    mass: float
    inertia: np.ndarray
    friction: float
    source: str
    cached: bool = False
    reflectivity: float = 0.5

    @property
    def extents(self) -> np.ndarray:
        """Axis-aligned size of the visual mesh in the object frame."""
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)


def load_mesh(path: str | Path, scale: float | tuple[float, float, float] = 1.0) -> trimesh.Trimesh:
    """Reads a mesh file (in metres after ``scale``), repaired where trimesh can.

    Raises:
        ObjectError: missing or unreadable file, no triangles, or a degenerate surface.
    """
    path = Path(path)
    if not path.is_file():
        raise ObjectError(f"{path}: no such mesh file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectError(f"{path}: unsupported mesh format; use one of {MESH_SUFFIXES}")
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds for a corrupt file
        raise ObjectError(f"{path}: cannot read the mesh ({type(exc).__name__}: {exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ObjectError(f"{path}: the file holds no triangles")
    mesh.apply_scale(scale)
    return prepare_mesh(mesh, str(path))


def prepare_mesh(mesh: trimesh.Trimesh, label: str) -> trimesh.Trimesh:
    """Repairs a mesh, checks it is a plausible object in metres, and centres it on its COM."""
    mesh = mesh.copy()
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    trimesh.repair.fix_normals(mesh)
    if len(mesh.faces) < 4 or not np.all(np.isfinite(mesh.vertices)):
        raise ObjectError(f"{label}: degenerate mesh ({len(mesh.faces)} usable triangles)")
    extents = mesh.extents
    if extents.min() < 1e-4 * max(extents.max(), 1e-12):
        raise ObjectError(
            f"{label}: degenerate mesh, thinner than 1e-4 of its length along one axis "
            f"(extents {', '.join(f'{e:.3g}' for e in extents)} m)"
        )
    if extents.max() < MIN_EXTENT or extents.max() > MAX_EXTENT:
        raise ObjectError(
            f"{label}: object is {extents.max():.4g} m across; expected {MIN_EXTENT}-{MAX_EXTENT} "
            "m: give the mesh in metres or pass --scale"
        )
    mesh.apply_translation(-_centre_of_mass(mesh))
    return mesh


def _centre_of_mass(mesh: trimesh.Trimesh) -> np.ndarray:
    return np.asarray(solid(mesh).center_mass)


def solid(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The closed surface whose interior is the object: the mesh, or its hull if it is open."""
    return mesh if mesh.is_watertight and mesh.volume > 0 else mesh.convex_hull


def check_values(
    scale: float | None, mass: float | None, friction: float | None, owner: str = ""
) -> None:
    """Refuses a scale, mass or friction (each may be left out) that is not a positive finite
    number.

    Raises:
        ObjectError: the value at fault named (after ``owner``, the object, if given).
    """
    for what, value in (("scale", scale), ("mass", mass), ("friction", friction)):
        if value is not None and not 0 < value < math.inf:
            said = f"{what} must be positive and finite, got {value}"
            raise ObjectError(f"{owner}: {said}" if owner else said)


def build_object(
    mesh: trimesh.Trimesh,
    name: str,
    source: str,
    mass: float | None = None,
    density: float = 500.0,
    friction: float = 0.5,
    params: DecompositionParams | None = None,
    reflectivity: float = 0.5,
) -> ObjectAsset:
    """Decomposes a prepared mesh (see ``prepare_mesh``) into a simulation-ready object.

    The mass is ``mass`` if given, else the enclosed volume times ``density`` (kg/m³); the
    inertia is that of the solid of uniform density, so the simulated body balances where the
    real one does, whatever the convex parts' overlaps.
    """
    check_values(None, mass, friction, owner=name)
    hulls, cached = decompose(mesh, params or DecompositionParams())
    body = solid(mesh)
    mass = float(mass) if mass is not None else density * float(body.volume)
    return ObjectAsset(
        name=name,
        vertices=np.asarray(mesh.vertices, dtype=np.float64),
        faces=np.asarray(mesh.faces, dtype=np.int32),
        hulls=tuple(hulls),
        mass=mass,
        inertia=np.asarray(body.moment_inertia) * (mass / float(body.volume)),
        friction=friction,
        source=source,
        cached=cached,
        reflectivity=reflectivity,
    )
