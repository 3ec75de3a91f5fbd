"""The planner on rendered views of every built-in, lying and standing."""

from __future__ import annotations

import numpy as np
import pytest

import graspgen
from eval.trial.noise import KinectV2Noise
from eval.trial.render import DepthCamera
from mjcf import library, poses, scene

CASES = [
    (name, pose.index)
    for name in sorted(library.BUILTINS)
    for pose in poses.stable_poses(library.resolve(name), 2)
]


@pytest.mark.parametrize(("name", "pose_index"), CASES)
@pytest.mark.parametrize("noisy", [False, True])
def test_rendered_views_get_a_grasp_around_the_object_centre(name, pose_index, noisy):
    asset = library.resolve(name)
    pose = poses.stable_poses(asset, 2)[pose_index]
    built = scene.build_scene(asset)
    data = built.home_data()
    built.place_object(data, pose, (0.66, 0.12), 0.6)  # off the camera axis, as most are
    reflectivity = (asset.reflectivity, built.cell.table_reflectivity)
    with DepthCamera(built.model, reflectivity=reflectivity) as camera:
        points = camera.view(data, KinectV2Noise() if noisy else None, seed=pose_index).points
    config = graspgen.GraspConfig(crop=built.cell.workspace)
    grasp = graspgen.plan(points, "denoun", config)

    rested = np.vstack(asset.hulls) @ data.body(scene.OBJECT).xmat.reshape(3, 3).T
    height = float(np.ptp(rested[:, 2]))
    footprint = float(np.max(np.ptp(rested[:, :2], axis=0)))
    if abs(height / footprint - 1.0) > 0.2:  # clearly standing or lying: the kind is certain
        assert grasp.kind == ("side" if height > footprint else "top")
    centre = data.body(scene.OBJECT).xpos
    # the fingertips close around the object's middle: near its axis, in the middle half of its
    # height (a standing screwdriver's 6 mm shaft is nearly invisible from 1.7 m)
    tip_height = grasp.fingertip[2] - built.cell.table_top
    assert 0.25 * height <= tip_height <= 0.75 * height
    assert np.linalg.norm(grasp.fingertip[:2] - centre[:2]) < 0.02
