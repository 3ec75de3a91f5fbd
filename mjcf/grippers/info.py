"""What the planner and the trial protocol know of a gripper, whichever it is."""

from __future__ import annotations

from dataclasses import dataclass, field

from mjcf.objects import ObjectError

ACTUATOR = "gripper"
FINGER_SIDES = ("left", "right")
TOUCH_SENSORS: tuple[str, ...] = tuple(f"touch_{side}" for side in FINGER_SIDES)
"""One touch sensor per finger, in ``FINGER_SIDES``' order."""


@dataclass(frozen=True)
class GripperInfo:
    """What the planner and the trial protocol need to know about a gripper.

    Attributes:
        finger_length: h of the grasp: the tool point is placed at centroid + h * u.
        max_opening: the widest object the open gripper fits around (m).
        tool_points: reading name -> site placed at the grasp position (see ``eval.trial.tool``).
        default_tool_point: the reading used unless a run names another.
        hold_force: the control kept once the gripper has closed, as a share of the closing
            control (the EZGripper's servo holds at a reduced torque; the parallel jaw's
            control is its jaws' position target, held at 1).
    """

    name: str
    finger_length: float
    max_opening: float
    finger_joints: tuple[str, ...]
    tool_points: dict[str, str] = field(default_factory=dict)
    default_tool_point: str = "palm"
    hold_force: float = 1.0
    touch_sensors: tuple[str, ...] = TOUCH_SENSORS
    actuator: str = ACTUATOR
    palm_site: str = "palm"
    tcp_site: str = "tcp"

    def tool_site(self, reading: str) -> str:
        """The site of tool-point ``reading`` ("default": the gripper's own).

        Raises:
            ObjectError: naming the readings this gripper has.
        """
        reading = self.default_tool_point if reading == "default" else reading
        if reading not in self.tool_points:
            raise ObjectError(
                f"the {self.name} gripper has no tool point {reading!r}; it has "
                f"{', '.join(['default', *self.tool_points])}"
            )
        return self.tool_points[reading]
