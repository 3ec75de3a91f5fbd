"""A result row's columns: one row per (trial, method), in trial then method order."""

from __future__ import annotations

import graspgen
from eval.trial.sampling import TrialSpec


def trial_row(trial: TrialSpec, method: str) -> dict:
    """The columns a row has before planning: the trial's sampled values, no outcome yet."""
    return {
        "trial": trial.trial,
        "object": trial.object,
        "pose": trial.pose,
        "pose_slot": trial.pose_slot,
        "rep": trial.rep,
        "method": method,
        "grasp_kind": None,
        "outcome": None,
        "seed": trial.seed,
        "x": trial.xy[0],
        "y": trial.xy[1],
        "yaw": trial.yaw,
        "mass_scale": trial.mass_scale,
        "friction_scale": trial.friction_scale,
        "hold_shift": trial.hold_shift,
        "softness_scale": trial.softness_scale,
        **{f"camera_d{axis}": v for axis, v in zip("xyz", trial.camera_offset, strict=True)},
        **{f"camera_r{axis}": v for axis, v in zip("xyz", trial.camera_tilt, strict=True)},
        "detail": "",
        "planner_error": False,
    }


def grasp_columns(grasp: graspgen.Grasp) -> dict:
    """The columns the planned grasp fills (pose, Euler angles, width, the planner's issues)."""
    euler = grasp.euler
    return {
        "grasp_kind": grasp.kind,
        "upright": grasp.upright,
        "grasp_x": float(grasp.position[0]),
        "grasp_y": float(grasp.position[1]),
        "grasp_z": float(grasp.position[2]),
        "theta_x": euler[0],
        "theta_y": euler[1],
        "theta_z": euler[2],
        "width": grasp.width,
        "issues": "; ".join(grasp.issues),
    }
