"""``graspeval plan`` (a grasp on a cloud file) and ``graspeval planners`` (the names a run can
use)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Container
from pathlib import Path

from eval import configargs
from eval.cli.common import UserError, add_command
from eval.errors import ConfigValueError


def _plan(args: argparse.Namespace) -> int:
    import numpy as np

    import graspgen

    config = configargs.config_from_args(args, graspgen.GraspConfig)
    points = graspgen.load_cloud(args.file)
    back = np.eye(4)  # from the planning frame to the frame the grasp is reported in
    if args.camera_pose:
        points = graspgen.transform_points(_camera_pose(args.camera_pose), points)
    elif args.frame == "camera":
        points, levelled = graspgen.level(points, config)
        back = np.linalg.inv(levelled)
    if args.all:  # built-in planners only
        grasps = graspgen.plan_candidates(points, method=args.method, config=config)
    else:
        grasps = [_plan_one(points, args.method, config)]
    frame = "camera" if args.frame == "camera" and not args.camera_pose else "world"
    described = [{**g.transformed(back).to_dict(), "frame": frame} for g in grasps]
    print(json.dumps(described if args.all else described[0], indent=2))
    return 0


def _plan_one(points, method: str, config):
    """The grasp of planner ``method``; a plug-in's own failure as one line, as a run records
    it (a built-in's keeps its traceback: that fault is ours)."""
    import graspgen
    from graspgen.planners import PLANNER_FAILURES, failure_line, seed_global_random

    planner = graspgen.resolve(method)
    seed_global_random(config.seed)  # as a run does: the same draws for the same --seed
    try:
        return graspgen.plan(points, method=planner.function, config=config)
    except graspgen.GraspError:
        raise
    except PLANNER_FAILURES as exc:
        if planner.source == "builtin":
            raise
        raise UserError(
            f"planner {method!r} ({planner.source}) raised {failure_line(exc)}"
        ) from None


def _camera_pose(text: str):
    """The camera-to-world pose of ``--camera-pose``: X,Y,Z,QW,QX,QY,QZ or a file of a 4x4."""
    import numpy as np

    import graspgen

    if Path(text).is_file():
        try:
            pose = np.load(text) if text.endswith(".npy") else np.loadtxt(text, delimiter=None)
            pose = np.asarray(pose, dtype=float).reshape(4, 4)
        except ValueError as exc:
            raise UserError(f"--camera-pose {text}: not a 4x4 matrix ({exc})") from exc
        rotation = pose[:3, :3]
        rigid = (
            np.all(np.isfinite(pose))
            and np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)
            and np.linalg.det(rotation) > 0
            and np.allclose(pose[3], [0, 0, 0, 1])
        )
        if not rigid:
            raise UserError(
                f"--camera-pose {text}: not a rigid transform (an orthonormal, right-handed "
                "rotation, a finite translation, last row 0 0 0 1)"
            )
        return pose
    try:
        values = configargs.parse_value(text, tuple[float, ...], "camera_pose")
    except ConfigValueError:
        raise UserError(
            f"--camera-pose {text}: no such file, and not X,Y,Z,QW,QX,QY,QZ either"
        ) from None
    if len(values) != 7:
        raise UserError(
            f"--camera-pose needs 7 numbers X,Y,Z,QW,QX,QY,QZ or a file of a 4x4 matrix; got "
            f"{len(values)} in {text!r}"
        )
    return graspgen.pose_matrix(values[:3], values[3:])


def _planners(_: argparse.Namespace) -> int:
    import graspgen

    for name in graspgen.available_names():
        try:
            planner = graspgen.resolve(name)
        except graspgen.GraspError as exc:  # an installed plug-in that cannot be imported
            print(f"{name}\tunusable: {exc}")
            continue
        version = planner.version or "unversioned"
        print(f"{name}\t{planner.target}\t{planner.source}\t{version}")
    print("package.module:function\tany function of the planner interface (graspgen.planners)")
    return 0


def add_parsers(commands: argparse._SubParsersAction, flags_for: Container[str]) -> None:
    """``plan`` and ``planners``; the flags of those in ``flags_for``."""
    plan = add_command(
        commands,
        "plan",
        _plan,
        "plan a grasp on a point cloud file and print it as JSON",
        "Plan a grasp on a cloud (world frame z up, or a camera's frame with "
        "--frame camera or --camera-pose; metres) and print it as JSON.",
    )
    if "plan" in flags_for:
        _plan_flags(plan)
    add_command(
        commands,
        "planners",
        _planners,
        "list the planners a run can name",
        "The built-in planners and those installed in the entry-point group "
        "graspeval.planners; any package.module:function can be named as well.",
    )


def _plan_flags(plan: argparse.ArgumentParser) -> None:
    from graspgen.config import GraspConfig

    plan.add_argument("file", help="cloud file: .ply, .pcd, .npy, .xyz, .csv or .txt")
    plan.add_argument(
        "--method",
        default="denoun",
        help="planner: denoun, suzuki, an installed plug-in or package.module:function "
        "(default: denoun)",
    )
    plan.add_argument(
        "--frame",
        choices=("world", "camera"),
        default="world",
        help="the cloud's frame: world (z up, the default) or camera (z forward): levelled on "
        "its dominant plane, the grasp reported back in the camera frame",
    )
    plan.add_argument(
        "--camera-pose",
        metavar="X,Y,Z,QW,QX,QY,QZ|FILE",
        default=None,
        help="camera-to-world pose of a camera-frame cloud (or a .npy/.txt 4x4): the cloud is "
        "moved into the world before planning and the grasp reported there",
    )
    plan.add_argument(
        "--all",
        action="store_true",
        help="print every candidate, preferred first, not only the chosen one",
    )
    configargs.add_config_flags(plan, GraspConfig, "planner parameters")
