"""Off-screen depth views of a scene, as metric depth, world points and an object mask.

The camera's pinhole intrinsics are set in the model (``mjcf.cell``), so back-projection with the
same ``Intrinsics`` is exact up to the depth buffer's precision. A noise model
(``eval.trial.noise``) may corrupt the depth as the Kinect v2 does; a pose error may stand for
the camera's calibration, the cloud then back-projected through the believed pose, not the
true one.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from eval.trial.noise import Noise
from eval.trial.offscreen import OffscreenCamera, cannot_render
from graspgen.cloud import KINECT_V2_DEPTH, Intrinsics
from mjcf.cell import CAMERA
from mjcf.objects import ObjectAsset
from mjcf.scene import OBJECT, Scene

# MuJoCo cameras look along -z with y up; OpenCV's optical frame looks along +z with y down.
_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class View:
    """One rendered view.

    Attributes:
        depth: (H, W) float32 depth in metres, NaN where dropped.
        intrinsics: the camera's pinhole intrinsics.
        pose: 4x4 camera-to-world pose the points were back-projected through.
        points: (N, 3) float32 world points, NaN pixels dropped.
    """

    depth: np.ndarray
    intrinsics: Intrinsics
    pose: np.ndarray
    points: np.ndarray


def offscreen_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A renderer of ``model`` on this machine's off-screen OpenGL (``MUJOCO_GL``).

    Raises:
        RenderError: no context can be opened (a library missing, no display for glfw).
    """
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # each GL platform fails its own way (FatalError, OpenGL errors)
        raise cannot_render(exc) from exc


class DepthCamera:
    """Renders the model's depth camera; one OpenGL context per instance (close when done)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: str = CAMERA,
        intrinsics: Intrinsics = KINECT_V2_DEPTH,
        reflectivity: tuple[float, float] = (1.0, 1.0),
    ) -> None:
        """``reflectivity``: near-infrared reflectivity of (the object, everything else)."""
        self.model = model
        self.camera = camera
        self.intrinsics = intrinsics
        self.reflectivity = reflectivity
        self._gl = OffscreenCamera(model, camera, intrinsics.height, intrinsics.width)
        self._object_geoms = np.flatnonzero(model.geom_bodyid == model.body(OBJECT).id)

    def close(self) -> None:
        """Frees the OpenGL context."""
        self._gl.close()

    def __enter__(self) -> DepthCamera:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def depth(self, data: mujoco.MjData, noise: Noise | None = None, seed: int = 0):
        """(H, W) float32 depth along the optical axis in metres (NaN where dropped)."""
        obj, rest = self.reflectivity
        masked = noise is not None and noise.needs_reflectivity and obj != rest
        depth = self._gl.render(data, segments=masked)  # the object's pixels from the same draw
        if noise is not None:
            reflectivity = rest
            if masked:
                reflectivity = np.where(self._gl.shows(self._object_geoms), obj, rest)
            depth = noise.apply(depth, np.random.default_rng(seed), self.intrinsics, reflectivity)
        return depth

    def object_mask(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) bool: pixels showing the object."""
        self._gl.render(data, segments=True)
        return self._gl.shows(self._object_geoms)

    def pose(self, data: mujoco.MjData) -> np.ndarray:
        """4x4 camera-to-world pose of the OpenCV optical frame."""
        cam = data.camera(self.camera)
        pose = np.eye(4)
        pose[:3, :3] = cam.xmat.reshape(3, 3) @ _MUJOCO_TO_OPENCV
        pose[:3, 3] = cam.xpos
        return pose

    def view(
        self,
        data: mujoco.MjData,
        noise: Noise | None = None,
        seed: int = 0,
        pose_error: np.ndarray | None = None,
    ) -> View:
        """The depth image, the believed camera pose and the world points of one view.

        ``pose_error`` (4x4, camera frame): the pose the points are back-projected through is
        the true one times this, as with a camera whose calibration is off by it.
        """
        pose = self.pose(data) if pose_error is None else self.pose(data) @ pose_error
        depth = self.depth(data, noise, seed)
        return View(depth, self.intrinsics, pose, back_project(depth, self.intrinsics, pose))


def back_project(depth: np.ndarray, intrinsics: Intrinsics, pose: np.ndarray) -> np.ndarray:
    """(N, 3) float32 world points of the pixels with a depth, in row-major order, through the
    4x4 camera-to-world ``pose``: ``graspgen.cloud.depth_to_points`` in float64 rounded to
    float32, in one pass (``pixel_loops.back_project_into``)."""
    from eval.trial import pixel_loops  # numba: where views are made (noise.incidence_cosines)

    depth = np.ascontiguousarray(depth)
    points = np.empty((depth.size, 3), dtype=np.float32)
    count = pixel_loops.back_project_into(
        depth, intrinsics.cx, intrinsics.cy, intrinsics.fx, intrinsics.fy,
        np.asarray(pose, dtype=np.float64), points,
    )  # fmt: skip
    return points[:count]


def scene_camera(built: Scene, asset: ObjectAsset) -> DepthCamera:
    """The depth camera of ``built``, with its object's and the table's reflectivity."""
    return DepthCamera(
        built.model, reflectivity=(asset.reflectivity, built.cell.table_reflectivity)
    )
