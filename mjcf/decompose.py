"""CoACD convex decomposition of a prepared mesh, capped for cheap collision and cached on disk
by a hash of the mesh and the parameters, so the second build of an object is instant. The
built-in objects' decompositions ship with the package (``SHIPPED``, keyed the same way), so a
fresh machine's first run does not wait for CoACD on them either (10.6 s on this VM)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import trimesh

from mjcf import COACD_TIMEOUT, LONGEST_TIMEOUT
from mjcf.cache import cache_dir, write_cached
from mjcf.child import in_child
from mjcf.errors import ObjectError

# The built-ins' parts as CoACD gave them (``scripts/ship_hulls.py`` writes them): a mesh, a
# parameter or a CoACD version of their own has another key and is decomposed as any other.
SHIPPED = Path(__file__).parent / "shipped" / "hulls"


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
        if not 0 < self.timeout <= LONGEST_TIMEOUT:
            raise ObjectError(
                f"the decomposition timeout must be positive seconds up to {LONGEST_TIMEOUT:g} "
                f"(a day), got {self.timeout}"
            )


def decompose(mesh: trimesh.Trimesh, params: DecompositionParams) -> tuple[list[np.ndarray], bool]:
    """CoACD convex parts of ``mesh`` (cached on disk); returns (hull vertex arrays, from cache)."""
    import coacd

    key = _cache_key(mesh, params, coacd_version=getattr(coacd, "__version__", "unknown"))
    path = cache_dir() / f"{key}.npz"
    for stored_at in (path, SHIPPED / path.name):
        if stored_at.is_file():
            with np.load(stored_at) as stored:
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
    """CoACD's parts of the mesh, computed in a child process (``in_child``): CoACD cannot be
    interrupted in the process that runs it, and a mesh that crashes it must not take the run.

    Raises:
        ObjectError: CoACD took longer than ``params.timeout``, failed or crashed.
    """
    return in_child(_coacd, (vertices, faces, params), params.timeout, "CoACD")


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
