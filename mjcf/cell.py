"""The paper's work cell: a 60 x 60 cm table, the floor, and a Kinect v2 1.72 m above the table."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from graspgen.cloud import KINECT_V2_DEPTH, Intrinsics

if TYPE_CHECKING:
    import mujoco

CAMERA = "kinect"
TABLE = "table"
# The table ranks with the objects (mjcf.scene.OBJECT_PRIORITY): an object on the table slides
# at the larger of the two coefficients, MuJoCo's rule for equal ranks; a finger scraping the
# table slides at the table's.
TABLE_PRIORITY = 1


@dataclass(frozen=True)
class CellConfig:
    """Geometry of the cell, world frame z up, metres; the robot base is at the origin."""

    table_centre: tuple[float, float] = field(
        default=(0.55, 0.0), metadata={"help": "table centre (x, y), robot base at the origin"}
    )
    table_size: float = field(default=0.6, metadata={"help": "side of the square table"})
    table_top: float = field(default=0.0, metadata={"help": "height of the table surface"})
    floor: float = field(default=-0.75, metadata={"help": "height of the floor"})
    camera_height: float = field(
        default=1.72, metadata={"help": "depth camera above the table surface"}
    )
    table_friction: float = field(default=0.6, metadata={"help": "table sliding friction"})
    table_reflectivity: float = field(
        default=0.5, metadata={"help": "near-infrared reflectivity of the table (light wood)"}
    )

    @property
    def camera_position(self) -> np.ndarray:
        """World position of the camera's optical centre."""
        return np.array([*self.table_centre, self.table_top + self.camera_height])

    @property
    def workspace(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The table's volume up to 0.5 m, the default crop box of the planner."""
        half = self.table_size / 2
        x, y = self.table_centre
        lower = (x - half, y - half, self.table_top - 0.05)
        upper = (x + half, y + half, self.table_top + 0.5)
        return tuple(round(v, 6) for v in lower), tuple(round(v, 6) for v in upper)


def add_cell(spec: mujoco.MjSpec, cell: CellConfig, intrinsics: Intrinsics = KINECT_V2_DEPTH):
    """Adds floor, table, robot pedestal, lights and the depth camera to ``spec``."""
    import mujoco  # here, not at the top: a CLI's --help reads CellConfig only

    world = spec.worldbody
    half = cell.table_size / 2
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        pos=[0, 0, cell.floor],
        rgba=[0.45, 0.45, 0.42, 1],
        contype=0,
        conaffinity=0,
    )
    world.add_geom(
        name="table_top",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, half, 0.025],
        pos=[*cell.table_centre, cell.table_top - 0.025],
        rgba=[0.62, 0.5, 0.36, 1],
        contype=0,
        conaffinity=0,
    )
    # Objects collide with a plane through the table top: plane-convex contacts are the
    # cheapest kind in MJX and report several vertices of a part (a box reports one point per
    # part). Invisible (group 3); the box above is what the camera sees.
    world.add_geom(
        name=TABLE,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 1],
        pos=[0, 0, cell.table_top],
        friction=[cell.table_friction, 0.005, 0.0001],
        priority=TABLE_PRIORITY,
        contype=1,
        conaffinity=0,
        group=3,
    )
    pedestal = (cell.table_top - cell.floor) / 2
    world.add_geom(
        name="pedestal",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.08, pedestal, 0],
        pos=[0, 0, cell.floor + pedestal],
        rgba=[0.3, 0.3, 0.3, 1],
        contype=0,
        conaffinity=0,
    )
    world.add_light(
        name="sun",
        pos=[0.5, -0.5, 2.5],
        dir=[-0.2, 0.2, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
    )
    camera = world.add_camera(name=CAMERA, pos=cell.camera_position.tolist())
    # MuJoCo's camera looks along -z with image x = world x and image up = world y; its
    # principal point is the image centre minus principal_pixel (pixel-centre convention +0.5).
    camera.resolution = [intrinsics.width, intrinsics.height]
    camera.focal_pixel = [intrinsics.fx, intrinsics.fy]
    camera.principal_pixel = [
        intrinsics.width / 2 - (intrinsics.cx + 0.5),
        intrinsics.height / 2 - (intrinsics.cy + 0.5),
    ]
    camera.sensor_size = [intrinsics.width * 1e-3, intrinsics.height * 1e-3]
    spec.visual.global_.offwidth = max(intrinsics.width, 640)
    spec.visual.global_.offheight = max(intrinsics.height, 480)
    spec.visual.map.znear = 0.01
    spec.visual.map.zfar = 50.0
