"""The Kinect v2 noise model against its published axial noise, and what a ToF camera adds:
flying pixels at edges, drop-out on dark surfaces and at grazing angles, a pose error."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.ndimage import binary_dilation, binary_erosion

from eval.trial.noise import KinectV2Noise, incidence_angles, incidence_cosines
from eval.trial.render import DepthCamera
from graspgen.cloud import KINECT_V2_DEPTH
from mjcf import objects, poses, scene

BOX = (0.08, 0.06, 0.04)


@pytest.fixture(scope="module")
def box_view():
    mesh = objects.prepare_mesh(trimesh.creation.box(BOX), "box")
    asset = objects.build_object(mesh, "box", "test", mass=0.2)
    built = scene.build_scene(asset)
    data = built.home_data()
    built.place_object(data, poses.stable_poses(asset)[0], (0.55, 0.0), 0.3)
    return built, data


def _inside(mask: np.ndarray, pixels: int = 3) -> np.ndarray:
    """``mask`` without its border: pixels whose lateral noise stays on the same surface."""
    return binary_erosion(mask, iterations=pixels)


def _depth(built, data, noise=None, seed=0, reflectivity=(0.5, 0.5)):
    with DepthCamera(built.model, reflectivity=reflectivity) as camera:
        return camera.depth(data, noise, seed), camera.object_mask(data)


def test_axial_sigma_is_fankhausers_formula():
    noise = KinectV2Noise()
    # 1.5 - 0.5 z + 0.3 z^2 mm at normal incidence; at 1.72 m: 1.52752 mm
    assert noise.axial_sigma(np.array(1.72), np.array(0.0)) == pytest.approx(1.52752e-3)
    # the angle term: 0.1 z^1.5 theta^2 / (pi/2 - theta)^2 at z = 1 m, theta = pi/4: +0.1 mm
    assert noise.axial_sigma(np.array(1.0), np.array(np.pi / 4)) == pytest.approx(1.4e-3)
    # and its z^1.5 away from 1 m: at 1.72 m, 0.1 * 1.72 * sqrt(1.72) = +0.225576 mm
    assert noise.axial_sigma(np.array(1.72), np.array(np.pi / 4)) == pytest.approx(1.753096e-3)


def test_table_residual_at_1_72_m_matches_the_published_sigma(box_view):
    built, data = box_view
    clean, _ = _depth(built, data)
    noisy, mask = _depth(built, data, KinectV2Noise(), seed=3)
    table = _inside((np.abs(clean - 1.72) < 0.001) & ~mask) & np.isfinite(noisy)
    residual = (noisy - clean)[table]
    # published 1.53 mm (incidence here is under 35 deg: + under 0.1 mm), 1 mm steps add 0.29 mm
    published = np.hypot(1.52752e-3, 1e-3 / np.sqrt(12))
    assert residual.std() == pytest.approx(published, rel=0.2)
    assert abs(residual.mean()) < 2e-4


def test_flying_pixels_lie_between_the_box_top_and_the_table(box_view):
    built, data = box_view
    clean, _ = _depth(built, data)
    noisy, _ = _depth(built, data, KinectV2Noise(), seed=4)
    top, table = 1.72 - BOX[2], 1.72
    between = (noisy > top + 0.008) & (noisy < table - 0.008)
    near_box = binary_erosion(~_depth(built, data)[1], iterations=4) == 0
    assert not ((clean > top + 0.008) & (clean < table - 0.008) & near_box).any()  # no surface
    assert (between & near_box).sum() > 20  # mixed pixels along the box's outline


def test_a_dark_object_loses_points_by_reflectivity(box_view):
    built, data = box_view
    bright, mask = _depth(built, data, KinectV2Noise(), seed=5, reflectivity=(0.5, 0.5))
    dark, _ = _depth(built, data, KinectV2Noise(), seed=5, reflectivity=(0.05, 0.5))
    inner = _inside(mask)
    assert np.isfinite(bright[inner]).mean() > 0.95
    # return strength 0.05 / 1.68^2 = 0.018 against a threshold of 0.05: 65 % lost
    assert np.isfinite(dark[inner]).mean() == pytest.approx(1 - 0.65, abs=0.08)
    assert np.isfinite(dark[~mask]).mean() > 0.95  # the table keeps its points


def test_incidence_angle_of_a_tilted_plane():
    # A plane through z = 1 m tilted 40 deg about the image x axis, seen by the Kinect.
    rows = np.indices((KINECT_V2_DEPTH.height, KINECT_V2_DEPTH.width))[0]
    ray_y = (rows - KINECT_V2_DEPTH.cy) / KINECT_V2_DEPTH.fy
    tilt = np.radians(40)
    depth = 1.0 / (1.0 + np.tan(tilt) * ray_y)  # z = 1 + tan(tilt) * y on the plane
    theta = incidence_angles(depth, KINECT_V2_DEPTH)
    centre = theta[int(KINECT_V2_DEPTH.cy), int(KINECT_V2_DEPTH.cx)]
    assert centre == pytest.approx(tilt, abs=np.radians(0.5))
    # the cosines the noise's return strength reads, without the angles' round trip
    cosine = incidence_cosines(depth, KINECT_V2_DEPTH)
    np.testing.assert_allclose(cosine, np.cos(theta), atol=1e-12)
    assert cosine[int(KINECT_V2_DEPTH.cy), int(KINECT_V2_DEPTH.cx)] == pytest.approx(
        np.cos(tilt), abs=np.radians(0.5) * np.sin(tilt)
    )


def test_rims_of_a_step_and_the_image_border_keep_their_own_surfaces_angle():
    # A table facing the camera at 1.2 m and a box top facing it at 0.9 m: every pixel, on the
    # rims of the step and on the image border too, sees a surface whose normal is the optical
    # axis, so its angle is the ray's own off-axis angle.
    k = KINECT_V2_DEPTH
    depth = np.full((k.height, k.width), 1.2)
    depth[150:260, 200:330] = 0.9
    rows, cols = np.indices(depth.shape)
    off_axis = np.arctan(np.hypot((cols - k.cx) / k.fx, (rows - k.cy) / k.fy))
    np.testing.assert_allclose(incidence_angles(depth, k), off_axis, atol=1e-6)


def test_same_seed_same_noise_other_seed_other_noise(box_view):
    built, data = box_view
    a, _ = _depth(built, data, KinectV2Noise(), seed=1)
    b, _ = _depth(built, data, KinectV2Noise(), seed=1)
    c, _ = _depth(built, data, KinectV2Noise(), seed=2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c, equal_nan=True)


def test_a_camera_pose_error_shifts_the_cloud_by_it(box_view):
    built, data = box_view
    error = np.eye(4)
    error[:3, 3] = [0.004, -0.002, 0.003]  # camera frame: x right, y down, z forward
    with DepthCamera(built.model) as camera:
        true = camera.view(data).points
        believed = camera.view(data, pose_error=error).points
        shift = camera.pose(data)[:3, :3] @ error[:3, 3]
    np.testing.assert_allclose(believed - true, np.broadcast_to(shift, true.shape), atol=1e-5)


def test_lateral_offsets_are_drawn_as_a_rounded_normal():
    from scipy.stats import norm

    from eval.trial.noise import _rounded_normal_table

    sigma = KinectV2Noise().lateral_px
    table = _rounded_normal_table(sigma)
    offsets, counts = np.unique(table, return_counts=True)
    # each offset's share that of rint(N(0, sigma)) to within the table's step, 2^-16
    shares = norm.cdf((offsets + 0.5) / sigma) - norm.cdf((offsets - 0.5) / sigma)
    np.testing.assert_allclose(counts / table.size, shares, atol=2.0**-16)
    assert shares.sum() > 1 - 2.0**-16  # the offsets left out are rarer than that together
    # a depth image that names its own pixel (exact in float32), the model's other parts off
    # (no axial noise, steps, edges, drop-out): each pixel reads the one it was sent to
    height, width = 424, 512
    named = np.arange(1, height * width + 1, dtype=float).reshape(height, width)
    lateral_only = KinectV2Noise(
        axial_mm=(0, 0, 0, 0), quantisation=0.0, edge_jump=1e9, min_amplitude=1e-30,
        grazing_start_deg=90.0, grazing_end_deg=91.0,
    )  # fmt: skip
    noisy = lateral_only.apply(named, np.random.default_rng(7), KINECT_V2_DEPTH)
    assert np.isfinite(noisy).all()
    read = noisy.astype(int) - 1
    inner = (slice(8, -8), slice(8, -8))  # no border clipping the offsets
    rows = (read // width - np.arange(height)[:, None])[inner].ravel()
    cols = (read % width - np.arange(width))[inner].ravel()
    for drawn in (rows, cols):
        seen = np.array([(drawn == k).mean() for k in offsets])
        spread = np.sqrt(shares * (1 - shares) / drawn.size)
        assert np.all(np.abs(seen - shares) < 5 * spread + 1e-6)
    assert abs(np.corrcoef(rows, cols)[0, 1]) < 0.01  # the two axes drawn independently


def test_edge_pixels_fly_or_drop_in_the_models_shares():
    # A box top at 0.9 m on a table at 1.2 m, both facing the camera: 476 pixels on the top's
    # rim and 480 around it have a neighbour over 2 cm away; nothing else may change.
    depth = np.full((KINECT_V2_DEPTH.height, KINECT_V2_DEPTH.width), 1.2)
    depth[150:260, 200:330] = 0.9
    noise = KinectV2Noise(lateral_px=0.0, axial_mm=(0, 0, 0, 0), quantisation=0.0)
    noisy = noise.apply(depth, np.random.default_rng(11), KINECT_V2_DEPTH, reflectivity=1.0)
    changed = ~np.isclose(noisy, depth, atol=1e-6, rtol=0)
    rims = np.zeros(depth.shape, bool)
    for surface in (depth == 1.2, depth == 0.9):
        rims |= surface & ~binary_erosion(surface, border_value=1)
    edges = rims.sum()
    assert edges == 476 + 480
    assert not changed[~rims].any()
    flying = np.isfinite(noisy) & changed
    assert np.all((noisy[flying] > 0.9) & (noisy[flying] < 1.2))  # a mix of the two depths
    spread = np.sqrt(0.25 / edges)
    assert flying.sum() / edges == pytest.approx(noise.flying_fraction, abs=4 * spread)
    assert np.isnan(noisy).sum() / edges == pytest.approx(noise.edge_dropout, abs=4 * spread)


def test_grazing_pixels_drop_out_in_proportion_to_the_angle():
    # The tilted plane of the test above, at 80 deg: halfway through the 75-85 deg ramp.
    k = KINECT_V2_DEPTH
    ray_y = (np.indices((k.height, k.width))[0] - k.cy) / k.fy
    ray_x = (np.arange(k.width) - k.cx) / k.fx
    tilt = np.radians(80)
    with np.errstate(divide="ignore"):
        depth = np.where(1 + np.tan(tilt) * ray_y > 0.05, 1.0 / (1 + np.tan(tilt) * ray_y), np.nan)
    # the plane z + tan(tilt) y = 1 has the normal (0, tan(tilt), 1): the angle to each ray
    cosine = np.abs(1 + np.tan(tilt) * ray_y) / np.hypot(1, np.tan(tilt))
    theta = np.degrees(np.arccos(cosine / np.sqrt(1 + ray_x**2 + ray_y**2)))
    # steep in depth, its rows are over 2 cm apart: no edges here, only grazing drop-out
    noise = KinectV2Noise(lateral_px=0.0, min_amplitude=1e-9, edge_jump=10.0)
    noisy = noise.apply(depth, np.random.default_rng(3), k, reflectivity=1.0)
    for low, high in ((70, 74), (76, 78), (79, 81), (82, 84), (86, 88)):
        band = np.isfinite(depth) & (theta > low) & (theta < high)
        band[:3], band[-3:], band[:, :3], band[:, -3:] = False, False, False, False
        expected = np.clip((theta[band] - 75) / 10, 0, 1).mean()
        assert band.sum() > 500
        assert np.isnan(noisy[band]).mean() == pytest.approx(expected, abs=0.03)


def test_incidence_cosines_of_a_sphere_are_its_normals_to_the_ray():
    # A ball of 15 cm radius 1 m ahead, off the axis, in front of a wall at 1.5 m: each
    # pixel's ray meets it where the normal is known. The image's differences are a pixel
    # apart, z / fx across the ray, z / (fx cos) along the surface: one-sided, in each of the
    # two directions, their normal is that of a point up to a pixel away, whose normal is
    # turned by up to that distance over the radius (a cosine off by the sine times that).
    k = KINECT_V2_DEPTH
    rays = np.stack(
        np.broadcast_arrays(
            (np.arange(k.width) - k.cx) / k.fx, (np.arange(k.height)[:, None] - k.cy) / k.fy, 1.0
        ),
        axis=-1,
    )
    centre, radius = np.array([0.05, -0.03, 1.0]), 0.15
    along = rays @ centre
    square = (rays * rays).sum(-1)
    reach = along**2 - square * (centre @ centre - radius**2)
    hit = reach > 0
    depth = np.full(hit.shape, 1.5)  # the wall faces the camera: its normal is the axis
    depth[hit] = (along[hit] - np.sqrt(reach[hit])) / square[hit]
    normals = (depth[..., None] * rays - centre) / radius
    truth = np.where(hit, np.abs((normals * rays).sum(-1)), 1.0) / np.sqrt(square)
    cosine = incidence_cosines(depth, k)
    ball = binary_erosion(hit, iterations=2) & (truth > 0.5)  # up to 60 deg
    wall = ~binary_dilation(hit)  # its pixels next to the ball take the ball's slope or its own
    turn = depth / (k.fx * truth) / radius
    bound = np.sqrt(1 - truth**2) * turn
    assert np.all(np.abs(cosine - truth)[ball] <= bound[ball])
    np.testing.assert_allclose(cosine[wall], truth[wall], atol=1e-9)
