"""The root of the scene builders' errors."""

from __future__ import annotations


class ObjectError(ValueError):
    """A mesh, object name or gripper setting cannot become a scene; the message says why and
    what to do."""
