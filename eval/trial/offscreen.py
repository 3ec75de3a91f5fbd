"""One model camera rendered off-screen: metric depth, and which geom each pixel shows, from one
draw.

MuJoCo draws a depth render with segment colours (each geom a flat colour that encodes its
index in the scene), so the colour buffer of the same draw says what each depth pixel shows:
one draw and one read where ``mujoco.Renderer`` takes two (a depth render, then a segmentation
render of the same scene). The depth is converted as ``mujoco.Renderer`` converts it (its
reversed-Z buffer, float32 clipping planes, float64 arithmetic, a float32 result), bit for bit.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from eval.errors import RenderError

# Room in the scene for what a model shows: allocating mujoco.Renderer's 10,000 geoms took ~20
# ms a camera here (1 ms for 200), paid for every object of a dataset; a scene that fills up is
# made twice as large and drawn again. Room: SCENE_ROOM geoms a model geom or site, and spare.
SCENE_ROOM, SCENE_SPARE = 4, 100


class OffscreenCamera:
    """Renders the model camera ``camera`` at ``height`` x ``width`` pixels; one OpenGL
    context per instance (close when done).

    Raises:
        RenderError: no context can be opened (a library missing, no display for glfw).
    """

    def __init__(self, model: mujoco.MjModel, camera: str, height: int, width: int) -> None:
        self.model, self.height, self.width = model, height, width
        self._gl = self._context = None  # what close() and __del__ read if the next fails
        self._gl = current_context(width, height)
        try:
            self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        except Exception as exc:  # each GL platform fails its own way (FatalError, OpenGL errors)
            self.close()
            raise cannot_render(exc) from exc
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = self._new_scene(SCENE_ROOM * (model.ngeom + model.nsite) + SCENE_SPARE)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = model.camera(camera).id
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._depth = np.empty((height, width), dtype=np.float32)
        self._colour = np.empty((height, width, 3), dtype=np.uint8)
        self._segments: np.ndarray | None = None  # the last render's, if it read them
        self._depth_scale = _reversed_z(model)

    def close(self) -> None:
        """Frees the OpenGL context (the MuJoCo context first, with its GL context current)."""
        if self._context is not None:
            if self._gl is not None:
                with self._gl.as_current():
                    self._context.free()
            else:
                self._context.free()
            self._context = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __del__(self) -> None:  # a camera dropped unclosed still frees its context
        # Not contextlib.suppress: at interpreter exit this module's globals may be cleared
        # (None) before the camera is collected, and GL may be gone first.
        try:  # noqa: SIM105
            self.close()
        except Exception:
            pass

    def render(self, data: mujoco.MjData, segments: bool = False) -> np.ndarray:
        """(H, W) float32 depth along the optical axis (m) of ``data`` seen by the camera; with
        ``segments``, what each pixel shows is read from the same draw (``shows``)."""
        self._update_scene(data)
        while self._scene.ngeom >= self._scene.maxgeom:  # full: geoms may have been left out
            self._scene = self._new_scene(2 * self._scene.maxgeom)
            self._update_scene(data)
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._context)
        colour = self._colour if segments else None
        mujoco.mjr_readPixels(colour, self._depth, self._rect, self._context)
        self._segments = self._segment_ids() if segments else None
        c, d = self._depth_scale
        return np.flipud((d / (self._depth.astype(np.float64) + c)).astype(np.float32))

    def _new_scene(self, geoms: int) -> mujoco.MjvScene:
        """An abstract scene with room for ``geoms`` geoms, drawn in segment colours."""
        scene = mujoco.MjvScene(self.model, maxgeom=geoms)
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        return scene

    def _update_scene(self, data: mujoco.MjData) -> None:
        mujoco.mjv_updateScene(
            self.model,
            data,
            self._option,
            None,
            self._camera,
            mujoco.mjtCatBit.mjCAT_ALL,
            self._scene,
        )

    def shows(self, geoms: np.ndarray) -> np.ndarray:
        """(H, W) bool: the pixels of the last render (made with ``segments``) that show one of
        the model geoms ``geoms``."""
        if self._segments is None:
            raise ValueError("render with segments=True before asking what the pixels show")
        scene = self._scene
        wanted = np.zeros(scene.ngeom + 1, dtype=bool)  # segment 0: the background
        for geom in scene.geoms[: scene.ngeom]:
            if geom.segid != -1 and geom.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                wanted[geom.segid + 1] = geom.objid in geoms
        return wanted[self._segments]

    def _segment_ids(self) -> np.ndarray:
        """Each pixel's segment (0: background, else a scene geom's segid + 1), image rows top
        to bottom: the segment colour's three bytes, low byte first."""
        colour = np.flipud(self._colour).astype(np.uint32)
        return colour[..., 0] + (colour[..., 1] << 8) + (colour[..., 2] << 16)


def renderer() -> str:
    """The OpenGL renderer this machine's off-screen views are drawn with (``MUJOCO_GL``'s):
    e.g. "llvmpipe (LLVM 15.0.6, 256 bits)", Mesa's rasteriser on the CPU, or a GPU's name, for
    the benchmarks (rendering on the CPU shares the cores with the workers' other work).

    Raises:
        RenderError: no context can be opened.
    """
    context = current_context(1, 1)
    try:
        from OpenGL import GL  # PyOpenGL, set to MUJOCO_GL's platform by mujoco's import

        return GL.glGetString(GL.GL_RENDERER).decode()
    finally:
        context.free()


def current_context(width: int, height: int) -> mujoco.GLContext:
    """An off-screen OpenGL context of ``MUJOCO_GL``'s platform, made current.

    Raises:
        RenderError: it cannot be opened (a library missing, no display for glfw).
    """
    context = None
    try:
        context = mujoco.GLContext(width, height)
        context.make_current()
    except Exception as exc:  # each GL platform fails its own way (FatalError, OpenGL errors)
        if context is not None:
            context.free()
        raise cannot_render(exc) from exc
    return context


def cannot_render(exc: Exception) -> RenderError:
    """The one-line error of an OpenGL context that could not be opened."""
    reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return RenderError(
        f"cannot render off-screen with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')} "
        f"({reason}); set MUJOCO_GL=egl (libEGL, a GPU's or Mesa's) or osmesa (libOSMesa)"
    )


def _reversed_z(model: mujoco.MjModel) -> tuple[np.float32, np.float32]:
    """(c, d): metric depth is d / (buffer + c) for MuJoCo's reversed-Z depth buffer, with the
    clipping planes in float32 as OpenGL's projection holds them."""
    extent = model.stat.extent
    near, far = np.float32(model.vis.map.znear * extent), np.float32(model.vis.map.zfar * extent)
    c = -(far + near) / (far - near)
    d = -(np.float32(2) * far * near) / (far - near)
    # Reversed Z maps the projection's [-1, 1] to [1, 0]: z' = -z / 2 + 1 / 2.
    return np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
