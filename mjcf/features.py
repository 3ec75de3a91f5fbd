"""Shape features of an object, computed once from its mesh, to ask where a planner fails.

- ``size``: the longest of its principal extents (m).
- ``elongation``: 1 - (second principal extent / first): 0 for a disc or ball, towards 1 for a
  stick.
- ``flatness``: 1 - (third principal extent / second): towards 1 for a plate.
- ``convexity``: the mesh's volume over its convex hull's (1 for a convex solid; ``None`` for an
  open surface, whose volume is undefined).
- ``hulls``: the convex parts its collision geometry has.
- ``mass``: kg.

Principal extents are the spans of the surface vertices along the principal axes of their
spread (PCA), so they do not depend on how the mesh was placed.
"""

from __future__ import annotations

import numpy as np
import trimesh

from mjcf.objects import ObjectAsset

FEATURES = ("size", "elongation", "flatness", "convexity", "hulls", "mass")


def principal_extents(vertices: np.ndarray) -> np.ndarray:
    """The spans of ``vertices`` along their principal axes, longest first."""
    centred = vertices - vertices.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    spans = np.ptp(centred @ axes.T, axis=0)
    return np.sort(spans)[::-1]


def narrowest_width(points: np.ndarray, fits: float | None = None) -> float:
    """The least width of the convex hull of ``points``: the narrowest slot it passes through.

    It is the width along a facet normal or along the cross product of two edges; the facets
    are tried first, and the edge pairs only when the narrowest facet width exceeds ``fits``
    (they can only be narrower: a regular tetrahedron's edge-to-edge width is 0.87 of its
    facet one).
    """
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    points = points[hull.vertices]
    width = float(np.ptp(points @ hull.equations[:, :3].T, axis=0).min())
    if fits is not None and width <= fits:
        return width
    triangles = hull.simplices
    sides = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [0, 2]]])
    edges = np.unique(np.sort(sides, axis=1), axis=0)
    vectors = hull.points[edges[:, 1]] - hull.points[edges[:, 0]]
    for start in range(0, len(vectors), 256):  # 256 x E directions at a time: bounded memory
        normals = np.cross(vectors[start : start + 256, None], vectors[None]).reshape(-1, 3)
        length = np.linalg.norm(normals, axis=1)
        normals = normals[length > 1e-12] / length[length > 1e-12, None]
        width = min(width, float(np.ptp(points @ normals.T, axis=0).min()))
    return width


def object_features(asset: ObjectAsset) -> dict[str, float | int | None]:
    """The features of ``asset`` (see the module docstring)."""
    first, second, third = principal_extents(asset.vertices)
    mesh = trimesh.Trimesh(asset.vertices, asset.faces, process=False)
    convexity = None
    if mesh.is_watertight and mesh.convex_hull.volume > 0:
        convexity = float(abs(mesh.volume) / mesh.convex_hull.volume)
    return {
        "size": float(first),
        "elongation": float(1.0 - second / first) if first > 0 else 0.0,
        "flatness": float(1.0 - third / second) if second > 0 else 0.0,
        "convexity": convexity,
        "hulls": len(asset.hulls),
        "mass": float(asset.mass),
    }
