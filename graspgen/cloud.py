"""Point-cloud utilities: depth to world points, cropping, downsampling, outlier removal."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspgen.errors import InsufficientPointsError, InvalidCloudError


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention: x right, y down, z forward)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def vertical_fov_deg(self) -> float:
        """Full vertical field of view in degrees."""
        return float(np.degrees(2.0 * np.arctan2(self.height / 2.0, self.fy)))


KINECT_V2_DEPTH = Intrinsics(width=512, height=424, fx=365.5, fy=365.5, cx=254.9, cy=205.4)


def as_points(points: object, min_points: int = 1) -> np.ndarray:
    """Validates an (N, 3) cloud and returns its finite rows (float32 input stays float32).

    Raises:
        InvalidCloudError: wrong shape, or no finite point at all.
        InsufficientPointsError: fewer than ``min_points`` finite points.
    """
    array = as_array(points)
    finite = array[np.isfinite(array.sum(axis=1))]
    if len(array) and not len(finite):
        raise InvalidCloudError(f"all {len(array)} points are NaN or infinite")
    if len(finite) < min_points:
        raise InsufficientPointsError(
            f"the cloud has {len(finite)} finite points; at least {min_points} are needed"
        )
    return finite


def as_array(points: object) -> np.ndarray:
    """Checks the (N, 3) shape and returns a float array (no copy for float32/float64 input)."""
    try:
        array = np.asarray(points)
        if np.iscomplexobj(array):  # casting would drop the imaginary parts with a warning
            raise TypeError(f"complex values ({array.dtype}) are no coordinates")
        if array.dtype not in (np.float32, np.float64):
            array = array.astype(np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidCloudError(f"points must be a numeric (N, 3) array: {exc}") from exc
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidCloudError(f"points must have shape (N, 3), got {array.shape}")
    return array


def depth_to_points(
    depth: np.ndarray, intrinsics: Intrinsics, camera_to_world: np.ndarray | None = None
) -> np.ndarray:
    """Back-projects a metric depth image to points; NaN, zero and negative depths are dropped.

    Args:
        depth: (H, W) depth along the optical axis, metres.
        intrinsics: pinhole intrinsics of the image.
        camera_to_world: 4x4 pose of the optical frame (OpenCV axes) in the world; identity if None.

    Returns:
        (N, 3) points in the world frame, in row-major pixel order.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise InvalidCloudError(
            f"depth image is {depth.shape}, "
            f"intrinsics expect {(intrinsics.height, intrinsics.width)}"
        )
    valid = np.isfinite(depth) & (depth > 0)
    rows, cols = np.nonzero(valid)
    z = depth[valid]
    x = (cols - intrinsics.cx) * z / intrinsics.fx
    y = (rows - intrinsics.cy) * z / intrinsics.fy
    camera_points = np.stack([x, y, z], axis=1)
    if camera_to_world is None:
        return camera_points
    pose = np.asarray(camera_to_world, dtype=np.float64)
    points = camera_points @ pose[:3, :3].T
    for axis in range(3):  # a column at a time: broadcasting a 3-vector over rows is 4x slower
        points[:, axis] += pose[axis, 3]
    return points


def crop(points: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Keeps the points inside the axis-aligned box [lower, upper] (bounds included).

    Rows holding NaN fail every comparison, so cropping also drops non-finite points.
    """
    kept = points
    for axis in (2, 0, 1):  # height first: seen from above, most points lie below a table top
        column = kept[:, axis]
        kept = kept[(column >= lower[axis]) & (column <= upper[axis])]
    return kept


def voxel_downsample(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Replaces the points of each occupied voxel by their mean."""
    keys = np.floor(points / voxel_size).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse.ravel(), points)
    return sums / counts[:, None]


def cluster_labels(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Labels connected components of points whose voxels (edge ``tolerance``) touch.

    Occupied voxels are linked to their 26 neighbours, so two points closer than ``tolerance``
    always share a label; this grid approximation of Euclidean clustering is linear in N.
    """
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    keys = np.floor(points / tolerance).astype(np.int64)
    voxels, inverse = np.unique(keys, axis=0, return_inverse=True)
    from scipy.spatial import cKDTree  # imported when clustering, not with the module

    pairs = cKDTree(voxels).query_pairs(r=np.sqrt(3.0) + 1e-6, output_type="ndarray")
    parent = np.arange(len(voxels))
    # Union-find by repeated pointer jumping: the pair arrays stay vectorised.
    while len(pairs):
        a, b = parent[pairs[:, 0]], parent[pairs[:, 1]]
        differ = a != b
        if not np.any(differ):
            break
        lo, hi = np.minimum(a[differ], b[differ]), np.maximum(a[differ], b[differ])
        np.minimum.at(parent, hi, lo)
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped
        pairs = pairs[differ]
    _, labels = np.unique(parent, return_inverse=True)
    return labels[inverse.ravel()]


def largest_cluster(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Returns the points of the largest cluster (see ``cluster_labels``)."""
    labels = cluster_labels(points, tolerance)
    if len(labels) == 0:
        return points
    return points[labels == np.bincount(labels).argmax()]


def remove_small_clusters(points: np.ndarray, tolerance: float, min_size: int) -> np.ndarray:
    """Drops every cluster with fewer than ``min_size`` points (see ``cluster_labels``)."""
    labels = cluster_labels(points, tolerance)
    return points[np.bincount(labels)[labels] >= min_size] if len(labels) else points


def remove_outliers(points: np.ndarray, radius: float, min_neighbors: int) -> np.ndarray:
    """Drops points with fewer than ``min_neighbors`` other points within ``radius``."""
    if len(points) <= min_neighbors:
        raise InsufficientPointsError(
            f"{len(points)} points cannot each have {min_neighbors} neighbours"
        )
    from scipy.spatial import cKDTree

    counts = cKDTree(points).query_ball_point(points, r=radius, return_length=True)
    return points[counts - 1 >= min_neighbors]
