"""Scene to object: crop, dominant plane, points above it, largest Euclidean cluster."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspgen import cloud
from graspgen.config import GraspConfig
from graspgen.errors import InsufficientPointsError, NoObjectError
from graspgen.plane import Plane, fit_plane

MIN_SCENE_POINTS = 10


@dataclass(frozen=True)
class Segmentation:
    """The supporting plane and the object's points (world frame)."""

    plane: Plane
    object_points: np.ndarray
    plane_inliers: int
    scene_points: int


def segment(points: object, config: GraspConfig) -> Segmentation:
    """Splits a scene cloud into the dominant plane and the largest object cluster above it.

    Raises:
        GraspError: (a subclass) for a malformed cloud, too few points after cropping, no plane,
            or nothing above the plane.
    """
    array = cloud.as_array(points)
    if config.crop is None:
        scene = cloud.as_points(array, min_points=MIN_SCENE_POINTS)
    else:
        lower, upper = (np.asarray(corner) for corner in config.crop)
        scene = cloud.crop(array, lower, upper)
        if len(scene) < MIN_SCENE_POINTS:
            cloud.as_points(array, min_points=MIN_SCENE_POINTS)  # names a NaN or tiny cloud
            corners = " to ".join(f"({', '.join(f'{v:g}' for v in c)})" for c in (lower, upper))
            raise InsufficientPointsError(
                f"only {len(scene)} points lie inside the crop box {corners}; widen it, or crop "
                "nothing (--crop none; crop=None in Python)"
            )
    scene = scene.astype(np.float64, copy=False)
    if config.voxel_size is not None:
        scene = cloud.voxel_downsample(scene, config.voxel_size)
    plane, inliers = fit_plane(
        scene,
        threshold=config.plane_threshold,
        iterations=config.ransac_iterations,
        min_fraction=config.min_plane_fraction,
        seed=config.seed,
    )
    above = scene[plane.signed_distance(scene) > config.plane_threshold]
    if len(above) < config.min_object_points:
        raise NoObjectError(
            f"{len(above)} points lie above the plane (at least {config.min_object_points} "
            "needed): no object in view, or it is flatter than plane_threshold"
        )
    obj = cloud.largest_cluster(above, config.cluster_tolerance)
    if len(obj) < config.min_object_points:
        raise NoObjectError(
            f"the largest cluster above the plane has {len(obj)} points "
            f"(at least {config.min_object_points} needed); lower min_object_points or "
            "raise cluster_tolerance"
        )
    return Segmentation(
        plane=plane,
        object_points=obj,
        plane_inliers=int(np.count_nonzero(inliers)),
        scene_points=len(scene),
    )
