"""Every bad input raises a GraspError subclass whose message says what was wrong."""

from __future__ import annotations

import re

import numpy as np
import pytest

import graspgen
from tests.graspgen.synthetic import lying, scene_points

TABLE_ONLY = scene_points([])
CROPPED = graspgen.GraspConfig(crop=((0.15, -0.3, -0.05), (0.75, 0.3, 0.5)))


def test_errors_are_value_errors():
    assert issubclass(graspgen.GraspError, ValueError)


@pytest.mark.parametrize(
    ("points", "error", "message"),
    [
        (np.zeros((10, 2)), graspgen.InvalidCloudError, r"shape \(N, 3\)"),
        (np.zeros(9), graspgen.InvalidCloudError, "shape"),
        ("not a cloud", graspgen.InvalidCloudError, "numeric"),
        (TABLE_ONLY + 1j, graspgen.InvalidCloudError, r"complex values \(complex128\)"),
        (np.full((100, 3), np.nan), graspgen.InvalidCloudError, "all 100 points are NaN"),
        (np.zeros((4, 3)), graspgen.InsufficientPointsError, "4 finite points"),
        (np.zeros((0, 3)), graspgen.InsufficientPointsError, "0 finite points"),
        (TABLE_ONLY, graspgen.NoObjectError, "above the plane"),
    ],
)
def test_bad_clouds_are_refused(points, error, message):
    with pytest.raises(error, match=message):
        graspgen.plan(points, config=CROPPED)


def test_without_a_crop_the_table_above_the_floor_is_the_object():
    grasp = graspgen.plan(TABLE_ONLY)  # the floor is the dominant plane
    assert grasp.width > 0.5 and not grasp.feasible


def test_all_nan_cloud_is_named_even_with_a_crop():
    config = graspgen.GraspConfig(crop=((0, 0, 0), (1, 1, 1)))
    with pytest.raises(graspgen.InvalidCloudError, match="NaN"):
        graspgen.plan(np.full((50, 3), np.nan), config=config)


def test_no_plane_is_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(graspgen.NoPlaneError):
        graspgen.plan(
            rng.uniform(-1, 1, (5000, 3)), config=graspgen.GraspConfig(plane_threshold=1e-4)
        )


def test_crop_box_with_min_above_max_is_refused():
    with pytest.raises(graspgen.ConfigError, match="exceeds max"):
        graspgen.GraspConfig(crop=((0, 0, 1), (1, 1, 0)))


def test_crop_that_removes_everything_is_refused():
    config = graspgen.GraspConfig(crop=((5, 5, 5), (6, 6, 6)))
    with pytest.raises(graspgen.InsufficientPointsError, match="inside the crop box"):
        graspgen.plan(
            scene_points([lying("box", (0.05, 0.03, 0.02), (0.45, 0.0), 0.0)]), config=config
        )


def test_object_smaller_than_the_minimum_cluster_is_refused():
    view = scene_points([lying("box", (0.004, 0.004, 0.02), (0.45, 0.0), 0.0)])
    with pytest.raises(graspgen.NoObjectError):
        graspgen.plan(view, config=CROPPED.replace(min_object_points=500))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"plane_threshold": 0.0}, "plane_threshold must be positive"),
        ({"pregrasp_distance": 0.05}, "pregrasp_distance"),
        ({"axis_rule": "sideways"}, "axis_rule"),
        ({"voxel_size": -1.0}, "voxel_size"),
        ({"crop": ((0, 0), (1, 1))}, "crop must be"),
        ({"round_ratio": 2.0}, "round_ratio"),
        ({"seed": -1}, "seed must be 0 or more"),
        ({"robot_position": (float("nan"), 0.0, 0.0)}, "robot_position needs 3 finite"),
        ({"robot_position": ("a", "b", "c")}, "robot_position needs 3 finite"),
        ({"pregrasp_distance": "0.3"}, "pregrasp_distance must be a number, got '0.3'"),
        ({"pregrasp_distance": None}, "pregrasp_distance must be a number, got None"),
        ({"voxel_size": "fine"}, "voxel_size must be a number or None, got 'fine'"),
        ({"ransac_iterations": 2.5}, "ransac_iterations must be an integer, got 2.5"),
        ({"seed": True}, "seed must be an integer, got True"),
        ({"centroid_correction": "no"}, "centroid_correction must be true or false"),
        ({"plane_threshold": float("inf")}, "plane_threshold must be a finite number"),
    ],
)
def test_bad_parameters_are_refused(changes, message):
    with pytest.raises(graspgen.ConfigError, match=message):
        graspgen.GraspConfig(**changes)


@pytest.mark.parametrize(
    ("arguments", "error", "message"),
    [
        ({"config": {"pregrasp_distance": 0.3}}, graspgen.ConfigError, "GraspConfig(**values)"),
        ({"method": None}, graspgen.UnknownPlannerError, "a name or a planner function, not"),
        ({"method": 3}, graspgen.UnknownPlannerError, "not int 3"),
    ],
)
def test_plan_refuses_a_config_or_method_of_another_kind(arguments, error, message):
    view = scene_points([lying("box", (0.05, 0.03, 0.02), (0.45, 0.0), 0.0)])
    with pytest.raises(error, match=re.escape(message)):
        graspgen.plan(view, **arguments)


def test_parameters_are_held_as_their_fields_types():
    config = graspgen.GraspConfig(
        ransac_iterations=np.int64(64),
        pregrasp_distance=1,
        voxel_size=np.float32(0.5),
        centroid_correction=np.bool_(False),
        robot_position=np.array([1, 0, 0]),
    )
    assert type(config.ransac_iterations) is int and config.ransac_iterations == 64
    assert type(config.pregrasp_distance) is float and config.pregrasp_distance == 1.0
    assert type(config.voxel_size) is float and config.voxel_size == 0.5
    assert config.centroid_correction is False
    assert config.robot_position == (1.0, 0.0, 0.0)
    assert config.replace(voxel_size=None).voxel_size is None


def test_unknown_method_is_refused_with_the_names_available():
    with pytest.raises(
        graspgen.UnknownPlannerError, match=r"unknown planner 'magic'.*denoun, suzuki"
    ):
        graspgen.plan(TABLE_ONLY, method="magic", config=CROPPED)
