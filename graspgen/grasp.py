"""The Grasp result and the gripper-frame conventions shared by every planner."""

from __future__ import annotations

import dataclasses
import numbers
import typing
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

GraspKind = Literal["top", "side", "other"]
GRASP_KINDS: tuple[str, ...] = typing.get_args(GraspKind)


@dataclass(frozen=True)
class Grasp:
    """A grasp in the world frame.

    The gripper frame has z = approach (palm towards fingertips), x = closing direction and
    y = z × x; ``rotation`` holds these axes as columns. ``position`` is the palm (tool) point at
    the grasp, so the fingertip centre is ``position + finger_length * approach``.

    Attributes:
        kind: "top" (approach against the plane normal), "side" (approach along the plane) or
            "other" (any other frame, from a plug-in planner).
        method: the planner that made it.
        position: palm position at the grasp.
        pregrasp: palm position before the straight approach.
        rotation: (3, 3) gripper orientation, columns x (closing), y, z (approach).
        centroid: the object centre the fingertips close around.
        width: object extent along the closing axis.
        finger_length: palm-to-fingertip-centre distance used.
        upright: whether the object was judged to stand upright.
        issues: reasons the grasp may fail (too wide, fingertips in the table, unreachable);
            empty when none was found.
    """

    kind: GraspKind
    method: str
    position: np.ndarray
    pregrasp: np.ndarray
    rotation: np.ndarray
    centroid: np.ndarray
    width: float
    finger_length: float
    upright: bool
    issues: tuple[str, ...] = ()

    @property
    def approach(self) -> np.ndarray:
        """Unit approach direction (gripper z)."""
        return self.rotation[:, 2]

    @property
    def closing(self) -> np.ndarray:
        """Unit closing direction (gripper x)."""
        return self.rotation[:, 0]

    @property
    def fingertip(self) -> np.ndarray:
        """Fingertip centre at the grasp."""
        return self.position + self.finger_length * self.approach

    @property
    def euler(self) -> tuple[float, float, float]:
        """(θx, θy, θz) in radians, extrinsic x-y-z: rotation = Rz(θz) Ry(θy) Rx(θx)."""
        return rotation_to_euler(self.rotation)

    @property
    def feasible(self) -> bool:
        """True when no issue was found."""
        return not self.issues

    def checked(self) -> Grasp:
        """This grasp with its points and rotation as float arrays (a plug-in may give lists),
        refused where no gripper can take it: a kind other than top, side or other; a point that
        is not three finite numbers; a ``rotation`` that is not a rotation (orthonormal to 1e-5,
        right-handed); a width or finger length that is not a finite number, 0 or more.

        Raises:
            ValueError: naming the field at fault.
        """
        if self.kind not in GRASP_KINDS:
            raise ValueError(f"kind must be one of {', '.join(GRASP_KINDS)}, got {self.kind!r}")
        points = {}
        for name in ("position", "pregrasp", "centroid"):
            points[name] = np.asarray(getattr(self, name), dtype=float)
            if points[name].shape != (3,) or not np.isfinite(points[name]).all():
                raise ValueError(f"{name} must be 3 finite numbers, got {points[name].tolist()}")
        rotation = np.asarray(self.rotation, dtype=float)
        if rotation.shape != (3, 3) or not np.isfinite(rotation).all():
            raise ValueError(f"rotation must be a finite 3 x 3 matrix, got shape {rotation.shape}")
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-5):
            raise ValueError("rotation is not orthonormal (its columns are the gripper's axes)")
        if np.linalg.det(rotation) < 0:
            raise ValueError("rotation is a reflection (det -1), not a rotation")
        for name in ("width", "finger_length"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not 0 <= value < np.inf:
                raise ValueError(f"{name} must be a finite number, 0 or more, got {value}")
        return dataclasses.replace(self, rotation=rotation, **points)

    def with_issues(self, *issues: str) -> Grasp:
        """Returns a copy with ``issues`` appended."""
        return dataclasses.replace(self, issues=self.issues + tuple(issues))

    def transformed(self, transform: np.ndarray) -> Grasp:
        """This grasp in another frame; ``transform`` (4x4) takes this frame's points there."""
        rotation, shift = np.asarray(transform)[:3, :3], np.asarray(transform)[:3, 3]
        return dataclasses.replace(
            self,
            position=rotation @ self.position + shift,
            pregrasp=rotation @ self.pregrasp + shift,
            centroid=rotation @ self.centroid + shift,
            rotation=rotation @ self.rotation,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description, angles in radians and degrees."""
        return {
            "kind": self.kind,
            "method": self.method,
            "position": self.position.tolist(),
            "pregrasp": self.pregrasp.tolist(),
            "fingertip": self.fingertip.tolist(),
            "centroid": self.centroid.tolist(),
            "approach": self.approach.tolist(),
            "closing": self.closing.tolist(),
            "rotation": self.rotation.tolist(),
            "euler_rad": list(self.euler),
            "euler_deg": np.degrees(self.euler).tolist(),
            "width": self.width,
            "upright": self.upright,
            "feasible": self.feasible,
            "issues": list(self.issues),
        }


def gripper_frame(approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    """Orthonormal rotation with z = approach and x = closing made perpendicular to it."""
    z = approach / np.linalg.norm(approach)
    x = closing - (closing @ z) * z
    norm = np.linalg.norm(x)
    if norm < 1e-9:
        raise ValueError("closing direction is parallel to the approach")
    x /= norm
    return np.stack([x, np.cross(z, x), z], axis=1)


def rotation_to_euler(rotation: np.ndarray) -> tuple[float, float, float]:
    """Extrinsic x-y-z angles (θx, θy, θz) of a rotation matrix, R = Rz Ry Rx."""
    r = np.asarray(rotation)
    cos_y = np.hypot(r[0, 0], r[1, 0])
    theta_y = np.arctan2(-r[2, 0], cos_y)
    if cos_y > 1e-9:
        theta_x = np.arctan2(r[2, 1], r[2, 2])
        theta_z = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: only θx ± θz is defined, put it all in θz
        theta_x = 0.0
        theta_z = np.arctan2(-r[0, 1], r[1, 1])
    return float(theta_x), float(theta_y), float(theta_z)


def euler_to_rotation(theta_x: float, theta_y: float, theta_z: float) -> np.ndarray:
    """Inverse of ``rotation_to_euler``."""
    cx, sx, cy, sy, cz, sz = (
        np.cos(theta_x),
        np.sin(theta_x),
        np.cos(theta_y),
        np.sin(theta_y),
        np.cos(theta_z),
        np.sin(theta_z),
    )
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx
