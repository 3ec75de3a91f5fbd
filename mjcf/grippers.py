"""Grippers on the flange: an EZGripper-like underactuated hand and a parallel jaw.

Both share one interface: a ``palm`` site at the gripper frame origin, the mounting face on the
flange (z = approach, x = closing); a ``tcp`` site ``finger_length`` ahead of it, the centre of
the finger pads where they squeeze; one actuator whose control runs from 0 (open) to 1 (closed,
full force); and a touch sensor on each finger.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

PALM_DEPTH = 0.04  # mounting face to palm face, where the fingers start
FINGER_LENGTH = 0.115  # mounting face to the pad centres
FINGER_FRICTION = (1.0, 0.02, 0.0001)  # rubber pads, with torsional friction (condim 4)
ACTUATOR = "gripper"


@dataclass(frozen=True)
class GripperInfo:
    """What the planner and the trial protocol need to know about a gripper."""

    name: str
    finger_length: float
    max_opening: float
    finger_joints: tuple[str, ...]
    touch_sensors: tuple[str, str] = ("touch_left", "touch_right")
    actuator: str = ACTUATOR
    palm_site: str = "palm"
    tcp_site: str = "tcp"


def _palm(flange: mujoco.MjsBody, finger_length: float) -> mujoco.MjsBody:
    palm = flange.add_body(name="palm_body", pos=[0, 0, 0])
    palm.gravcomp = 1.0
    palm.add_geom(
        name="palm_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.045, 0.03, PALM_DEPTH / 2],
        pos=[0, 0, PALM_DEPTH / 2],
        mass=0.35,
        rgba=[0.15, 0.15, 0.15, 1],
        contype=2,
        conaffinity=1,
        group=1,
    )
    palm.add_site(name="palm", pos=[0, 0, 0], size=[0.004, 0, 0])
    palm.add_site(name="tcp", pos=[0, 0, finger_length], size=[0.006, 0, 0])
    return palm


def _finger_geom(body: mujoco.MjsBody, name: str, mass: float, **shape) -> None:
    """A finger link's collision geom: rubber-pad friction, touches the object and the table."""
    body.add_geom(
        name=name,
        mass=mass,
        friction=list(FINGER_FRICTION),
        condim=4,
        rgba=[0.2, 0.25, 0.3, 1],
        contype=2,
        conaffinity=1,
        group=1,
        **shape,
    )


def _pad_site(body: mujoco.MjsBody, side: str, size: list[float], pos: list[float]) -> None:
    """The volume whose contacts the finger's touch sensor sums."""
    body.add_site(
        name=f"{side}_pad", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, rgba=[1, 0, 0, 0.2]
    )


# EZGripper-like geometry: knuckles ±0.03 m, proximal 0.052 m, distal 0.05 m, links 1 cm thick.
EZ_KNUCKLE = 0.03
EZ_PROXIMAL = 0.052
EZ_DISTAL = 0.05
EZ_RADIUS = 0.009
EZ_PAD_HALF_WIDTH = 0.014
EZ_SPLAY = 0.35  # rad outward at joint zero: 11 cm between the open fingertips
EZ_RANGE = 1.94
EZ_PULLEYS = (0.012, 0.008)  # tendon moment arms at the proximal and distal joints
EZ_SPRINGS = (0.25, 0.45)  # N m/rad opening springs: the proximal link closes first
EZ_TENDON_FORCE = 100.0  # N at full control: 1.2 N m at each proximal joint


def add_ezgripper(spec: mujoco.MjSpec, flange: mujoco.MjsBody) -> GripperInfo:
    """Two two-link fingers, one tendon through all four joints, springs that open them.

    The tendon pulls every joint with the same tension; the stiffer distal springs let the
    proximal link close first, and once it is stopped by the object the distal link wraps.
    The open fingertips reach 3.4 cm past the pad centre, so a top grasp scoops along the table.
    """
    finger_length = FINGER_LENGTH
    palm = _palm(flange, finger_length)
    joints = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        axis = [0.0, -sign, 0.0]  # positive angle turns the finger towards the centre line
        splay = [float(np.cos(EZ_SPLAY / 2)), 0.0, float(sign * np.sin(EZ_SPLAY / 2)), 0.0]
        proximal = palm.add_body(
            name=f"{side}_proximal", pos=[sign * EZ_KNUCKLE, 0, PALM_DEPTH], quat=splay
        )
        distal = proximal.add_body(name=f"{side}_distal", pos=[0, 0, EZ_PROXIMAL])
        for body, link, stiffness in ((proximal, "proximal", EZ_SPRINGS[0]),
                                      (distal, "distal", EZ_SPRINGS[1])):  # fmt: skip
            body.gravcomp = 1.0
            body.add_joint(
                name=f"{side}_{link}_joint",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=axis,
                range=[0.0, EZ_RANGE],
                stiffness=stiffness,
                springref=0.0,
                damping=0.1,
                armature=0.002,
            )
            joints.append(f"{side}_{link}_joint")
        _finger_geom(
            proximal,
            f"{side}_proximal_geom",
            0.03,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, 0, 0, EZ_PROXIMAL],
            size=[EZ_RADIUS, 0, 0],
        )
        # The distal link is a wide flat pad, as on the EZGripper: a face contact holds far
        # better than the single point of a capsule.
        _finger_geom(
            distal,
            f"{side}_distal_geom",
            0.02,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[EZ_RADIUS, EZ_PAD_HALF_WIDTH, EZ_DISTAL / 2],
            pos=[0, 0, EZ_DISTAL / 2],
        )
        _pad_site(
            distal,
            side,
            size=[EZ_RADIUS * 1.6, EZ_PAD_HALF_WIDTH * 1.2, EZ_DISTAL / 2 + EZ_RADIUS],
            pos=[-sign * EZ_RADIUS * 0.5, 0, EZ_DISTAL / 2],
        )
    tendon = spec.add_tendon(name="ez_tendon")
    for joint in joints:
        tendon.wrap_joint(joint, EZ_PULLEYS[0] if "proximal" in joint else EZ_PULLEYS[1])
    spec.add_actuator(
        name=ACTUATOR,
        target="ez_tendon",
        trntype=mujoco.mjtTrn.mjTRN_TENDON,
        dyntype=mujoco.mjtDyn.mjDYN_FILTEREXACT,
        dynprm=[0.25] + [0] * 9,  # the servo takes about a second to close
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        gainprm=[EZ_TENDON_FORCE] + [0] * 9,
        biastype=mujoco.mjtBias.mjBIAS_NONE,
        ctrlrange=[0.0, 1.0],
        ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    _add_touch_sensors(spec)
    return GripperInfo(
        name="ezgripper",
        finger_length=finger_length,
        max_opening=0.11,
        finger_joints=tuple(joints),
    )


PJ_STROKE = 0.055  # each jaw travels 5.5 cm: 11 cm opening
PJ_FORCE = 40.0  # N squeeze limit
PJ_KP = 2000.0


def add_parallel_jaw(spec: mujoco.MjSpec, flange: mujoco.MjsBody) -> GripperInfo:
    """Two box jaws on coupled slides, a force-limited position servo closing them."""
    finger_length = FINGER_LENGTH
    palm = _palm(flange, finger_length)
    joints = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        jaw = palm.add_body(name=f"{side}_jaw", pos=[sign * PJ_STROKE, 0, PALM_DEPTH])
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
        _finger_geom(
            jaw,
            f"{side}_jaw_geom",
            0.05,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.006, 0.012, 0.015],
            pos=[sign * 0.006, 0, finger_length - PALM_DEPTH],
        )
        _pad_site(
            jaw, side, size=[0.009, 0.015, 0.018], pos=[sign * 0.003, 0, finger_length - PALM_DEPTH]
        )
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1="right_slide",
        name2="left_slide",
        data=[0, 1] + [0] * (mujoco.mjNEQDATA - 2),
    )
    # Force = kp (stroke ctrl - q) - kv q': ctrl 0 opens fully, 1 drives the jaws shut.
    spec.add_actuator(
        name=ACTUATOR,
        target="left_slide",
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        gainprm=[PJ_KP * PJ_STROKE] + [0] * 9,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        biasprm=[0.0, -PJ_KP, -40.0] + [0] * 7,
        ctrlrange=[0.0, 1.0],
        ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        forcerange=[-PJ_FORCE, PJ_FORCE],
        forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    _add_touch_sensors(spec)
    return GripperInfo(
        name="parallel",
        finger_length=finger_length,
        max_opening=2 * PJ_STROKE,
        finger_joints=tuple(joints),
    )


def _add_touch_sensors(spec: mujoco.MjSpec) -> None:
    for side in ("left", "right"):
        spec.add_sensor(
            name=f"touch_{side}",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{side}_pad",
        )


GRIPPERS: dict[str, Callable[[mujoco.MjSpec, mujoco.MjsBody], GripperInfo]] = {
    "ezgripper": add_ezgripper,
    "parallel": add_parallel_jaw,
}
