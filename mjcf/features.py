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
