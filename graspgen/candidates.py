"""Top and side grasp candidates around a centroid, with the checks that can rule them out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspgen.config import GraspConfig
from graspgen.estimate import ObjectEstimate, robust_extent
from graspgen.grasp import Grasp, gripper_frame


@dataclass(frozen=True)
class Target:
    """What a candidate is built around: the object, its chosen centroid, and the planner."""

    estimate: ObjectEstimate
    object_points: np.ndarray
    centroid: np.ndarray
    upright: bool
    method: str
    config: GraspConfig


def top_grasp(target: Target) -> Grasp:
    """Straight down onto the centroid; the fingers close across the horizontal major axis."""
    closing = _canonical_yaw(target.estimate.horizontal_axes[:, 1])
    return _candidate(target, "top", -target.estimate.plane.normal, closing)


def side_grasp(target: Target) -> Grasp:
    """Horizontal approach from the robot's side; the fingers close horizontally.

    The approach follows the object's second principal axis: for a standing object that is the
    major horizontal axis (``axis_rule="results"``), for the literal reading the horizontal part of
    u2. A round cross-section has no such axis; it is approached radially from the robot instead.
    """
    estimate, config = target.estimate, target.config
    normal = estimate.plane.normal
    towards_object = target.centroid - np.asarray(config.robot_position, dtype=float)
    towards_object -= (towards_object @ normal) * normal
    if config.axis_rule == "results":
        axis = estimate.horizontal_axes[:, 0]
    else:
        axis = estimate.axes[:, 1] - (estimate.axes[:, 1] @ normal) * normal
    radial = estimate.is_round(config.round_ratio) or np.linalg.norm(axis) < 1e-6
    if radial and np.linalg.norm(towards_object) > 1e-6:
        approach = towards_object / np.linalg.norm(towards_object)
    else:
        approach = axis / np.linalg.norm(axis)
        if approach @ towards_object < 0:
            approach = -approach
    return _candidate(target, "side", approach, np.cross(approach, normal))


def _candidate(target: Target, kind: str, approach: np.ndarray, closing: np.ndarray) -> Grasp:
    config, centroid = target.config, target.centroid
    rotation = gripper_frame(approach, closing)
    width = float(robust_extent(target.object_points @ rotation[:, 0]))
    issues = []
    if width > config.max_opening:
        issues.append(
            f"object is {width:.3f} m across the closing axis; the gripper opens "
            f"{config.max_opening} m"
        )
    tip_height = float(target.estimate.plane.signed_distance(centroid[None])[0])
    if tip_height < config.min_fingertip_height:
        issues.append(
            f"fingertips would be {tip_height * 1e3:.2f} mm above the plane, under "
            f"min_fingertip_height {config.min_fingertip_height * 1e3:g} mm"
        )
    return Grasp(
        kind=kind,  # type: ignore[arg-type]
        method=target.method,
        position=centroid - config.finger_length * rotation[:, 2],
        pregrasp=centroid - config.pregrasp_distance * rotation[:, 2],
        rotation=rotation,
        centroid=centroid.copy(),
        width=width,
        finger_length=config.finger_length,
        upright=target.upright,
        issues=tuple(issues),
    )


def _canonical_yaw(direction: np.ndarray) -> np.ndarray:
    """Picks the sign of a closing axis so that its yaw lies in (-90°, 90°].

    A two-finger grasp is symmetric under x -> -x; a fixed choice keeps results reproducible and
    the wrist turn small.
    """
    if direction[0] < -1e-9 or (abs(direction[0]) <= 1e-9 and direction[1] < 0):
        return -direction
    return direction
