"""Exceptions raised by the planners; each message says what was wrong and what to do."""

from __future__ import annotations


class GraspError(ValueError):
    """Base class: the planner cannot produce a grasp from this input."""


class InvalidCloudError(GraspError):
    """The cloud has the wrong shape or holds no finite points."""


class InsufficientPointsError(GraspError):
    """Too few points remain for the step that needs them."""


class NoPlaneError(GraspError):
    """RANSAC found no dominant plane (no table in view)."""


class NoObjectError(GraspError):
    """Nothing stands above the plane, or the object cluster is too small."""


class ConfigError(GraspError):
    """A planner parameter is out of range (for example a crop box with min > max)."""


class CloudFileError(GraspError):
    """A point-cloud file is missing, unreadable or in an unsupported format."""


class UnknownPlannerError(ConfigError):
    """A planner name resolves to no function of the planner interface (not built in,
    installed or importable, or not callable as ``planner(points, config, reachable)``)."""
