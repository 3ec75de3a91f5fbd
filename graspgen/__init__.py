"""Top and side grasps of unknown objects from one depth view (Denoun et al.), and a baseline.

Pure NumPy/SciPy: usable on a real robot's point cloud, with no simulator installed.

Example:
    >>> import graspgen
    >>> grasp = graspgen.plan(points, method="denoun")  # points: (N, 3), world frame, z up
    >>> grasp.kind, grasp.position, grasp.rotation
"""

from graspgen.cloud import KINECT_V2_DEPTH, Intrinsics, depth_to_points
from graspgen.config import GraspConfig
from graspgen.errors import (
    CloudFileError,
    ConfigError,
    GraspError,
    InsufficientPointsError,
    InvalidCloudError,
    NoObjectError,
    NoPlaneError,
)
from graspgen.grasp import Grasp, euler_to_rotation, rotation_to_euler
from graspgen.io import load_cloud, save_ply
from graspgen.plane import Plane, fit_plane
from graspgen.planner import METHODS, Analysis, analyse, plan, plan_candidates

__all__ = [
    "KINECT_V2_DEPTH",
    "METHODS",
    "Analysis",
    "CloudFileError",
    "ConfigError",
    "Grasp",
    "GraspConfig",
    "GraspError",
    "InsufficientPointsError",
    "Intrinsics",
    "InvalidCloudError",
    "NoObjectError",
    "NoPlaneError",
    "Plane",
    "analyse",
    "depth_to_points",
    "euler_to_rotation",
    "fit_plane",
    "load_cloud",
    "plan",
    "plan_candidates",
    "rotation_to_euler",
    "save_ply",
]
