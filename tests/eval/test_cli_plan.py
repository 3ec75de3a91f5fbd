"""``graspeval plan``: JSON out for a good cloud, one line and exit code 2 for bad input."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

import graspgen
from eval.cli import main
from tests.graspgen.synthetic import scene_points, standing

CROP_FLAG = ["--crop", "0.15,-0.3,-0.05,0.75,0.3,0.5"]


@pytest.fixture(scope="module")
def standing_cloud(tmp_path_factory):
    path = tmp_path_factory.mktemp("clouds") / "standing.ply"
    graspgen.save_ply(path, scene_points([standing("cylinder", (0.03, 0.1), (0.45, 0.05), 0.0)]))
    return path


def test_plan_prints_the_chosen_grasp(standing_cloud, capsys):
    assert main(["plan", str(standing_cloud), *CROP_FLAG]) == 0
    grasp = json.loads(capsys.readouterr().out)
    assert grasp["kind"] == "side" and grasp["method"] == "denoun"
    assert grasp["fingertip"][2] == pytest.approx(0.1, abs=0.005)
    assert len(grasp["euler_rad"]) == 3


def test_plan_all_and_flags_reach_the_config(standing_cloud, capsys):
    assert (
        main(["plan", str(standing_cloud), *CROP_FLAG, "--all", "--pregrasp-distance", "0.3"]) == 0
    )
    grasps = json.loads(capsys.readouterr().out)
    assert [g["kind"] for g in grasps] == ["side", "top"]
    assert main(["plan", str(standing_cloud), *CROP_FLAG, "--all", "--h", "0.3"]) == 0  # run's name
    assert json.loads(capsys.readouterr().out) == grasps
    for g in grasps:
        offset = np.subtract(g["fingertip"], g["pregrasp"])
        assert np.linalg.norm(offset) == pytest.approx(0.3)


def test_suzuki_method_flag(standing_cloud, capsys):
    assert main(["plan", str(standing_cloud), *CROP_FLAG, "--method", "suzuki"]) == 0
    assert json.loads(capsys.readouterr().out)["kind"] == "top"


def test_a_plug_in_drawing_from_the_global_random_state_plans_the_same_for_the_same_seed(
    standing_cloud, capsys
):
    states = iter(range(3))

    def planned(*seed: str) -> list[float]:
        np.random.seed(next(states))  # another global state before each call
        args = ["plan", str(standing_cloud), *CROP_FLAG, *seed]
        assert main([*args, "--method", "tests.eval.plugins:global_draws"]) == 0
        return json.loads(capsys.readouterr().out)["position"]

    assert planned() == planned() != planned("--seed", "1")


def test_a_camera_pose_file_moves_a_camera_frame_cloud_into_the_world(standing_cloud, capsys):
    """The cloud seen from a camera 0.6 m up, turned 90 degrees about z, plans to the grasp of
    the world cloud once its pose is given, as a file or as X,Y,Z,QW,QX,QY,QZ (its x negative,
    so the value starts with a minus sign)."""
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    camera_to_world[:3, 3] = [-0.2, -0.1, 0.6]
    world = graspgen.load_cloud(standing_cloud)
    seen = standing_cloud.parent / "seen.ply"
    graspgen.save_ply(seen, graspgen.transform_points(np.linalg.inv(camera_to_world), world))
    np.savetxt(standing_cloud.parent / "camera.txt", camera_to_world)
    assert main(["plan", str(standing_cloud), *CROP_FLAG]) == 0
    expected = json.loads(capsys.readouterr().out)
    camera_file = str(standing_cloud.parent / "camera.txt")
    assert main(["plan", str(seen), *CROP_FLAG, "--camera-pose", camera_file]) == 0
    grasp = json.loads(capsys.readouterr().out)
    assert grasp["frame"] == "world" and grasp["kind"] == expected["kind"]
    assert grasp["position"] == pytest.approx(expected["position"], abs=1e-6)  # float32 PLY
    half_turn = f"{np.sqrt(0.5):.9f}"  # the quaternion of 90 degrees about z
    pose = f"-0.2,-0.1,0.6,{half_turn},0,0,{half_turn}"
    assert main(["plan", str(seen), *CROP_FLAG, "--camera-pose", pose]) == 0
    assert json.loads(capsys.readouterr().out)["position"] == pytest.approx(
        expected["position"], abs=1e-6
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plan", "/nonexistent/cloud.ply"], "no such file"),
        (["plan", "{cloud}", "--crop", "1,1,1,0,0,0"], "exceeds max"),
        (["plan", "{cloud}", "--crop", "1,2,3"], "needs 6 comma-separated numbers"),
        (["plan", "{cloud}", "--axis-rule", "up"], "axis_rule must be one of"),
        (["plan", "{cloud}", "--plane-threshold", "abc"], "must be a number"),
        (["plan", "{cloud}", "--method", "magic"], "unknown planner 'magic'"),
        (
            ["plan", "{cloud}", "--crop", "5,5,5,6,6,6"],
            "box (5, 5, 5) to (6, 6, 6); widen it, or crop nothing (--crop none",
        ),
        (["plan", "{folder}"], "a folder; give one cloud file"),
        (
            ["plan", "{cloud}", "--method", "tests.eval.plugins:broken"],
            "planner 'tests.eval.plugins:broken' (module) raised RuntimeError: index out of range "
            "in my network",
        ),
        (
            ["plan", "{cloud}", "--method", "tests.eval.plugins:not_a_grasp"],
            "raised TypeError: returned dict, not a graspgen.Grasp",
        ),
        (["plan", "{cloud}", "--method", ":"], "planner ':': write package.module:function"),
        (["plan", "{cloud}", "--seed", "-1"], "seed must be 0 or more"),
        (["plan", "{cloud}", "--plane-threshold", "inf"], "plane_threshold must be a finite"),
        (["plan", "{cloud}", "--robot-position", "nan,0,0"], "robot_position must be a finite"),
        (["plan", "{cloud}", "--camera-pose", "/nonexistent/pose.npy"], "no such file"),
        (["plan", "{cloud}", "--camera-pose", "1,2,3"], "needs 7 numbers"),
        (["plan", "{cloud}", "--camera-pose", "{folder}/sheared.txt"], "not a rigid transform"),
        (["plan", "{cloud}", "--he", "0.3"], "plan: error: unrecognized arguments: --he 0.3"),
        (["plan", "{cloud}", "--pregrasp", "0.3"], "unrecognized arguments: --pregrasp"),
    ],
)
def test_bad_input_gives_one_line_and_exit_code_2(standing_cloud, capsys, args, message):
    sheared = np.eye(4)
    sheared[0, 1] = 0.5
    np.savetxt(standing_cloud.parent / "sheared.txt", sheared)
    args = [a.format(cloud=standing_cloud, folder=standing_cloud.parent) for a in args]
    with pytest.raises(SystemExit) as exit_info:
        raise SystemExit(main(args))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_plug_in_calling_sys_exit_is_one_line_after_its_own_output(standing_cloud, capsys):
    method = "tests.eval.plugins:exits"
    assert main(["plan", str(standing_cloud), "--method", method]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("usage: my_planner")  # the plug-in's own parser's
    assert err[-1].endswith(f"planner {method!r} (module) raised SystemExit: sys.exit(2)")


def test_console_script_is_installed(standing_cloud):
    exe = shutil.which("graspeval")
    assert exe is not None, "pip install -e . puts graspeval on PATH"
    done = subprocess.run(
        [exe, "plan", str(standing_cloud), *CROP_FLAG], capture_output=True, text=True
    )
    assert done.returncode == 0 and json.loads(done.stdout)["kind"] == "side"
    bad = subprocess.run([exe, "plan", "missing.pcd"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.strip().endswith("no such file")


def test_version_names_the_installed_package(capsys):
    from importlib import metadata

    from eval.cli import main

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"graspeval {metadata.version('graspeval')}"
