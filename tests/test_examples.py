"""The example planner in examples/: on views of known geometry, and run through the CLI as a
user would run it (from the repository root, named package.module:function)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import graspgen
from examples.antipodal import plan
from tests.eval.test_planners import install_entry_point
from tests.graspgen.synthetic import lying, scene_points

ROOT = Path(__file__).resolve().parents[1]
CONFIG = graspgen.GraspConfig(crop=((0.15, -0.3, -0.05), (0.75, 0.3, 0.5)))


@pytest.mark.parametrize("yaw", [0.0, 0.7, -1.2])
def test_antipodal_sampler_closes_across_a_lying_box(yaw):
    box = lying("box", (0.09, 0.03, 0.025), (0.45, 0.02), yaw)  # 18 x 6 x 5 cm
    points = scene_points([box], noise_seed=3)
    grasp = plan(points, CONFIG.replace(seed=4))
    long_axis = box.rotation[:, 0]
    assert grasp.kind == "top"
    np.testing.assert_allclose(grasp.approach, [0, 0, -1], atol=0.02)
    assert abs(grasp.closing @ long_axis) < np.sin(np.radians(15))
    assert abs(grasp.width - 0.06) < 0.012
    assert np.linalg.norm(grasp.fingertip[:2] - box.centre[:2]) < 0.03
    assert 0.0 < grasp.fingertip[2] < 0.05  # between the table and the box's top
    assert plan(points, CONFIG.replace(seed=4)).to_dict() == grasp.to_dict()  # seeded


def test_antipodal_sampler_refuses_an_object_wider_than_the_gripper():
    box = lying("box", (0.12, 0.10, 0.02), (0.45, 0.0), 0.3)  # 24 x 20 cm
    with pytest.raises(graspgen.GraspError, match="antipodal"):
        plan(scene_points([box]), CONFIG)


def test_the_example_and_an_installed_plug_in_run_beside_denoun_in_worker_processes(tmp_path):
    """As a user runs it: the console script (no current folder on sys.path), the example named
    from the repository root, a plug-in installed through the entry-point group (here a
    distribution whose entry point names the built-in planner), both resolved in every worker
    process (9 trials: two shards, two workers)."""
    site = tmp_path / "site"
    install_entry_point(site, "lab_denoun", "graspgen.planner:denoun")
    out = tmp_path / "run"
    command = [
        sys.executable, "-c", "import sys; from eval.cli import main; sys.exit(main())",
        "run", "--methods", "denoun,examples.antipodal:plan,lab_denoun", "--objects", "tube",
        "--poses", "1", "--reps", "9", "--workers", "2", "--out", str(out),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONSAFEPATH": "1", "PYTHONPATH": str(site)}
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    rows = pd.read_parquet(out / "trials.parquet")
    assert rows["method"].tolist() == ["denoun", "examples.antipodal:plan", "lab_denoun"] * 9
    mine = rows[rows["method"] == "examples.antipodal:plan"]
    assert not mine["planner_error"].any()
    assert set(mine["grasp_kind"].dropna()) == {"top"}
    ours = rows[rows["method"] == "denoun"].reset_index(drop=True)
    installed = rows[rows["method"] == "lab_denoun"].reset_index(drop=True)
    for column in ("outcome", "grasp_x", "grasp_kind"):
        pd.testing.assert_series_equal(installed[column], ours[column])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["planners"]["examples.antipodal:plan"] == {
        "target": "examples.antipodal:plan",
        "source": "module",
        "version": None,
    }
    assert manifest["planners"]["lab_denoun"] == {
        "target": "graspgen.planner:denoun",
        "source": "entry point of userplanners",
        "version": manifest["versions"]["graspeval"],
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["methods"]["examples.antipodal:plan"]["n"] == 9
