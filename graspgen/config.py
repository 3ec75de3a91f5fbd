"""Planner parameters as one frozen dataclass; the CLI flags are generated from its fields."""

from __future__ import annotations

import dataclasses
import functools
import numbers
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from graspgen.errors import ConfigError

Vec3 = tuple[float, float, float]
CropBox = tuple[Vec3, Vec3]
AxisRule = Literal["results", "literal"]
AXIS_RULES: tuple[str, ...] = ("results", "literal")


def _help(text: str, *flags: str) -> dict:
    return {"help": text, "flags": flags}


@dataclass(frozen=True)
class GraspConfig:
    """Parameters of the segmentation and of both planners (lengths in metres, world frame z up)."""

    crop: CropBox | None = field(
        default=None,
        metadata=_help(
            "workspace box ((xmin, ymin, zmin), (xmax, ymax, zmax)); points outside are dropped; "
            "None keeps every point"
        ),
    )
    plane_threshold: float = field(
        default=0.01, metadata=_help("RANSAC inlier distance to the dominant plane")
    )
    ransac_iterations: int = field(default=128, metadata=_help("plane hypotheses drawn by RANSAC"))
    min_plane_fraction: float = field(
        default=0.05,
        metadata=_help("smallest share of the cloud the dominant plane must hold to count as one"),
    )
    cluster_tolerance: float = field(
        default=0.02,
        metadata=_help(
            "voxel size of the Euclidean clustering that keeps the largest object cluster"
        ),
    )
    min_object_points: int = field(
        default=30, metadata=_help("fewest points the object cluster may have")
    )
    voxel_size: float | None = field(
        default=None,
        metadata=_help("voxel downsampling of the cropped cloud before planning; None keeps all"),
    )
    centroid_correction: bool = field(
        default=True,
        metadata=_help(
            "denoun only: put the centroid's height midway between the plane and the object's top "
            "instead of the plain mean of the visible points"
        ),
    )
    top_percentile: float = field(
        default=99.0,
        metadata=_help("percentile of point heights above the plane taken as the object's top"),
    )
    finger_length: float = field(
        default=0.115,
        metadata=_help("palm-to-fingertip-centre distance: grasp = centroid + finger_length * u"),
    )
    pregrasp_distance: float = field(
        default=0.25,
        metadata=_help("h: pregrasp = centroid + h * u; must exceed finger_length", "--h"),
    )
    max_opening: float = field(
        default=0.11, metadata=_help("widest object the open gripper fits around")
    )
    min_fingertip_height: float = field(
        default=0.008,
        metadata=_help(
            "lowest fingertip-centre height above the plane that keeps the fingers off it"
        ),
    )
    axis_rule: AxisRule = field(
        default="results",
        metadata=_help(
            "'results': upright -> side grasp, lying -> top grasp (the reading matching the "
            "paper's results); 'literal': its last paragraph read literally (upright -> top)"
        ),
    )
    upright_angle_deg: float = field(
        default=30.0,
        metadata=_help("principal axis within this angle of vertical -> the object stands upright"),
    )
    upright_ratio: float = field(
        default=1.0,
        metadata=_help(
            "height above the plane over largest horizontal extent above this -> upright"
        ),
    )
    round_ratio: float = field(
        default=0.7,
        metadata=_help(
            "minor/major horizontal eigenvalue ratio above which a cross-section counts as round; "
            "a round object is approached radially from the robot"
        ),
    )
    robot_position: Vec3 = field(
        default=(0.0, 0.0, 0.0),
        metadata=_help("robot base in the cloud's frame: side grasps approach from its side"),
    )
    seed: int = field(default=0, metadata=_help("seed of RANSAC's random draws"))

    def __post_init__(self) -> None:
        for name, kind in _scalar_fields().items():
            value = getattr(self, name)
            if value is not None or not kind.optional:
                object.__setattr__(self, name, kind.checked(name, value))
        if self.crop is not None:
            lo, hi = _as_crop(self.crop)
            if np.any(lo > hi):
                raise ConfigError(
                    f"crop box min {lo.tolist()} exceeds max {hi.tolist()} on some axis; "
                    "give ((xmin, ymin, zmin), (xmax, ymax, zmax))"
                )
            object.__setattr__(self, "crop", (tuple(lo.tolist()), tuple(hi.tolist())))
        positive = {
            "plane_threshold": self.plane_threshold,
            "cluster_tolerance": self.cluster_tolerance,
            "finger_length": self.finger_length,
            "max_opening": self.max_opening,
            "ransac_iterations": self.ransac_iterations,
            "min_object_points": self.min_object_points,
            "upright_ratio": self.upright_ratio,
        }
        for name, value in positive.items():
            if not value > 0:
                raise ConfigError(f"{name} must be positive, got {value}")
        if self.voxel_size is not None and not self.voxel_size > 0:
            raise ConfigError(f"voxel_size must be positive or None, got {self.voxel_size}")
        if self.pregrasp_distance < self.finger_length:
            raise ConfigError(
                f"pregrasp_distance ({self.pregrasp_distance}) must be at least finger_length "
                f"({self.finger_length}): the pregrasp lies behind the grasp along the approach"
            )
        if self.axis_rule not in AXIS_RULES:
            raise ConfigError(f"axis_rule must be one of {AXIS_RULES}, got {self.axis_rule!r}")
        if not 0.0 < self.min_plane_fraction < 1.0:
            raise ConfigError(
                f"min_plane_fraction must be in (0, 1), got {self.min_plane_fraction}"
            )
        if not 0.0 <= self.round_ratio <= 1.0:
            raise ConfigError(f"round_ratio must be in [0, 1], got {self.round_ratio}")
        if not 0.0 < self.upright_angle_deg < 90.0:
            raise ConfigError(f"upright_angle_deg must be in (0, 90), got {self.upright_angle_deg}")
        if not 0.0 < self.top_percentile <= 100.0:
            raise ConfigError(f"top_percentile must be in (0, 100], got {self.top_percentile}")
        try:
            robot = np.asarray(self.robot_position, dtype=float)
        except (TypeError, ValueError):
            robot = np.array([np.nan])
        if robot.shape != (3,) or not np.all(np.isfinite(robot)):
            raise ConfigError(f"robot_position needs 3 finite values, got {self.robot_position}")
        object.__setattr__(self, "robot_position", tuple(robot.tolist()))
        if self.seed < 0:
            raise ConfigError(f"seed must be 0 or more, got {self.seed}")

    def replace(self, **changes: Any) -> GraspConfig:
        """Returns a copy with the given fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def _as_crop(crop: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        lo, hi = (np.asarray(corner, dtype=float).reshape(3) for corner in crop)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"crop must be ((xmin, ymin, zmin), (xmax, ymax, zmax)) or None, got {crop!r}"
        ) from exc
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ConfigError(f"crop bounds must be finite, got {crop!r}")
    return lo, hi


@dataclass(frozen=True)
class _Scalar:
    """What a scalar field holds: its type, and whether ``None`` is one of its values."""

    kind: type
    optional: bool

    def checked(self, name: str, value: Any) -> Any:
        """``value`` as the field's type (a NumPy number, an int for a float are taken)."""
        if self.kind is bool:
            if isinstance(value, bool | np.bool_):
                return bool(value)
        elif not isinstance(value, bool | np.bool_):
            if self.kind is int and isinstance(value, numbers.Integral):
                return int(value)
            if self.kind is float and isinstance(value, numbers.Real):
                if np.isfinite(value):
                    return float(value)
                raise ConfigError(f"{name} must be a finite number, got {value}")
        words = {bool: "true or false", int: "an integer", float: "a number"}[self.kind]
        raise ConfigError(f"{name} must be {words}{' or None' * self.optional}, got {value!r}")


_UNIONS = (typing.Union, types.UnionType)


@functools.cache
def _scalar_fields() -> dict[str, _Scalar]:
    """The fields typed bool, int or float (or one of them or None)."""
    hints = typing.get_type_hints(GraspConfig)
    scalars = {}
    for name, hint in hints.items():
        args = set(typing.get_args(hint)) if typing.get_origin(hint) in _UNIONS else set()
        kinds = (args - {type(None)}) if args else {hint}
        if len(kinds) == 1 and (kind := kinds.pop()) in (bool, int, float):
            scalars[name] = _Scalar(kind, optional=type(None) in args)
    return scalars
