"""The pieces both grippers are built of: palm, finger geoms, pad sites and touch sensors."""

from __future__ import annotations

import mujoco
import numpy as np

from mjcf.grippers.info import ACTUATOR, FINGER_SIDES, TOUCH_SENSORS

FINGER_FRICTION = (1.0, 0.02, 0.0001)  # the fingers' own; objects set their contacts (scene.py)

Bounds = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
"""An axis-aligned box as (lower, upper) along each of three axes, metres."""


def box_bounds(lower_upper: Bounds) -> tuple[list[float], list[float]]:
    """(centre, half sizes) of an axis-aligned box given as ((lo, hi), ...) per axis."""
    bounds = np.asarray(lower_upper, dtype=float)
    return bounds.mean(axis=1).tolist(), (np.diff(bounds, axis=1)[:, 0] / 2).tolist()


def add_palm(
    flange: mujoco.MjsBody, box: Bounds, mass: float, sites: dict[str, float]
) -> mujoco.MjsBody:
    """The palm body with its collision box ((approach), (closing), (y) bounds) and the sites
    ``sites`` (name -> distance ahead of the mounting face along the approach)."""
    palm = flange.add_body(name="palm_body", pos=[0, 0, 0])
    palm.gravcomp = 1.0
    (approach, closing, side) = box
    centre, half = box_bounds((closing, side, approach))
    palm.add_geom(
        name="palm_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=half,
        pos=centre,
        mass=mass,
        rgba=[0.15, 0.15, 0.15, 1],
        contype=2,
        conaffinity=1,
        group=1,
    )
    palm.add_site(name="palm", pos=[0, 0, 0], size=[0.004, 0, 0])
    for name, depth in sites.items():
        palm.add_site(name=name, pos=[0, 0, depth], size=[0.005, 0, 0])
    return palm


def add_finger_geom(body: mujoco.MjsBody, name: str, mass: float, **shape) -> None:
    """A finger link's collision geom: touches the object and the table."""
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


def add_link_box(body: mujoco.MjsBody, name: str, mass: float, bounds: Bounds) -> None:
    """A finger link's collision box, given by its bounds in the link frame."""
    centre, half = box_bounds(bounds)
    add_finger_geom(body, name, mass, type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=centre)


def add_pad_site(body: mujoco.MjsBody, side: str, size: list[float], pos: list[float]) -> None:
    """The volume whose contacts the finger's touch sensor sums."""
    body.add_site(
        name=f"{side}_pad", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, rgba=[1, 0, 0, 0.2]
    )


def add_touch_sensors(spec: mujoco.MjSpec) -> None:
    """One touch sensor on each finger's pad site, named as ``GripperInfo.touch_sensors``."""
    for side, name in zip(FINGER_SIDES, TOUCH_SENSORS, strict=True):
        spec.add_sensor(
            name=name,
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{side}_pad",
        )


def add_closing_actuator(
    spec: mujoco.MjSpec,
    target: str,
    trntype: mujoco.mjtTrn,
    gain: float,
    bias: tuple[float, float, float],
    force_limit: float,
    **dynamics,
) -> None:
    """The gripper's one actuator: control 0 (open) .. 1 (closed), force = gain ctrl + bias
    (b0 + b1 q + b2 q'), limited to +-``force_limit``; ``dynamics`` sets its activation."""
    spec.add_actuator(
        name=ACTUATOR,
        target=target,
        trntype=trntype,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        gainprm=[gain] + [0] * 9,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        biasprm=[*bias] + [0] * 7,
        ctrlrange=[0.0, 1.0],
        ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        forcerange=[-force_limit, force_limit],
        forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        **dynamics,
    )
