"""Cloud utilities and RANSAC against hand-computed geometry."""

from __future__ import annotations

import numpy as np
import pytest

import graspgen
from graspgen import cloud
from graspgen.cloud import KINECT_V2_DEPTH, Intrinsics


def test_kinect_intrinsics_give_the_documented_field_of_view():
    # 2 atan(212 / 365.5) = 60.23°, the "about 60°" of the Kinect v2 datasheet
    assert KINECT_V2_DEPTH.vertical_fov_deg == pytest.approx(60.23, abs=0.01)
    assert (KINECT_V2_DEPTH.width, KINECT_V2_DEPTH.height) == (512, 424)


def test_depth_to_points_back_projects_known_pixels():
    intr = Intrinsics(width=4, height=3, fx=2.0, fy=4.0, cx=1.5, cy=1.0)
    depth = np.full((3, 4), 2.0)
    depth[0, 0] = np.nan
    depth[2, 3] = 0.0
    points = graspgen.depth_to_points(depth, intr)
    assert len(points) == 10  # NaN and zero dropped
    # pixel (row 1, col 3): x = (3 - 1.5) * 2 / 2, y = 0
    np.testing.assert_allclose(points[6], [1.5, 0.0, 2.0])
    pose = np.eye(4)
    pose[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    pose[:3, 3] = [0.1, 0.2, 3.0]
    world = graspgen.depth_to_points(depth, intr, pose)
    np.testing.assert_allclose(world[:, 2], 1.0)  # 2 m below a camera 3 m up
    np.testing.assert_allclose(world[6], [1.6, 0.2, 1.0])


def test_depth_to_points_rejects_a_mismatched_image():
    with pytest.raises(graspgen.InvalidCloudError, match="intrinsics expect"):
        graspgen.depth_to_points(np.ones((5, 5)), KINECT_V2_DEPTH)


def test_crop_keeps_the_box_and_drops_nan():
    points = np.array([[0, 0, 0], [1, 1, 1], [0.5, 0.5, 0.5], [np.nan, 0.5, 0.5], [2, 0, 0.5]])
    kept = cloud.crop(points, np.zeros(3), np.ones(3))
    np.testing.assert_array_equal(kept, points[:3])


def test_voxel_downsample_averages_each_voxel():
    points = np.array([[0.01, 0.01, 0.01], [0.03, 0.03, 0.03], [0.51, 0.0, 0.0]])
    down = cloud.voxel_downsample(points, 0.1)
    assert len(down) == 2
    assert any(np.allclose(p, [0.02, 0.02, 0.02]) for p in down)


def test_clusters_separate_blobs_farther_apart_than_two_voxels():
    rng = np.random.default_rng(0)
    a = rng.normal([0, 0, 0], 0.005, (200, 3))
    b = rng.normal([0.3, 0, 0], 0.005, (50, 3))
    line = np.stack([np.linspace(0, 0.2, 100), np.zeros(100), np.zeros(100)], axis=1)
    labels = cloud.cluster_labels(np.vstack([a, b, line]), 0.02)
    assert len(set(labels[:200])) == 1 and len(set(labels[200:250])) == 1
    assert labels[0] != labels[200]
    assert set(labels[250:]) == {labels[0]}  # the line touches blob a, and chains through
    np.testing.assert_array_equal(cloud.largest_cluster(np.vstack([a, b]), 0.02), a)
    assert len(cloud.remove_small_clusters(np.vstack([a, b]), 0.02, 60)) == 200


def test_remove_outliers_drops_isolated_points():
    rng = np.random.default_rng(1)
    dense = rng.uniform(0, 0.05, (300, 3))
    lonely = np.array([[1.0, 1.0, 1.0], [-1.0, 0.0, 0.0]])
    kept = cloud.remove_outliers(np.vstack([dense, lonely]), radius=0.02, min_neighbors=3)
    assert len(kept) == 300


@pytest.mark.parametrize("seed", range(3))
def test_ransac_recovers_a_tilted_plane_among_outliers(seed):
    rng = np.random.default_rng(seed)
    normal = np.array([0.1, -0.2, 1.0])
    normal /= np.linalg.norm(normal)
    basis = np.linalg.svd(normal[None])[2][1:]
    plane_points = rng.uniform(-0.3, 0.3, (3000, 2)) @ basis + 0.7 * normal
    plane_points += rng.normal(0, 0.002, (3000, 1)) * normal
    outliers = rng.uniform(-0.3, 0.3, (1500, 3)) + np.array([0, 0, 0.9])
    points = np.vstack([plane_points, outliers])
    plane, inliers = graspgen.fit_plane(points, threshold=0.01, seed=seed)
    assert np.degrees(np.arccos(plane.normal @ normal)) < 0.5
    assert plane.offset == pytest.approx(0.7, abs=0.001)
    assert inliers[:3000].mean() > 0.99 and inliers[3000:].mean() < 0.05
    again, _ = graspgen.fit_plane(points, threshold=0.01, seed=seed)
    np.testing.assert_array_equal(again.normal, plane.normal)


def test_ransac_scores_its_hypotheses_in_chunks_as_it_would_all_at_once(monkeypatch):
    from graspgen import plane as plane_module

    rng = np.random.default_rng(4)
    floor = np.column_stack([rng.uniform(-0.3, 0.3, (2000, 2)), rng.normal(0, 0.003, 2000)])
    points = np.vstack([floor, rng.uniform(-0.3, 0.3, (1000, 3))])
    planes = {}
    for step in (7, 10**6):  # chunk edges inside the 500 hypotheses, and one chunk
        monkeypatch.setattr(plane_module, "_HYPOTHESES_AT_ONCE", step)
        planes[step] = graspgen.fit_plane(points, threshold=0.005, iterations=500, seed=1)
    np.testing.assert_array_equal(planes[7][0].normal, planes[10**6][0].normal)
    np.testing.assert_array_equal(planes[7][1], planes[10**6][1])


def test_ransac_refuses_points_without_a_dominant_plane():
    rng = np.random.default_rng(2)
    with pytest.raises(graspgen.NoPlaneError, match="no dominant plane"):
        graspgen.fit_plane(rng.uniform(-1, 1, (2000, 3)), threshold=0.001, min_fraction=0.2)
    with pytest.raises(graspgen.NoPlaneError, match="collinear"):
        graspgen.fit_plane(np.outer(np.arange(50.0), [1, 2, 3]), threshold=0.01)
