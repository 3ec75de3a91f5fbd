"""The tool point: which frame of the gripper a grasp places at ``centroid + h * u``.

The paper gives the grasp position as ``Xc + h * u_i`` and says that for the grasp "h is
equivalent to the length of the manipulator's fingers so that when closing it squeezes the
surface of the object around its centroid". It does not name the frame placed there. Read on
the lab's own EZGripper Gen2 description (``mjcf.grippers``):

- The lab drove the arm through MoveIt, whose end-effector link for this gripper is
  ``eg_manipulator``, 0.083 m ahead of the palm link, 1 cm past the knuckles. A frame there put
  one finger length (the driver's 10.47 cm) from the centroid leaves the straight fingers'
  tips 6 mm short of it: closing, they squeeze the object around its centroid. The words and the
  hardware agree, so ``eg_manipulator`` is the default.
- ``palm`` (the palm link, the gripper's mounting face) at that distance puts the palm's front
  1.8 cm from the centroid and the fingertips 7.7 cm past it: the palm meets a round object
  before the fingers close.
- ``pad_centre`` and ``fingertips`` (the distal pads' centre and the tips, fingers straight) at
  that distance leave the tips 7.6 and 10.5 cm short of the centroid.

The readings stay a run field, so ``graspeval sweep --grid tool_point=eg_manipulator,palm``
settles them in simulation, as ``axis_rule`` does for the paper's other ambiguity.
"""

from __future__ import annotations

from eval.config import RunConfig
from mjcf.grippers import GripperInfo


def tool_site(config: RunConfig, gripper: GripperInfo) -> str:
    """The site the arm's IK places at the grasp position in this run.

    Raises:
        ObjectError: the gripper has no such tool point (the message lists those it has).
    """
    return gripper.tool_site(config.tool_point)


def hold_force(config: RunConfig, gripper: GripperInfo) -> float:
    """The share of the closing torque kept once the gripper has closed (run field or the
    gripper's own)."""
    return gripper.hold_force if config.hold_force is None else config.hold_force
