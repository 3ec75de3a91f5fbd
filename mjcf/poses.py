"""Resting poses of an object on a plane, from trimesh's stable-pose analysis."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import trimesh

from mjcf.cache import cache_dir, write_cached
from mjcf.objects import ObjectAsset, ObjectError

MIN_PROBABILITY = 0.005  # rarer poses balance on an edge or tip and topple at a touch
MIN_MARGIN = 0.003  # m: the centre of mass must project this far inside the support polygon
LIKELY = 0.2  # poses this probable are kept on any margin: a lying cylinder rolls, then rests


@dataclass(frozen=True)
class RestingPose:
    """A way the object rests on the table.

    Attributes:
        index: rank by probability, 0 the most likely.
        rotation: (3, 3) object-to-table rotation.
        height: height of the object frame (its centre of mass) above the table.
        probability: share of random drops that end in this pose (trimesh's estimate).
    """

    index: int
    rotation: np.ndarray
    height: float
    probability: float

    def quaternion(self, yaw: float = 0.0) -> np.ndarray:
        """(w, x, y, z) of the pose turned by ``yaw`` about the table normal."""
        c, s = np.cos(yaw), np.sin(yaw)
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return _matrix_to_quat(turn @ self.rotation)


def stable_poses(asset: ObjectAsset, count: int | None = None) -> list[RestingPose]:
    """The object's resting poses on a horizontal plane, most probable first.

    Poses are about the object frame's origin (the centre of mass), the collision hulls touching
    z = 0.
    Poses that look alike (same height and footprint, as the facets of a cylinder's side do)
    are one pose, their probabilities summed. Poses rarer than MIN_PROBABILITY are dropped, and
    so are unlikely ones (below LIKELY) whose centre of mass lies within MIN_MARGIN of the
    support polygon's edge: they topple at a touch, or in simulation on the contacts' softness.

    The poses are cached on disk by the hulls (trimesh's analysis takes ~60 ms an object: a
    minute for a thousand).
    """
    path = cache_dir("poses") / f"{_cache_key(asset)}.npz"
    if path.is_file():
        with np.load(path) as stored:
            rotations, heights, probabilities = (stored[k] for k in ("rotation", "height", "p"))
    else:
        rotations, heights, probabilities = _resting(asset)
        write_cached(path, {"rotation": rotations, "height": heights, "p": probabilities})
    poses = [
        RestingPose(i, rotation, float(height), float(probability))
        for i, (rotation, height, probability) in enumerate(
            zip(rotations, heights, probabilities, strict=True)
        )
    ]
    return poses[:count] if count else poses


def _cache_key(asset: ObjectAsset) -> str:
    digest = hashlib.sha256()
    for hull in asset.hulls:
        digest.update(np.ascontiguousarray(hull, dtype=np.float64).tobytes())
    rules = (MIN_PROBABILITY, MIN_MARGIN, LIKELY, trimesh.__version__)
    digest.update(repr(rules).encode())
    return digest.hexdigest()[:32]


def _resting(asset: ObjectAsset) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every firm resting pose, most probable first: rotations, heights, probabilities."""
    # The simulated body rests on its collision hulls, so their joint convex hull decides.
    support = np.vstack(asset.hulls)
    mesh = trimesh.Trimesh(support).convex_hull
    transforms, probabilities = trimesh.poses.compute_stable_poses(
        mesh, center_mass=np.zeros(3), n_samples=1, threshold=0.0
    )
    if len(transforms) == 0:
        raise ObjectError(f"{asset.name}: no stable resting pose found")
    classes: list[dict] = []
    for transform, probability in zip(transforms, probabilities, strict=True):
        rotation = np.asarray(transform)[:3, :3]
        rested = support @ rotation.T
        facet = {
            "rotation": rotation,
            "height": -float(rested[:, 2].min()),
            "shape": _shape_signature(rested),
            "probability": float(probability),
            "margin": _stability_margin(rested),
        }
        for pose in classes:
            if abs(pose["height"] - facet["height"]) < 0.002 and np.allclose(
                pose["shape"], facet["shape"], atol=0.003
            ):
                pose["probability"] += facet["probability"]
                if facet["margin"] > pose["margin"]:  # rest it on its steadiest facet
                    pose.update(rotation=rotation, margin=facet["margin"])
                break
        else:
            classes.append(facet)
    firm = [
        c
        for c in classes
        if c["probability"] >= MIN_PROBABILITY
        and (c["margin"] >= MIN_MARGIN or c["probability"] >= LIKELY)
    ]
    if not firm:  # nothing rests firmly: keep the steadiest pose
        firm = [max(classes, key=lambda c: c["margin"])]
    firm.sort(key=lambda c: -c["probability"])
    return (
        np.array([c["rotation"] for c in firm]),
        np.array([c["height"] for c in firm]),
        np.array([c["probability"] for c in firm]),
    )


STANDING = 0.9  # height over the longest footprint side from which a resting object stands
FLAT = 0.4  # height over the shortest side under which it lies flat (folded gloves: 0.25)


def resting_kind(asset: ObjectAsset, pose: RestingPose) -> str:
    """``standing``, ``lying`` or ``flat``: the object's height against its footprint's sides."""
    rested = np.vstack(asset.hulls) @ pose.rotation.T
    height = float(np.ptp(rested[:, 2]))
    centred = rested[:, :2] - rested[:, :2].mean(axis=0)
    sides = np.ptp(centred @ np.linalg.svd(centred, full_matrices=False)[2].T, axis=0)
    if height >= STANDING * sides.max():
        return "standing"
    return "flat" if height < FLAT * sides.min() else "lying"


def _stability_margin(rested: np.ndarray) -> float:
    """Distance from the centre of mass's projection (the origin) to the support polygon's edge.

    Negative when it falls outside; the polygon is the hull of the points touching the plane.
    """
    from scipy.spatial import ConvexHull, QhullError

    low = rested[:, 2].min()
    footprint = rested[rested[:, 2] < low + 1e-3, :2]  # within the contacts' softness
    if len(footprint) < 3:
        return -np.inf
    try:
        hull = ConvexHull(footprint)
    except QhullError:  # collinear contacts: an edge, not a face
        return -np.inf
    return float(-np.max(hull.equations[:, 2]))


def _shape_signature(rested: np.ndarray) -> np.ndarray:
    """Height and sorted horizontal extents: equal for poses that differ by a symmetry."""
    horizontal = rested[:, :2] - rested[:, :2].mean(axis=0)
    _, _, axes = np.linalg.svd(horizontal, full_matrices=False)
    spans = np.ptp(horizontal @ axes.T, axis=0)
    return np.array([np.ptp(rested[:, 2]), *sorted(spans)])


def _matrix_to_quat(rotation: np.ndarray) -> np.ndarray:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation).ravel())
    return quat
