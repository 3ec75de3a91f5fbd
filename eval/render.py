"""Off-screen depth views of a scene, as metric depth, world points and an object mask.

The camera's pinhole intrinsics are set in the model (``mjcf.cell``), so back-projection with the
same ``Intrinsics`` is exact up to the depth buffer's precision. An optional Kinect v2 noise
model adds axial noise growing with depth, 1 mm quantisation and dropped pixels at depth edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from graspgen.cloud import KINECT_V2_DEPTH, Intrinsics, depth_to_points
from mjcf.cell import CAMERA
from mjcf.scene import OBJECT

# MuJoCo cameras look along -z with y up; OpenCV's optical frame looks along +z with y down.
_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class DepthNoise:
    """Kinect v2-like depth noise; every field 0 switches that part off."""

    sigma_base: float = field(default=0.001, metadata={"help": "axial noise at 0.5 m (m)"})
    sigma_growth: float = field(
        default=0.001, metadata={"help": "axial noise growth per (m beyond 0.5 m)^2 (m)"}
    )
    quantisation: float = field(default=0.001, metadata={"help": "depth step (m)"})
    edge_jump: float = field(
        default=0.02, metadata={"help": "depth step to a neighbour that marks an edge (m)"}
    )
    edge_dropout: float = field(
        default=0.5, metadata={"help": "probability that an edge pixel returns no depth"}
    )

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A noisy copy of a metric depth image; dropped pixels are NaN."""
        noisy = depth.astype(np.float64, copy=True)
        sigma = self.sigma_base + self.sigma_growth * (noisy - 0.5) ** 2
        noisy += rng.standard_normal(noisy.shape) * sigma
        if self.quantisation > 0:
            noisy = np.round(noisy / self.quantisation) * self.quantisation
        if self.edge_dropout > 0:
            edges = _depth_edges(depth, self.edge_jump)
            noisy[edges & (rng.random(noisy.shape) < self.edge_dropout)] = np.nan
        return noisy.astype(np.float32)


def _depth_edges(depth: np.ndarray, jump: float) -> np.ndarray:
    edges = np.zeros(depth.shape, dtype=bool)
    vertical = np.abs(np.diff(depth, axis=0)) > jump
    horizontal = np.abs(np.diff(depth, axis=1)) > jump
    edges[:-1] |= vertical
    edges[1:] |= vertical
    edges[:, :-1] |= horizontal
    edges[:, 1:] |= horizontal
    return edges


class DepthCamera:
    """Renders the model's depth camera; one OpenGL context per instance (close when done)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: str = CAMERA,
        intrinsics: Intrinsics = KINECT_V2_DEPTH,
    ) -> None:
        self.model = model
        self.camera = camera
        self.intrinsics = intrinsics
        self._renderer = mujoco.Renderer(model, height=intrinsics.height, width=intrinsics.width)
        self._object_geoms = np.flatnonzero(model.geom_bodyid == model.body(OBJECT).id)

    def close(self) -> None:
        """Frees the OpenGL context."""
        self._renderer.close()

    def __enter__(self) -> DepthCamera:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def depth(self, data: mujoco.MjData, noise: DepthNoise | None = None, seed: int = 0):
        """(H, W) float32 depth along the optical axis in metres (NaN where dropped)."""
        self._renderer.enable_depth_rendering()
        self._renderer.update_scene(data, camera=self.camera)
        depth = self._renderer.render().astype(np.float32)
        self._renderer.disable_depth_rendering()
        if noise is not None:
            depth = noise.apply(depth, np.random.default_rng(seed))
        return depth

    def object_mask(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) bool: pixels showing the object, from the segmentation render."""
        self._renderer.enable_segmentation_rendering()
        self._renderer.update_scene(data, camera=self.camera)
        segmentation = self._renderer.render()
        self._renderer.disable_segmentation_rendering()
        is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        return is_geom & np.isin(segmentation[..., 0], self._object_geoms)

    def pose(self, data: mujoco.MjData) -> np.ndarray:
        """4x4 camera-to-world pose of the OpenCV optical frame."""
        cam = data.camera(self.camera)
        pose = np.eye(4)
        pose[:3, :3] = cam.xmat.reshape(3, 3) @ _MUJOCO_TO_OPENCV
        pose[:3, 3] = cam.xpos
        return pose

    def points(self, data: mujoco.MjData, noise: DepthNoise | None = None, seed: int = 0):
        """(N, 3) world points of the view, float32, NaN pixels dropped."""
        cloud = depth_to_points(self.depth(data, noise, seed), self.intrinsics, self.pose(data))
        return cloud.astype(np.float32)
