"""Any mesh to a simulation-ready object: repaired surface, capped CoACD convex parts, mass.

Decompositions are cached on disk by a hash of the mesh and the parameters, so the second build
of an object is instant. The object frame is the mesh's centre of mass.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import trimesh

from mjcf import COACD_TIMEOUT
from mjcf.errors import ObjectError

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
MIN_EXTENT = 0.005  # m: smaller is a mesh in the wrong unit, or degenerate
MAX_EXTENT = 1.0  # m: larger cannot be grasped on a 60 cm table


@dataclass(frozen=True)
class DecompositionParams:
    """CoACD settings. Few, small hulls keep MJX collision cheap."""

    max_hulls: int = field(default=8, metadata={"help": "most convex parts per object"})
    max_hull_vertices: int = field(default=32, metadata={"help": "most vertices per convex part"})
    threshold: float = field(default=0.03, metadata={"help": "CoACD concavity threshold"})
    resolution: int = 500
    mcts_iterations: int = 30
    mcts_nodes: int = 10
    mcts_max_depth: int = 2
    preprocess_resolution: int = 20
    seed: int = 0
    timeout: float = field(
        default=COACD_TIMEOUT,
        metadata={
            "help": "seconds CoACD may take on one object before it is left out",
            "cache_key": False,  # how long one may wait does not change the parts
        },
    )

    def __post_init__(self) -> None:
        if self.max_hulls < 1 or self.max_hull_vertices < 4:
            raise ObjectError(
                f"max_hulls must be >= 1 and max_hull_vertices >= 4, got {self.max_hulls} and "
                f"{self.max_hull_vertices}"
            )
        if not self.timeout > 0:
            raise ObjectError(f"the decomposition timeout must be positive, got {self.timeout}")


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


def cache_dir(kind: str = "hulls") -> Path:
    """Where results of ``kind`` (``hulls``: decompositions, ``poses``: resting poses) are
    cached: $GRASPEVAL_CACHE, else ~/.cache/graspeval."""
    root = os.environ.get("GRASPEVAL_CACHE") or Path.home() / ".cache" / "graspeval"
    return Path(root) / kind


def write_cached(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes ``arrays`` to the cache file ``path`` by rename: two runs filling the cache at
    once each leave a whole file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as tmp:
        np.savez(tmp, **arrays)
    os.replace(tmp.name, path)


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
        raise ObjectError(f"{label}: degenerate mesh, flat along one axis (extents {extents})")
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


def decompose(mesh: trimesh.Trimesh, params: DecompositionParams) -> tuple[list[np.ndarray], bool]:
    """CoACD convex parts of ``mesh`` (cached on disk); returns (hull vertex arrays, from cache)."""
    import coacd

    key = _cache_key(mesh, params, coacd_version=getattr(coacd, "__version__", "unknown"))
    path = cache_dir() / f"{key}.npz"
    if path.is_file():
        with np.load(path) as stored:
            return [stored[f"hull_{i}"] for i in range(len(stored.files))], True
    parts = _coacd_with_timeout(np.asarray(mesh.vertices), np.asarray(mesh.faces), params)
    hulls = [_capped_hull(np.asarray(v), params.max_hull_vertices) for v, _ in parts]
    hulls = [h for h in hulls if h is not None][: params.max_hulls]
    if not hulls:
        raise ObjectError("CoACD produced no usable convex part; check the mesh")
    write_cached(path, {f"hull_{i}": h for i, h in enumerate(hulls)})
    return hulls, False


def _coacd_with_timeout(
    vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams
) -> list[tuple[np.ndarray, np.ndarray]]:
    """CoACD's parts of the mesh, computed in a child process that is killed after
    ``params.timeout`` seconds (CoACD cannot be interrupted in the process that runs it).

    The child forks from a fork server (safe beside threads, ~30 ms a child once it runs).

    Raises:
        ObjectError: CoACD took longer than the timeout, or failed.
    """
    context = multiprocessing.get_context("forkserver")
    with context.Pool(1) as pool:
        result = pool.apply_async(_coacd, (vertices, faces, params))
        try:
            return result.get(params.timeout)
        except multiprocessing.TimeoutError:
            raise ObjectError(
                f"CoACD took more than {params.timeout:g} s; raise --decompose-timeout or "
                "simplify the mesh"
            ) from None
        except Exception as exc:  # CoACD's own errors come back pickled from the child
            raise ObjectError(f"CoACD failed ({type(exc).__name__}: {exc})") from exc


def _coacd(
    vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams
) -> list[tuple[np.ndarray, np.ndarray]]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(vertices, faces),
        threshold=params.threshold,
        max_convex_hull=params.max_hulls,
        max_ch_vertex=params.max_hull_vertices,
        decimate=True,
        resolution=params.resolution,
        mcts_iterations=params.mcts_iterations,
        mcts_nodes=params.mcts_nodes,
        mcts_max_depth=params.mcts_max_depth,
        preprocess_resolution=params.preprocess_resolution,
        seed=params.seed,
    )
    return [(np.asarray(v), np.asarray(f)) for v, f in parts]


def _capped_hull(vertices: np.ndarray, cap: int) -> np.ndarray | None:
    """Vertices of the convex hull, thinned by farthest-point sampling to at most ``cap``."""
    try:
        hull = trimesh.Trimesh(vertices).convex_hull
    except Exception:  # a flat or tiny part has no 3-D hull
        return None
    points = np.asarray(hull.vertices)
    if len(points) < 4 or hull.volume <= 1e-12:
        return None
    if len(points) <= cap:
        return points
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(axis=0), axis=1)))]
    distance = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < cap:
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return points[chosen]


def _cache_key(mesh: trimesh.Trimesh, params: DecompositionParams, coacd_version: str) -> str:
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).round(9).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    keyed = {
        f.name: getattr(params, f.name) for f in fields(params) if f.metadata.get("cache_key", True)
    }
    digest.update(json.dumps({**keyed, "coacd": coacd_version}, sort_keys=True).encode())
    return digest.hexdigest()[:32]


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
    if mass is not None and not mass > 0:
        raise ObjectError(f"{name}: mass must be positive, got {mass}")
    if not friction > 0:
        raise ObjectError(f"{name}: friction must be positive, got {friction}")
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
