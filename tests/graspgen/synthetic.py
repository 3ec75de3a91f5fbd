"""Analytic ray casting of primitives on a table, as a depth camera straight above sees them.

Independent of the code under test: exact ray/shape intersections give the depth image, so the
visible surfaces (and only those) become points, with known true centroids and axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspgen.cloud import KINECT_V2_DEPTH, Intrinsics, depth_to_points

TABLE_CENTRE = np.array([0.45, 0.0])
TABLE_HALF = 0.3
FLOOR_Z = -0.75
CAMERA_HEIGHT = 1.72


@dataclass(frozen=True)
class Shape:
    """A primitive resting in the world: ``kind`` in box|cylinder|capsule, local axis z."""

    kind: str
    size: tuple[float, ...]  # box: half extents; cylinder/capsule: (radius, half length)
    rotation: np.ndarray
    centre: np.ndarray

    @property
    def axis(self) -> np.ndarray:
        """The local z axis in the world (the cylinder/capsule axis)."""
        return self.rotation[:, 2]


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def lying(kind: str, size: tuple[float, ...], xy: tuple[float, float], yaw: float) -> Shape:
    """A cylinder/capsule lying with its axis horizontal at ``yaw``, or a box lying flat."""
    if kind == "box":
        return Shape(kind, size, yaw_matrix(yaw), np.array([*xy, size[2]]))
    tilt = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # local z -> world x
    return Shape(kind, size, yaw_matrix(yaw) @ tilt, np.array([*xy, size[0]]))


def standing(kind: str, size: tuple[float, ...], xy: tuple[float, float], yaw: float) -> Shape:
    """A shape standing on its end: local z vertical."""
    half_height = size[2] if kind == "box" else size[1] + (size[0] if kind == "capsule" else 0.0)
    return Shape(kind, size, yaw_matrix(yaw), np.array([*xy, half_height]))


def camera_pose(xy: np.ndarray = TABLE_CENTRE) -> np.ndarray:
    """Optical frame (x right, y down, z forward) looking straight down from CAMERA_HEIGHT."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    pose[:3, 3] = [xy[0], xy[1], CAMERA_HEIGHT]
    return pose


def render_depth(
    shapes: list[Shape],
    intrinsics: Intrinsics = KINECT_V2_DEPTH,
    pose: np.ndarray | None = None,
    noise_seed: int | None = None,
) -> np.ndarray:
    """Depth image (metres along the optical axis) of the table, floor and shapes."""
    pose = camera_pose() if pose is None else pose
    cols, rows = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
    rays_cam = np.stack(
        [(cols - intrinsics.cx) / intrinsics.fx, (rows - intrinsics.cy) / intrinsics.fy,
         np.ones_like(cols, dtype=float)], axis=-1,
    ).reshape(-1, 3)  # fmt: skip
    directions = rays_cam @ pose[:3, :3].T  # unit optical-axis component: t is the depth
    origin = pose[:3, 3]
    depth = _hit_table(origin, directions)
    for shape in shapes:
        depth = np.minimum(depth, _hit_shape(shape, origin, directions))
    depth = depth.reshape(intrinsics.height, intrinsics.width)
    if noise_seed is not None:
        rng = np.random.default_rng(noise_seed)
        sigma = 0.0012 + 0.0012 * (depth - 0.5) ** 2
        depth = np.round((depth + rng.normal(0.0, 1.0, depth.shape) * sigma) * 1000.0) / 1000.0
    return depth


def scene_points(shapes: list[Shape], noise_seed: int | None = None) -> np.ndarray:
    """World points of the rendered view."""
    pose = camera_pose()
    return depth_to_points(render_depth(shapes, pose=pose, noise_seed=noise_seed),
                           KINECT_V2_DEPTH, pose)  # fmt: skip


def _hit_table(origin: np.ndarray, d: np.ndarray) -> np.ndarray:
    t_table = (0.0 - origin[2]) / d[:, 2]
    hit = origin[:2] + t_table[:, None] * d[:, :2]
    on_table = np.all(np.abs(hit - TABLE_CENTRE) <= TABLE_HALF, axis=1)
    t_floor = (FLOOR_Z - origin[2]) / d[:, 2]
    return np.where(on_table, t_table, t_floor)


def _hit_shape(shape: Shape, origin: np.ndarray, d: np.ndarray) -> np.ndarray:
    o = shape.rotation.T @ (origin - shape.centre)
    dl = d @ shape.rotation
    if shape.kind == "box":
        return _hit_box(o, dl, np.asarray(shape.size))
    radius, half = shape.size
    t = _hit_cylinder_side(o, dl, radius, half)
    if shape.kind == "cylinder":
        for cap in (-half, half):
            tc = (cap - o[2]) / np.where(np.abs(dl[:, 2]) > 1e-12, dl[:, 2], 1e-12)
            p = o[:2] + tc[:, None] * dl[:, :2]
            t = np.minimum(t, np.where((tc > 0) & (np.sum(p**2, axis=1) <= radius**2), tc, np.inf))
        return t
    for cap in (-half, half):
        t = np.minimum(t, _hit_sphere(o - np.array([0.0, 0.0, cap]), dl, radius))
    return t


def _hit_box(o: np.ndarray, d: np.ndarray, half: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1, t2 = (-half - o) * inv, (half - o) * inv
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((near <= far) & (near > 0), near, np.inf)


def _hit_cylinder_side(o: np.ndarray, d: np.ndarray, radius: float, half: float) -> np.ndarray:
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2.0 * (o[0] * d[:, 0] + o[1] * d[:, 1])
    c = o[0] ** 2 + o[1] ** 2 - radius**2
    disc = b**2 - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-b - np.sqrt(disc)) / (2 * a)
    z = o[2] + t * d[:, 2]
    return np.where((disc >= 0) & (a > 1e-12) & (t > 0) & (np.abs(z) <= half), t, np.inf)


def _hit_sphere(o: np.ndarray, d: np.ndarray, radius: float) -> np.ndarray:
    a = np.sum(d**2, axis=1)
    b = 2.0 * d @ o
    c = o @ o - radius**2
    disc = b**2 - 4 * a * c
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / (2 * a)
    return np.where((disc >= 0) & (t > 0), t, np.inf)
