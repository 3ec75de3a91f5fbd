"""Clouds in a sensor's own frame: into a world frame with z up, and grasps back out of it.

The planners work in a world frame whose z points up from the table. A real camera gives its
own frame (z forward along the optical axis, y down). With the camera's pose known, one
transform takes the cloud into the world (``transform_points``); without it, ``level`` makes a
world frame from the scene itself: the dominant plane is the table, its normal turned towards
the camera is up, the origin is the camera's foot on the table, and x is the camera's
viewing direction along the table (so the robot, taken to stand at the origin, sees the objects
ahead of it, and side grasps come from the camera's side).
"""

from __future__ import annotations

import numpy as np

from graspgen.config import GraspConfig
from graspgen.errors import ConfigError
from graspgen.plane import fit_plane

_OPTICAL_AXIS = np.array([0.0, 0.0, 1.0])


def transform_points(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``transform`` (4x4) applied to (N, 3) points."""
    return points @ transform[:3, :3].T + transform[:3, 3]


def pose_matrix(position: tuple[float, float, float], quaternion: tuple[float, ...]) -> np.ndarray:
    """The 4x4 pose of a position and a unit quaternion (w, x, y, z).

    Raises:
        ConfigError: a quaternion of (near) zero length.
    """
    q = np.asarray(quaternion, dtype=float)
    norm = np.linalg.norm(q)
    if q.shape != (4,) or norm < 1e-9:
        raise ConfigError(
            f"a camera pose needs a non-zero quaternion QW,QX,QY,QZ, got {quaternion}"
        )
    w, x, y, z = q / norm
    pose = np.eye(4)
    pose[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    pose[:3, 3] = position
    return pose


def level(points: np.ndarray, config: GraspConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A camera-frame cloud in a world frame levelled on its dominant plane.

    Returns:
        The (N, 3) world points and the 4x4 transform taking camera-frame points to them
        (its inverse takes a grasp planned in the world back to the camera frame).

    Raises:
        NoPlaneError: no dominant plane (see ``fit_plane``).
        ConfigError: the camera looks along the plane's normal, so no viewing direction
            along the table exists to orient x.
    """
    config = config or GraspConfig()
    points = np.asarray(points, dtype=float)
    finite = points[np.isfinite(points).all(axis=1)]
    plane, _ = fit_plane(
        finite, config.plane_threshold, config.ransac_iterations, config.min_plane_fraction,
        config.seed,
    )  # fmt: skip
    up = plane.normal if plane.offset < 0 else -plane.normal  # the camera (origin) above it
    forward = _OPTICAL_AXIS - (_OPTICAL_AXIS @ up) * up
    if np.linalg.norm(forward) < 1e-6:
        forward = np.array([1.0, 0.0, 0.0]) - up[0] * up  # looking straight down: any x
        if np.linalg.norm(forward) < 1e-6:
            raise ConfigError("cannot orient the levelled frame: degenerate plane normal")
    x = forward / np.linalg.norm(forward)
    rotation = np.stack([x, np.cross(up, x), up])  # rows: world axes in camera coordinates
    foot = -plane.signed_distance(np.zeros((1, 3)))[0] * plane.normal  # camera's foot
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = -rotation @ foot
    return transform_points(transform, points), transform
