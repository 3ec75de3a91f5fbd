"""The one-draw depth camera against MuJoCo's own renderer: the same depth and the same object
pixels, bit for bit, from one draw where ``mujoco.Renderer`` takes two."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from eval.trial.offscreen import OffscreenCamera
from mjcf import library, poses, scene
from mjcf.cell import CAMERA


@pytest.fixture(scope="module")
def tube_scene():
    asset = library.resolve("tube")
    built = scene.build_scene(asset)
    data = built.home_data()
    built.place_object(data, poses.stable_poses(asset)[0], (0.5, 0.08), 0.7)
    mujoco.mj_forward(built.model, data)
    return built, data


def _mujoco_renderer(model, data, mode: str) -> np.ndarray:
    """``mujoco.Renderer``'s depth or segmentation image of the Kinect camera."""
    with mujoco.Renderer(model, height=424, width=512) as renderer:
        getattr(renderer, f"enable_{mode}_rendering")()
        renderer.update_scene(data, camera=CAMERA)
        return renderer.render()


def test_depth_and_the_object_pixels_are_mujoco_renderers_from_one_draw(tube_scene):
    built, data = tube_scene
    model = built.model
    object_geoms = np.flatnonzero(model.geom_bodyid == model.body(scene.OBJECT).id)
    depth = _mujoco_renderer(model, data, "depth")
    segmentation = _mujoco_renderer(model, data, "segmentation")
    theirs = (segmentation[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & np.isin(
        segmentation[..., 0], object_geoms
    )
    camera = OffscreenCamera(model, CAMERA, 424, 512)
    try:
        ours = camera.render(data, segments=True)
        np.testing.assert_array_equal(ours, depth)
        np.testing.assert_array_equal(camera.shows(object_geoms), theirs)
        assert 300 < theirs.sum() < 0.2 * theirs.size  # the tube, not nothing or everything
        # The table's geoms are other pixels; a render without segments reads the depth alone.
        table = [model.geom("table_top").id]
        on_table = camera.shows(np.array(table))
        assert on_table.sum() > theirs.sum() and not (on_table & theirs).any()
        np.testing.assert_array_equal(camera.render(data), depth)
        with pytest.raises(ValueError, match="segments=True"):
            camera.shows(object_geoms)
    finally:
        camera.close()


def test_a_scene_too_small_for_the_model_grows_and_draws_everything(tube_scene, monkeypatch):
    from eval.trial import offscreen

    built, data = tube_scene
    model = built.model
    monkeypatch.setattr(offscreen, "SCENE_ROOM", 0)
    monkeypatch.setattr(offscreen, "SCENE_SPARE", 3)  # room for 3 geoms: the model shows 26
    camera = OffscreenCamera(model, CAMERA, 424, 512)
    try:
        np.testing.assert_array_equal(camera.render(data), _mujoco_renderer(model, data, "depth"))
    finally:
        camera.close()


@pytest.mark.parametrize("closed", [True, False])
def test_a_camera_alive_at_interpreter_exit_goes_quietly(closed):
    # A camera held in a module's globals meets its __del__ after the interpreter has begun
    # clearing modules: nothing it needs may come from a module then.
    program = (
        "from eval.trial.offscreen import OffscreenCamera\n"
        "from mjcf import library, scene\n"
        "from mjcf.cell import CAMERA\n"
        "built = scene.build_scene(library.resolve('tube'))\n"
        "camera = OffscreenCamera(built.model, CAMERA, 424, 512)\n"
        f"{'camera.close()' if closed else ''}\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", program],
        capture_output=True,
        text=True,
        cwd=Path(__file__).parents[2],
        env=os.environ | {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "Exception ignored" not in done.stderr, done.stderr
