"""Depth views against known geometry: intrinsics, heights, positions, mask and noise."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from eval.trial.noise import KinectV2Noise, SimpleNoise
from eval.trial.render import DepthCamera, back_project
from graspgen.cloud import KINECT_V2_DEPTH, crop, depth_to_points
from mjcf import objects, poses, scene

BOX = (0.08, 0.06, 0.04)
ABOVE_TABLE = (np.array([0.25, -0.3, 0.035]), np.array([0.85, 0.3, 0.5]))  # the box top only


@pytest.fixture(scope="module")
def box_scene():
    mesh = objects.prepare_mesh(trimesh.creation.box(BOX), "box")
    asset = objects.build_object(mesh, "box", "test", mass=0.2)
    built = scene.build_scene(asset)
    camera = DepthCamera(built.model)
    yield built, poses.stable_poses(asset)[0], camera
    camera.close()


def test_model_camera_has_the_kinect_v2_intrinsics(box_scene):
    built, _, _ = box_scene
    model = built.model
    cam = model.camera("kinect").id
    assert tuple(model.cam_resolution[cam]) == (512, 424)
    assert model.cam_fovy[cam] == pytest.approx(KINECT_V2_DEPTH.vertical_fov_deg, abs=1e-3)
    data = built.home_data()
    np.testing.assert_allclose(data.cam_xpos[cam], [0.55, 0.0, 1.72])


def _box_view(box_scene, xy, yaw=0.0):
    built, pose, camera = box_scene
    data = built.home_data()
    built.place_object(data, pose, xy, yaw)
    return built, data, camera


def test_table_and_box_top_heights_within_2_mm(box_scene):
    built, data, camera = _box_view(box_scene, (0.5, 0.1))
    points = camera.view(data).points
    table = crop(points, np.array([0.3, -0.25, -0.1]), np.array([0.8, -0.05, 0.1]))
    assert np.median(table[:, 2]) == pytest.approx(0.0, abs=0.002)
    mask = camera.object_mask(data)
    depth = camera.depth(data)
    depth[~mask] = np.nan
    box_points = depth_to_points(depth, KINECT_V2_DEPTH, camera.pose(data))
    top = box_points[box_points[:, 2] > 0.03]
    assert np.median(top[:, 2]) == pytest.approx(built.cell.table_top + 0.04, abs=0.002)
    assert len(box_points) == int(mask.sum()) > 150


def test_the_views_points_are_graspgens_back_projection_rounded_to_float32(box_scene):
    _, data, camera = _box_view(box_scene, (0.6, -0.1), 0.4)
    depth = KinectV2Noise().apply(camera.depth(data), np.random.default_rng(5), KINECT_V2_DEPTH)
    depth[:40, :60], depth[200, :] = 0.0, np.inf  # no depth: dropped as NaN is
    assert np.isnan(depth).any()
    pose = camera.pose(data)
    pose[:3, 3] += (0.013, -0.007, 0.021)  # a translation in every axis
    expected = depth_to_points(depth, KINECT_V2_DEPTH, pose).astype(np.float32)
    points = back_project(depth, KINECT_V2_DEPTH, pose)
    assert points.dtype == np.float32 and len(points) == len(expected) > 150_000
    np.testing.assert_array_equal(points, expected)


def test_box_centre_within_2_mm_over_sub_pixel_offsets(box_scene):
    # One pixel is 4.7 mm at 1.7 m: averaging offsets across a pixel cancels the sampling, so
    # a wrong principal point or focal length would show as a bias of millimetres.
    errors = []
    for dx in np.linspace(0.0, 0.0045, 5):
        for dy in np.linspace(0.0, 0.0045, 5):
            xy = np.array([0.62 + dx, -0.12 + dy])
            _, data, camera = _box_view(box_scene, tuple(xy))
            top = crop(camera.view(data).points, *ABOVE_TABLE)
            errors.append(top[:, :2].mean(axis=0) - xy)
    bias = np.mean(errors, axis=0)
    assert np.all(np.abs(bias) < 0.002), bias


def test_box_top_extents_match_its_size(box_scene):
    _, data, camera = _box_view(box_scene, (0.55, 0.0), yaw=0.0)
    top = crop(camera.view(data).points, *ABOVE_TABLE)
    spans = np.sort(np.ptp(top[:, :2], axis=0))
    # Pixel centres inside a face of width W span between W - 2 s and W, s the pixel footprint.
    footprint = (1.72 - 0.04) / KINECT_V2_DEPTH.fx
    for span, width in zip(spans, sorted(BOX[:2]), strict=True):
        assert width - 2 * footprint < span <= width + 1e-3


def test_simple_noise_is_seeded_quantised_and_drops_edges(box_scene):
    _, data, camera = _box_view(box_scene, (0.55, 0.0))
    clean = camera.depth(data)
    noise = SimpleNoise()
    a, b, c = (camera.depth(data, noise, seed) for seed in (1, 1, 2))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c, equal_nan=True)
    finite = np.isfinite(a)
    steps = a[finite] / noise.quantisation
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-3)
    table = (clean > 1.71) & (clean < 1.73) & finite
    expected = noise.sigma_base + noise.sigma_growth * (1.72 - 0.5) ** 2
    residual = (a - clean)[table]
    assert residual.std() == pytest.approx(np.hypot(expected, 0.001 / np.sqrt(12)), rel=0.1)
    edge_rows = np.abs(np.diff(clean, axis=0)) > noise.edge_jump
    assert edge_rows.any() and np.isnan(a[:-1][edge_rows]).mean() > 0.3
    assert np.isfinite(a[~np.isnan(a)]).all() and (~finite).mean() < 0.01


def test_object_mask_matches_the_points_above_the_table(box_scene):
    _, data, camera = _box_view(box_scene, (0.5, -0.1), yaw=0.4)
    mask = camera.object_mask(data)
    depth = camera.depth(data)
    points = depth_to_points(np.where(mask, depth, np.nan), KINECT_V2_DEPTH, camera.pose(data))
    assert np.all(points[:, 2] > 0.0015)
    above = depth_to_points(np.where(~mask, depth, np.nan), KINECT_V2_DEPTH, camera.pose(data))
    on_table = crop(above, np.array([0.25, -0.3, -0.01]), np.array([0.85, 0.3, 0.5]))
    assert np.all(on_table[:, 2] < 0.002)


def test_the_renderer_named_is_the_one_the_camera_draws_with(box_scene):
    from OpenGL import GL

    from eval.trial.offscreen import renderer

    _, _, camera = box_scene
    camera._gl._gl.make_current()  # the depth camera's own context
    drawing = GL.glGetString(GL.GL_RENDERER).decode()
    assert drawing and renderer() == drawing


def test_a_machine_without_off_screen_gl_is_one_line_naming_mujoco_gl(
    box_scene, monkeypatch, tmp_path, capsys
):
    import mujoco

    from eval.cli import main
    from eval.errors import RenderError

    def no_context(*args, **kwargs):  # what MUJOCO_GL=glfw does on a machine with no display
        raise mujoco.FatalError("an OpenGL platform library has not loaded\ninto this process")

    monkeypatch.setattr(mujoco, "Renderer", no_context)  # the sheets' colour renders
    monkeypatch.setattr(mujoco, "GLContext", no_context)  # the depth camera's context
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    said = r"MUJOCO_GL=glfw \(an OpenGL platform library has not loaded\)"
    with pytest.raises(RenderError, match=said):  # its first line only
        DepthCamera(box_scene[0].model)
    run = ["run", "--objects", "tube", "--poses", "1", "--reps", "1", "--workers", "1"]
    assert main([*run, "--out", str(tmp_path / "run")]) == 2
    error = capsys.readouterr().err  # after the progress bars
    assert "Traceback" not in error and error.endswith("or osmesa (libOSMesa)\n")
    assert error.splitlines()[-1].startswith("graspeval run: error: cannot render off-screen")


def test_an_invalid_mujoco_gl_is_one_line(tmp_path):
    import os
    import subprocess
    import sys

    run = ["run", "--objects", "tube", "--poses", "1", "--reps", "1", "--out", str(tmp_path)]
    done = subprocess.run(
        [sys.executable, "-m", "eval.cli", *run],
        env={**os.environ, "MUJOCO_GL": "bogus"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "invalid value for environment variable MUJOCO_GL: bogus" in done.stderr
