"""Camera-frame clouds: levelled on their table, and grasps carried back to the camera frame."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

import graspgen
from tests.graspgen.synthetic import lying, scene_points

CROP = ((0.15, -0.3, -0.05), (0.75, 0.3, 0.5))


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera-to-world pose of an optical frame (z forward, y down) at ``eye`` facing ``target``."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    pose[:3, 3] = eye
    return pose


@pytest.fixture(scope="module")
def oblique_view():
    """A lying box on the table (world frame, cropped to the table) and the same points in the
    frame of a camera 0.8 m up, 0.7 m behind the table, looking down at it."""
    box = lying("box", (0.07, 0.025, 0.02), (0.45, 0.03), 0.5)
    world = scene_points([box], noise_seed=2)
    lo, hi = (np.array(c) for c in CROP)
    world = world[np.all((world >= lo) & (world <= hi), axis=1)]
    camera_to_world = _look_at(np.array([-0.25, 0.1, 0.8]), np.array([0.45, 0.0, 0.0]))
    camera = graspgen.transform_points(np.linalg.inv(camera_to_world), world)
    return box, world, camera, camera_to_world


def test_level_puts_the_table_at_z_zero_with_the_camera_above_it(oblique_view):
    _, world, camera, _ = oblique_view
    levelled, transform = graspgen.level(camera)
    table = np.abs(world[:, 2]) < 0.015  # the synthetic table's top is z = 0 (noisy)
    assert abs(np.mean(levelled[table, 2])) < 0.001
    assert graspgen.transform_points(transform, np.zeros((1, 3)))[0, 2] == pytest.approx(
        0.8, abs=0.01
    )
    # heights above the table are the world's: the levelled frame differs by a turn about z
    np.testing.assert_allclose(levelled[:, 2], world[:, 2], atol=0.003)
    np.testing.assert_allclose(transform[:3, :3] @ transform[:3, :3].T, np.eye(3), atol=1e-9)


def test_a_grasp_planned_levelled_and_carried_back_is_the_world_grasp(oblique_view):
    box, world, camera, camera_to_world = oblique_view
    expected = graspgen.plan(world, "denoun")
    levelled, transform = graspgen.level(camera)
    in_camera = graspgen.plan(levelled, "denoun").transformed(np.linalg.inv(transform))
    back_in_world = in_camera.transformed(camera_to_world)
    assert back_in_world.kind == expected.kind == "top"
    np.testing.assert_allclose(back_in_world.centroid, expected.centroid, atol=0.004)
    np.testing.assert_allclose(back_in_world.approach, expected.approach, atol=0.01)
    assert abs(back_in_world.closing @ expected.closing) > 0.999  # the same axis, either sign
    assert np.linalg.norm(back_in_world.fingertip[:2] - box.centre[:2]) < 0.01


def test_pose_matrix_matches_a_known_rotation():
    half = np.radians(90) / 2  # 90 degrees about z
    pose = graspgen.pose_matrix((1.0, 2.0, 3.0), (np.cos(half), 0.0, 0.0, np.sin(half)))
    np.testing.assert_allclose(pose[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 3], [1, 2, 3])
    with pytest.raises(graspgen.ConfigError, match="non-zero quaternion"):
        graspgen.pose_matrix((0, 0, 0), (0, 0, 0, 0))


def test_plan_in_the_camera_frame_of_a_real_kinect_scene_lands_on_an_object(kinect_scene, capsys):
    from eval.cli import main

    assert main(["plan", str(kinect_scene), "--frame", "camera"]) == 0
    grasp = json.loads(capsys.readouterr().out)
    assert grasp["frame"] == "camera"
    points = graspgen.load_cloud(kinect_scene)
    centroid = np.array(grasp["centroid"])
    _, transform = graspgen.level(points)
    heights = graspgen.transform_points(transform, points)[:, 2]
    near = np.linalg.norm(points - centroid, axis=1) < 0.06  # the object's points around it
    assert near.sum() > 200
    assert np.percentile(heights[near], 10) > 0.02  # an object standing on the table, not it
    assert 0.03 < grasp["width"] < 0.11
    # the centroid sits inside the object's horizontal extent in the camera's view
    levelled_centroid = graspgen.transform_points(transform, centroid[None])[0]
    assert 0.02 < levelled_centroid[2] < heights[near].max()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"pregrasp": np.array([0.0, np.inf, 0.0])}, "pregrasp must be 3 finite numbers"),
        ({"centroid": np.zeros(2)}, "centroid must be 3 finite numbers"),
        ({"rotation": 2 * np.eye(3)}, "rotation is not orthonormal"),
        ({"rotation": np.diag([1.0, 1.0, -1.0])}, "a reflection (det -1)"),
        ({"rotation": np.eye(4)}, "a finite 3 x 3 matrix, got shape (4, 4)"),
        ({"kind": "diagonal"}, "kind must be one of top, side, other, got 'diagonal'"),
        ({"width": np.inf}, "width must be a finite number, 0 or more, got inf"),
        ({"finger_length": -0.1}, "finger_length must be a finite number, 0 or more"),
        ({"finger_length": "0.1"}, "finger_length must be a number, got '0.1'"),
    ],
)
def test_a_grasp_no_gripper_can_take_is_refused_naming_its_field(change, message):
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    grasp = graspgen.Grasp(
        "other", "test", np.zeros(3), np.ones(3), quarter, np.zeros(3), 0.05, 0.1, False
    )
    grasp.checked()  # a rotation and three finite points: takeable
    with pytest.raises(ValueError, match=re.escape(message)):
        dataclasses.replace(grasp, **change).checked()


def test_a_grasp_given_as_lists_is_checked_into_float_arrays():
    grasp = graspgen.Grasp(
        "top", "test", [0, 0, 1], [0, 0, 2], np.eye(3).tolist(), (0, 0, 0.9), 0.05, 0.1, False
    ).checked()
    for name in ("position", "pregrasp", "rotation", "centroid"):
        assert isinstance(getattr(grasp, name), np.ndarray) and getattr(grasp, name).dtype == float
    np.testing.assert_allclose(grasp.fingertip, [0, 0, 1.1])  # array arithmetic works
