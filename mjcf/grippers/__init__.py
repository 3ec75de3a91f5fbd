"""Grippers on the flange: the EZGripper Gen2 of the paper's lab and a parallel jaw.

Both share one interface: a ``palm`` site on the mounting face (z = approach, x = closing), the
named tool-point sites a grasp may be placed with (``GripperInfo.tool_points``), a ``tcp`` site
at the centre of the finger pads where the protocol checks that the object is held, one actuator
whose control is the share of the closing torque (0 open, 1 the full closing effort), and a
touch sensor on each finger.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco

from mjcf.grippers.ezgripper import add_ezgripper
from mjcf.grippers.info import ACTUATOR, GripperInfo
from mjcf.grippers.parallel_jaw import add_parallel_jaw
from mjcf.objects import ObjectError

__all__ = [
    "ACTUATOR",
    "GRIPPERS",
    "GripperInfo",
    "add_ezgripper",
    "add_parallel_jaw",
    "gripper_info",
]

GRIPPERS: dict[str, Callable[[mujoco.MjSpec, mujoco.MjsBody], GripperInfo]] = {
    "ezgripper": add_ezgripper,
    "parallel": add_parallel_jaw,
}


def gripper_info(name: str) -> GripperInfo:
    """The description of gripper ``name``, without compiling a scene (built on a bare spec).

    Raises:
        ObjectError: an unknown gripper name (the message lists the grippers).
    """
    if name not in GRIPPERS:
        raise ObjectError(f"unknown gripper {name!r}; choose one of {sorted(GRIPPERS)}")
    spec = mujoco.MjSpec()
    return GRIPPERS[name](spec, spec.worldbody.add_body(name="flange"))
