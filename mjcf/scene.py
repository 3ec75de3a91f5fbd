"""Object + gripper + cell -> a compiled model with the sites and sensors the trials read."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from mjcf.arm import HOME, JOINT_NAMES, add_ur5
from mjcf.cell import CellConfig, add_cell
from mjcf.grippers import GRIPPERS, GripperInfo
from mjcf.objects import ObjectAsset, ObjectError
from mjcf.poses import RestingPose

OBJECT = "object"
# MuJoCo takes a contact's friction, condim and softness from the geom of higher priority, and
# the larger coefficient of each kind between equal ones. By that max rule the rubber fingers
# (mjcf.grippers) would set every grasp whatever the object; here the object's geoms outrank
# the fingers, so a finger-object contact slides at the object's coefficient (its material
# against the pads). The table ranks with the object (mjcf.cell.TABLE_PRIORITY).
OBJECT_PRIORITY = 1
OBJECT_JOINT = "object_free"
# Sensor names: object pose in the TCP frame, object and TCP positions in the world.
SENSORS = ("object_in_tcp_pos", "object_in_tcp_quat", "object_pos", "tcp_pos")


@dataclass(frozen=True)
class Scene:
    """A compiled cell with one object, and the names to find things in it."""

    model: mujoco.MjModel
    gripper: GripperInfo
    cell: CellConfig
    object_name: str

    def home_data(self) -> mujoco.MjData:
        """Data at the arm's home pose with the object where the model put it."""
        data = mujoco.MjData(self.model)
        for name, angle in zip(JOINT_NAMES, HOME, strict=True):
            data.joint(name).qpos = angle
            data.actuator(f"{name}_servo").ctrl = angle
        mujoco.mj_forward(self.model, data)
        return data

    def place_object(
        self, data: mujoco.MjData, pose: RestingPose, xy: tuple[float, float], yaw: float
    ) -> None:
        """Puts the object at rest in ``pose`` at table position ``xy`` turned by ``yaw``."""
        qpos = data.joint(OBJECT_JOINT).qpos
        qpos[:3] = [xy[0], xy[1], self.cell.table_top + pose.height]
        qpos[3:] = pose.quaternion(yaw)
        data.joint(OBJECT_JOINT).qvel = 0.0
        mujoco.mj_forward(self.model, data)


def build_scene(
    asset: ObjectAsset,
    gripper: str = "ezgripper",
    cell: CellConfig | None = None,
    padded_with: Sequence[ObjectAsset] = (),
    mesh_slots: bool = False,
) -> Scene:
    """Compiles the cell with the UR5, the named gripper and ``asset`` on the table.

    With ``padded_with``, the scene is a shape for all those objects at once (see
    ``mjcf.padded``): the object body carries every object's hulls (with ``mesh_slots``, only
    as many hull geoms as the object with the most hulls has, every object's hulls as meshes
    they can take), and placeholder mass properties that each object's values replace.

    Raises:
        ObjectError: unknown gripper name, or a scene that does not compile.
    """
    cell = cell or CellConfig()
    spec, info = build_spec(asset, gripper, cell, padded_with, mesh_slots)
    try:
        model = spec.compile()
    except ValueError as exc:  # MuJoCo's compiler error, e.g. a degenerate mesh
        raise ObjectError(f"{asset.name}: the scene does not compile ({exc})") from exc
    return Scene(model=model, gripper=info, cell=cell, object_name=asset.name)


def build_spec(
    asset: ObjectAsset,
    gripper: str = "ezgripper",
    cell: CellConfig | None = None,
    padded_with: Sequence[ObjectAsset] = (),
    mesh_slots: bool = False,
) -> tuple[mujoco.MjSpec, GripperInfo]:
    """The cell's ``MjSpec`` before compiling (see ``build_scene``), and the gripper's
    description.

    Raises:
        ObjectError: unknown gripper name.
    """
    if gripper not in GRIPPERS:
        raise ObjectError(f"unknown gripper {gripper!r}; choose one of {sorted(GRIPPERS)}")
    cell = cell or CellConfig()
    spec = mujoco.MjSpec()
    spec.modelname = f"graspeval_{asset.name}"
    spec.compiler.degree = False  # every angle here is in radians
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 30.0  # stiff friction against creep; 100 makes resting parts jitter
    # A diverged state stays NaN, to be reported as a sim_error, instead of a silent reset.
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    spec.option.iterations = 50
    spec.option.ls_iterations = 20
    add_cell(spec, cell)
    flange = add_ur5(spec, (0.0, 0.0, cell.table_top))
    info = GRIPPERS[gripper](spec, flange)
    position = (*cell.table_centre, cell.table_top + 0.3)
    add_object(spec, (asset, *padded_with), position, mesh_slots)
    _add_sensors(spec, info)
    return spec, info


def add_object(
    spec: mujoco.MjSpec,
    assets: Sequence[ObjectAsset],
    position: Sequence[float],
    mesh_slots: bool = False,
) -> mujoco.MjsBody:
    """The object body at ``position`` (its free joint moves it) with the hulls of
    ``assets[0]``; with more assets, padded for all: every object's hulls as geoms, or with
    ``mesh_slots`` as meshes only, the body carrying as many hull geoms as the most hulls of
    one object (each world points them at its object's meshes)."""
    asset = assets[0]
    body = spec.worldbody.add_body(name=OBJECT, pos=list(position))
    body.explicitinertial = True
    body.mass = asset.mass
    body.ipos = [0.0, 0.0, 0.0]
    inertia = asset.inertia
    if len(assets) > 1:
        # Off-diagonal, so the compiler treats the body as general: an object's inertia put in
        # its place then needs no other structure (a diagonal one would drop terms from M).
        inertia = np.diag(inertia) * np.eye(3) + 0.1 * min(np.diag(inertia)) * (1 - np.eye(3))
    body.fullinertia = [*np.diag(inertia), inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    body.add_freejoint(name=OBJECT_JOINT)
    for j, other in enumerate(assets):
        for i, hull in enumerate(other.hulls):
            spec.add_mesh(name=hull_mesh(i, j), uservert=np.asarray(hull, dtype=float).ravel())
            if not mesh_slots:
                _add_hull_geom(body, hull_mesh(i, j), hull_mesh(i, j), other.friction)
    for i in range(max(len(a.hulls) for a in assets) if mesh_slots else 0):
        owner = next(j for j, other in enumerate(assets) if len(other.hulls) > i)
        _add_hull_geom(body, hull_mesh(i), hull_mesh(i, owner), asset.friction)
    visual = spec.add_mesh(
        name="object_visual", uservert=asset.vertices.ravel(), userface=asset.faces.ravel()
    )
    visual.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open surfaces compile too
    body.add_geom(
        name="object_visual",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="object_visual",
        rgba=[0.85, 0.45, 0.15, 1],
        contype=0,
        conaffinity=0,
        group=2,
    )
    body.add_site(name="object_com", pos=[0, 0, 0], size=[0.005, 0, 0])
    return body


def _add_hull_geom(body: mujoco.MjsBody, name: str, mesh: str, friction: float) -> None:
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=mesh,
        # The object's material sets its contacts with the fingers (see OBJECT_PRIORITY);
        # condim 4 keeps the pads' torsional friction against a twisting object.
        friction=[friction, 0.005, 0.0001],
        priority=OBJECT_PRIORITY,
        condim=4,
        rgba=[0.9, 0.5, 0.2, 0.35],
        contype=1,
        conaffinity=3,
        group=3,
    )


def hull_mesh(hull: int, owner: int = 0) -> str:
    """The mesh (and geom) name of hull ``hull`` of object ``owner`` (0 but in a padded scene)."""
    return f"object_hull_{hull}" if owner == 0 else f"object{owner}_hull_{hull}"


def _add_sensors(spec: mujoco.MjSpec, info: GripperInfo) -> None:
    site = mujoco.mjtObj.mjOBJ_SITE
    relative = {"reftype": site, "refname": info.tcp_site}
    for name, kind, extra in (
        ("object_in_tcp_pos", mujoco.mjtSensor.mjSENS_FRAMEPOS, relative),
        ("object_in_tcp_quat", mujoco.mjtSensor.mjSENS_FRAMEQUAT, relative),
        ("object_pos", mujoco.mjtSensor.mjSENS_FRAMEPOS, {}),
    ):
        spec.add_sensor(name=name, type=kind, objtype=site, objname="object_com", **extra)
    spec.add_sensor(
        name="tcp_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=site, objname=info.tcp_site
    )
