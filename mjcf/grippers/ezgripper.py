"""The EZGripper Gen2 of the paper's lab: two two-link fingers, one tendon, one servo.

It is measured against its lab's own description (ARQ-CRISP/EZGripper, commit c93bd03,
``ezgripper_driver/urdf/ezgripper_dual_gen2_articulated.urdf.xacro`` and the Gen2 meshes
``SAKE_{Palm_Dual,Finger_L1,Finger_L2}_Gen2.stl``, BSD) and its driver
(``ezgripper_driver/src/ezgripper_libs/ezgripper.py``, commit 43d4dd8) over the maker's library
(SAKErobotics/libezgripper, ``libezgripper/ezgripper_base.py``). Our frame is the URDF's palm
link with its axes renamed: our z (approach) is the link's x, our x (closing) its y, our y its z.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjcf.grippers.info import GripperInfo
from mjcf.grippers.parts import (
    add_closing_actuator,
    add_link_box,
    add_pad_site,
    add_palm,
    add_touch_sensors,
)

# --- EZGripper Gen2 geometry (URDF joints and mesh bounds, metres) ---
EZ_KNUCKLE_DEPTH = 0.072569  # palm link -> knuckle joints along the approach (URDF)
EZ_KNUCKLE = 0.03  # knuckles at +-0.03 m across the closing axis (URDF)
EZ_L1 = 0.052  # knuckle -> L1/L2 joint (URDF)
EZ_RANGE = 1.94  # rad, knuckle joints 0 (fingers flat open, sideways) .. 1.94 (URDF, driver)
EZ_MANIPULATOR = 0.083  # MoveIt end-effector link eg_manipulator (URDF; 0.10 m in 2019-03)
# Collision boxes fitted to the meshes' bounds in the link frames: x along the link, y the joint
# axis (3 cm wide), z its thickness (+z the back of the finger, -z the inner, gripping face).
EZ_PALM_BOX = ((0.0, 0.0865), (-0.0408, 0.0408), (-0.0503, 0.0248))  # approach, closing, y
EZ_L1_BOX = ((-0.0092, 0.061), (-0.015, 0.015), (-0.0117, 0.0108))
EZ_L2_BASE_BOX = ((-0.012, 0.023), (-0.015, 0.015), (-0.0113, 0.0108))
# L2 tapers towards its tip: the inner face rises from z -0.0053 at x 0.023 to +0.0083 at the
# tip (x 0.0574); the tip box takes the taper's mean inner face.
EZ_L2_TIP_BOX = ((0.023, 0.0574), (-0.015, 0.015), (0.0015, 0.0108))
EZ_L2_LENGTH = 0.0574  # L2 joint -> fingertip (mesh)
EZ_MASSES = (0.3, 0.025, 0.025)  # kg: palm, L1, L2 (URDF inertials)
# The driver's aperture model, aperture(q) = offset + length * cos(q) in cm, 14.25 cm at q = 0
# and 0 at 1.94: its finger length is 14.25 / (1 - cos 1.94) = 10.47 cm, the h of the grasp.
EZ_APERTURE = 0.1425
EZ_FINGER_LENGTH = EZ_APERTURE / (1.0 - float(np.cos(EZ_RANGE)))

# --- EZGripper Gen2 drive: one Dynamixel MX-64 winding one tendon through both fingers ---
MX64_STALL_TORQUE = 6.0  # N m at 12 V (ROBOTIS MX-64 e-manual)
MX64_NO_LOAD_SPEED = 63 * 2 * np.pi / 60  # rad/s at 12 V (ROBOTIS MX-64 e-manual)
# libezgripper: TORQUE_MAX = 800 of the servo's 1023 torque-limit units is 100 % effort; its
# GRIP_MAX = 2500 encoder ticks (4096 a turn) span the joints' 0 .. 1.94 rad (the lab's driver).
EZ_EFFORT_SHARE = 800 / 1023
EZ_SERVO_PER_JOINT = (2500 / 4096 * 2 * np.pi) / EZ_RANGE
# Virtual work with both knuckles turning together: tau_servo * ratio * dq = 2 * tau_knuckle * dq.
EZ_STALL_AT_KNUCKLE = MX64_STALL_TORQUE * EZ_SERVO_PER_JOINT / 2  # 5.9 N m
EZ_KNUCKLE_TORQUE = EZ_STALL_AT_KNUCKLE * EZ_EFFORT_SHARE  # 4.6 N m at 100 % effort
# The motor's torque falls linearly to zero at its no-load speed (back-EMF): as a damping on
# the tendon, stall torque over the tendon's no-load rate (both knuckles at 3.3 rad/s). It keeps
# the tendon's tension low while the fingers move freely and lets it rise once they are stopped.
EZ_BACK_EMF = EZ_STALL_AT_KNUCKLE / (2 * MX64_NO_LOAD_SPEED / EZ_SERVO_PER_JOINT)
# The maker's library holds at TORQUE_HOLD = 13 % of TORQUE_MAX once the closing move stops; the
# lab's driver sets 0, relying on the servo's gearbox, whose friction is not modelled here.
EZ_HOLD_FORCE = 0.13
# The L1/L2 joint is fixed in the lab's URDF (a MoveIt model); the hardware is underactuated,
# the tendon crossing it too. Neither its pulley, its springs nor the joints' friction is
# published: the pulley ratio, the springs and the distal spring's preload (0.3 N m, under the
# distal's share of the holding torque) are model choices that keep the distal link straight
# while the fingers swing freely and let it wrap once the tendon's tension rises on contact.
EZ_DISTAL_PULLEY_RATIO = 2.0 / 3.0
EZ_SPRINGS = ((0.25, 0.0), (0.45, -2.0 / 3.0))  # (N m/rad, spring reference rad)
EZ_JOINT_DAMPING = 0.05  # N m s/rad


# Link frames at joint zero: x along the link (outward, sideways), y the hinge axis, z the back
# of the finger (towards the palm). Left is the URDF's finger 1 (+closing side).
_EZ_LINK_QUAT = {"left": [0.0, 1.0, 0.0, 0.0], "right": [0.0, 0.0, 1.0, 0.0]}


def add_ezgripper(spec: mujoco.MjSpec, flange: mujoco.MjsBody) -> GripperInfo:
    """The EZGripper Gen2: two two-link fingers on the lab's kinematics, one tendon, one servo.

    At joint zero the fingers lie flat open, sideways; closing turns them through 1.94 rad
    towards and past the approach axis. The tendon pulls every joint; the preloaded distal
    springs let the proximal link close first, and once the grip tightens the distal link wraps.
    """
    pad_centre = EZ_KNUCKLE_DEPTH + EZ_L1 + EZ_L2_LENGTH / 2
    fingertips = EZ_KNUCKLE_DEPTH + EZ_L1 + EZ_L2_LENGTH
    sites = {"eg_manipulator": EZ_MANIPULATOR, "pad_centre": pad_centre, "fingertips": fingertips}
    palm = add_palm(flange, EZ_PALM_BOX, EZ_MASSES[0], {**sites, "tcp": pad_centre})
    joints = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        proximal = palm.add_body(
            name=f"{side}_proximal",
            pos=[sign * EZ_KNUCKLE, 0, EZ_KNUCKLE_DEPTH],
            quat=_EZ_LINK_QUAT[side],
        )
        distal = proximal.add_body(name=f"{side}_distal", pos=[EZ_L1, 0, 0])
        for body, link, (stiffness, reference), limit in (
            (proximal, "proximal", EZ_SPRINGS[0], EZ_RANGE),
            (distal, "distal", EZ_SPRINGS[1], np.pi / 2),
        ):
            body.gravcomp = 1.0
            body.add_joint(
                name=f"{side}_{link}_joint",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0.0, 1.0, 0.0],
                range=[0.0, limit],
                stiffness=stiffness,
                springref=reference,
                damping=EZ_JOINT_DAMPING,
                armature=0.002,
            )
            joints.append(f"{side}_{link}_joint")
        add_link_box(proximal, f"{side}_proximal_geom", EZ_MASSES[1], EZ_L1_BOX)
        base, tip = (float(np.prod(np.diff(b, axis=1))) for b in (EZ_L2_BASE_BOX, EZ_L2_TIP_BOX))
        add_link_box(
            distal, f"{side}_distal_geom", EZ_MASSES[2] * base / (base + tip), EZ_L2_BASE_BOX
        )
        add_link_box(
            distal, f"{side}_distal_tip_geom", EZ_MASSES[2] * tip / (base + tip), EZ_L2_TIP_BOX
        )
        add_pad_site(
            distal,
            side,
            size=[EZ_L2_LENGTH / 2 + 0.006, 0.018, 0.012],
            pos=[EZ_L2_LENGTH / 2, 0, -0.008],
        )
    # The fingers swing in one plane and meet when closed on nothing: they collide, link by link.
    for left in ("proximal", "distal", "distal_tip"):
        for right in ("proximal", "distal", "distal_tip"):
            spec.add_pair(geomname1=f"left_{left}_geom", geomname2=f"right_{right}_geom")
    tendon = spec.add_tendon(name="ez_tendon")
    for joint in joints:
        tendon.wrap_joint(joint, EZ_DISTAL_PULLEY_RATIO if "distal" in joint else 1.0)
    add_closing_actuator(
        spec,
        "ez_tendon",
        mujoco.mjtTrn.mjTRN_TENDON,
        gain=EZ_KNUCKLE_TORQUE,  # N m at each knuckle per unit of control
        bias=(0.0, 0.0, -EZ_BACK_EMF),
        force_limit=EZ_KNUCKLE_TORQUE,
        dyntype=mujoco.mjtDyn.mjDYN_FILTEREXACT,
        dynprm=[0.05] + [0] * 9,  # the servo's current loop: torque follows within ~50 ms
    )
    add_touch_sensors(spec)
    return GripperInfo(
        name="ezgripper",
        finger_length=EZ_FINGER_LENGTH,
        max_opening=EZ_APERTURE,
        finger_joints=tuple(joints),
        tool_points={"palm": "palm", **{name: name for name in sites}},
        default_tool_point="eg_manipulator",
        hold_force=EZ_HOLD_FORCE,
    )
