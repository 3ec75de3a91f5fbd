"""A parallel-jaw gripper: two box jaws on coupled slides under a force-limited servo."""

from __future__ import annotations

import mujoco

from mjcf.grippers.info import GripperInfo
from mjcf.grippers.parts import (
    add_closing_actuator,
    add_finger_geom,
    add_pad_site,
    add_palm,
    add_touch_sensors,
)

PJ_PALM_DEPTH = 0.04  # mounting face to palm face, where the jaws slide
PJ_FINGER_LENGTH = 0.115  # mounting face to the jaw pads' centre
PJ_STROKE = 0.055  # each jaw travels 5.5 cm: 11 cm opening
PJ_FORCE = 40.0  # N squeeze limit
PJ_KP = 2000.0


def add_parallel_jaw(spec: mujoco.MjSpec, flange: mujoco.MjsBody) -> GripperInfo:
    """Two box jaws on coupled slides, a force-limited position servo closing them."""
    finger_length = PJ_FINGER_LENGTH
    box = ((0.0, PJ_PALM_DEPTH), (-0.045, 0.045), (-0.03, 0.03))
    sites = {"pad_centre": finger_length, "fingertips": finger_length + 0.015}
    palm = add_palm(flange, box, 0.35, {**sites, "tcp": finger_length})
    joints = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        jaw = palm.add_body(name=f"{side}_jaw", pos=[sign * PJ_STROKE, 0, PJ_PALM_DEPTH])
        jaw.gravcomp = 1.0
        jaw.add_joint(  # zero is open; positive travel moves the jaw towards the centre
            name=f"{side}_slide",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[-sign, 0, 0],
            range=[0.0, PJ_STROKE],
            damping=5.0,
            armature=0.01,
        )
        joints.append(f"{side}_slide")
        add_finger_geom(
            jaw,
            f"{side}_jaw_geom",
            0.05,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.006, 0.012, 0.015],
            pos=[sign * 0.006, 0, finger_length - PJ_PALM_DEPTH],
        )
        add_pad_site(
            jaw,
            side,
            size=[0.009, 0.015, 0.018],
            pos=[sign * 0.003, 0, finger_length - PJ_PALM_DEPTH],
        )
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1="right_slide",
        name2="left_slide",
        data=[0, 1] + [0] * (mujoco.mjNEQDATA - 2),
    )
    # Force = kp (stroke ctrl - q) - kv q': ctrl 0 opens fully, 1 drives the jaws shut.
    add_closing_actuator(
        spec,
        "left_slide",
        mujoco.mjtTrn.mjTRN_JOINT,
        gain=PJ_KP * PJ_STROKE,
        bias=(0.0, -PJ_KP, -40.0),
        force_limit=PJ_FORCE,
    )
    add_touch_sensors(spec)
    return GripperInfo(
        name="parallel",
        finger_length=finger_length,
        max_opening=2 * PJ_STROKE,
        finger_joints=tuple(joints),
        tool_points={"palm": "palm", **{name: name for name in sites}},
        default_tool_point="palm",
    )
