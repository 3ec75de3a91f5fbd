"""Top and side grasps of unknown objects from one depth view (Denoun et al.), and a baseline.

Pure NumPy/SciPy: usable on a real robot's point cloud, with no simulator installed.

Example:
    >>> import graspgen
    >>> grasp = graspgen.plan(points, method="denoun")  # points: (N, 3), world frame, z up
    >>> grasp.kind, grasp.position, grasp.rotation

A planner of one's own is a function ``(points, config, reachable) -> Grasp`` (``Planner``;
see ``graspgen.planners``), named ``package.module:function`` wherever a method is named.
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
    UnknownPlannerError,
)
from graspgen.frames import level, pose_matrix, transform_points
from graspgen.grasp import Grasp, euler_to_rotation, gripper_frame, rotation_to_euler
from graspgen.io import load_cloud, save_ply
from graspgen.plane import Plane, fit_plane
from graspgen.planner import METHODS, Analysis, analyse, denoun, plan, plan_candidates, suzuki
from graspgen.planners import (
    PlanContext,
    Planner,
    Reachable,
    ResolvedPlanner,
    available_names,
    resolve,
)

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
    "PlanContext",
    "Plane",
    "Planner",
    "Reachable",
    "ResolvedPlanner",
    "UnknownPlannerError",
    "analyse",
    "available_names",
    "denoun",
    "depth_to_points",
    "euler_to_rotation",
    "fit_plane",
    "gripper_frame",
    "level",
    "load_cloud",
    "plan",
    "plan_candidates",
    "pose_matrix",
    "resolve",
    "rotation_to_euler",
    "save_ply",
    "suzuki",
    "transform_points",
]
