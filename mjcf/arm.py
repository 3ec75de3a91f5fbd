"""UR5 arm from its public DH parameters: capsule links, gravity-compensated position servos."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

# Standard DH parameters of the UR5 (Universal Robots' published values).
DH_D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
DH_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
DH_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
LINK_MASSES = (3.7, 8.393, 2.275, 1.219, 1.219, 0.1879)
JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
TORQUE_LIMITS = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
JOINT_SPEED = np.pi  # rad/s, every joint
# Tool pointing down 0.6 m up, beside the robot and away from the table: no part of the arm is
# inside the camera's crop box or hides the table, so the depth view is taken from here.
HOME = (np.pi / 2, -1.6, 0.6, 1.0 - np.pi / 2, -np.pi / 2, 0.0)

_KP = (2500.0, 2500.0, 2000.0, 500.0, 500.0, 300.0)
_KV = (150.0, 150.0, 100.0, 20.0, 20.0, 10.0)
_ARMATURE = (0.2, 0.2, 0.1, 0.05, 0.05, 0.05)
_LINK_RADIUS = (0.06, 0.055, 0.045, 0.04, 0.04, 0.035)


@dataclass(frozen=True)
class ArmNames:
    """Names the trial code looks up in the compiled model."""

    joints: tuple[str, ...] = JOINT_NAMES
    actuators: tuple[str, ...] = tuple(f"{n}_servo" for n in JOINT_NAMES)
    flange: str = "flange"


def _dh_quat(alpha: float) -> list[float]:
    return [float(np.cos(alpha / 2)), float(np.sin(alpha / 2)), 0.0, 0.0]


def add_ur5(spec: mujoco.MjSpec, base_pos: tuple[float, float, float]) -> mujoco.MjsBody:
    """Adds the UR5 at ``base_pos`` (world) and returns its flange body (DH frame 6).

    Body k carries joint k about its local z (DH frame k-1); its child sits at (a_k, 0, d_k)
    rotated by Rx(alpha_k), exactly the DH product Rz(θ) Tz(d) Tx(a) Rx(α).
    """
    # Turned half a turn about z so that the DH zero pose stretches the arm along +x (the table).
    base = spec.worldbody.add_body(name="ur5_base", pos=list(base_pos), quat=[0, 0, 0, 1])
    base.add_geom(
        name="ur5_base_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.075, 0.04, 0],
        pos=[0, 0, 0.04],
        rgba=[0.3, 0.3, 0.35, 1],
        contype=0,
        conaffinity=0,
        group=1,
    )
    body = base
    for k in range(6):
        offset = {}
        if k:
            offset = {"pos": [DH_A[k - 1], 0.0, DH_D[k - 1]], "quat": _dh_quat(DH_ALPHA[k - 1])}
        body = body.add_body(name=f"link_{k + 1}", **offset)
        body.gravcomp = 1.0
        body.add_joint(
            name=JOINT_NAMES[k],
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=[-2 * np.pi, 2 * np.pi],
            armature=_ARMATURE[k],
            damping=1.0,
            actfrcrange=[-TORQUE_LIMITS[k], TORQUE_LIMITS[k]],
            actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            actgravcomp=True,
        )
        _add_link_geom(body, k)
    flange = body.add_body(name="flange", pos=[0.0, 0.0, DH_D[5]], quat=_dh_quat(DH_ALPHA[5]))
    flange.gravcomp = 1.0
    for k, name in enumerate(JOINT_NAMES):
        kp = _KP[k]
        spec.add_actuator(
            name=f"{name}_servo",
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[kp] + [0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0, -kp, -_KV[k]] + [0] * 7,
            ctrlrange=[-2 * np.pi, 2 * np.pi],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            forcerange=[-TORQUE_LIMITS[k], TORQUE_LIMITS[k]],
            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
    return flange


def _add_link_geom(body: mujoco.MjsBody, k: int) -> None:
    """One capsule per link, from its joint towards the next, carrying the link's mass.

    Upper arm and forearm run along the DH x offsets; the real robot's sideways shoulder and
    elbow offsets (0.136 m and -0.120 m along the joint axes) place them off the DH line.
    """
    radius = _LINK_RADIUS[k]
    if k == 1:
        start, end = [0, 0, 0.136], [DH_A[1], 0, 0.136]
    elif k == 2:
        start, end = [0, 0, 0.016], [DH_A[2], 0, 0.016]
    else:  # shoulder and wrists: a short capsule along the joint axis
        start, end = [0, 0, -0.02], [0, 0, max(DH_D[k], 0.05)]
    body.add_geom(
        name=f"link_{k + 1}_geom",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[*start, *end],
        size=[radius, 0, 0],
        mass=LINK_MASSES[k],
        rgba=[0.55, 0.6, 0.68, 1],
        # No contacts: the IK keeps the links off the table, and link-object pairs would cost
        # MJX six capsule-mesh tests per convex part for contacts the protocol never makes.
        contype=0,
        conaffinity=0,
        group=1,
    )
