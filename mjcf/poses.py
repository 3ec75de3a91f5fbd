"""Resting poses of an object on a plane, from trimesh's stable-pose analysis."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from mjcf.objects import ObjectAsset, ObjectError

MIN_PROBABILITY = 0.005  # rarer poses balance on an edge or tip and topple at a touch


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
    are one pose, their probabilities summed; poses rarer than MIN_PROBABILITY are dropped.
    """
    # The simulated body rests on its collision hulls, so their joint convex hull decides.
    support = np.vstack(asset.hulls)
    mesh = trimesh.Trimesh(support).convex_hull
    transforms, probabilities = trimesh.poses.compute_stable_poses(
        mesh, center_mass=np.zeros(3), n_samples=1, threshold=0.0
    )
    if len(transforms) == 0:
        raise ObjectError(f"{asset.name}: no stable resting pose found")
    classes: list[tuple[np.ndarray, float, np.ndarray, float]] = []  # rotation, height, shape, p
    for transform, probability in zip(transforms, probabilities, strict=True):
        rotation = np.asarray(transform)[:3, :3]
        rested = support @ rotation.T
        height = -float(rested[:, 2].min())
        shape = _shape_signature(rested)
        for k, (_, other_height, other_shape, other_p) in enumerate(classes):
            if abs(other_height - height) < 0.002 and np.allclose(other_shape, shape, atol=0.003):
                classes[k] = (*classes[k][:3], other_p + float(probability))
                break
        else:
            classes.append((rotation, height, shape, float(probability)))
    classes = [c for c in classes if c[3] >= MIN_PROBABILITY] or classes[:1]
    classes.sort(key=lambda item: -item[3])
    selected = classes[:count] if count else classes
    return [RestingPose(i, r, h, p) for i, (r, h, _, p) in enumerate(selected)]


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
