"""Top and side grasps of unknown objects from one depth view (Denoun et al.), and a baseline.

Pure NumPy/SciPy: usable on a real robot's point cloud, with no simulator installed.

Example:
    >>> import graspgen
    >>> grasp = graspgen.plan(points, method="denoun")  # points: (N, 3), world frame, z up
    >>> grasp.kind, grasp.position, grasp.rotation

A planner of one's own is a function ``(points, config, reachable) -> Grasp`` (``Planner``;
see ``graspgen.planners``), named ``package.module:function`` wherever a method is named.
"""

import importlib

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

# The rest is imported on first use (``import graspgen`` stays light for a CLI's start):
# public name -> the module that defines it.
_LAZY = {
    "Analysis": "planner",
    "Grasp": "grasp",
    "GraspConfig": "config",
    "Intrinsics": "cloud",
    "KINECT_V2_DEPTH": "cloud",
    "METHODS": "planner",
    "PlanContext": "planners",
    "Plane": "plane",
    "Planner": "planners",
    "Reachable": "planners",
    "ResolvedPlanner": "planners",
    "analyse": "planner",
    "available_names": "planners",
    "denoun": "planner",
    "depth_to_points": "cloud",
    "euler_to_rotation": "grasp",
    "fit_plane": "plane",
    "gripper_frame": "grasp",
    "level": "frames",
    "load_cloud": "io",
    "plan": "planner",
    "plan_candidates": "planner",
    "pose_matrix": "frames",
    "resolve": "planners",
    "rotation_to_euler": "grasp",
    "save_ply": "io",
    "suzuki": "planner",
    "transform_points": "frames",
}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f"graspgen.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'graspgen' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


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
