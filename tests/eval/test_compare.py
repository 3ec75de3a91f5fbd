"""graspeval compare on hand-built runs whose plans, outcomes and rates are known."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from eval.cli import EXIT_USER_ERROR, main
from eval.errors import CompareError
from eval.reports.compare import compare_runs, markdown

NONE = math.nan


def _write(folder: Path, rows: list[tuple]) -> Path:
    """rows: (trial, method, outcome, grasp_kind, grasp_x); the other grasp fields fixed."""
    frame = pd.DataFrame(rows, columns=["trial", "method", "outcome", "grasp_kind", "grasp_x"])
    frame["object"] = "tube"
    frame["pose"], frame["rep"], frame["seed"] = 0, frame["trial"], 100 + frame["trial"]
    no_grasp = frame["grasp_kind"].isna()
    for column in ("grasp_y", "grasp_z", "theta_x", "theta_y", "theta_z", "width"):
        frame[column] = 0.05
        frame.loc[no_grasp, column] = NONE
    folder.mkdir()
    frame.to_parquet(folder / "trials.parquet")
    return folder


@pytest.fixture
def runs(tmp_path: Path) -> tuple[Path, Path]:
    reference = _write(
        tmp_path / "a",
        [
            (0, "denoun", "success", "top", 0.1),
            (1, "denoun", "success", "top", 0.1),
            (2, "denoun", "dropped", "side", 0.2),
            (3, "denoun", "no_grasp", None, NONE),
            *[(t, "suzuki", "success", "top", 0.3) for t in range(3)],
        ],
    )
    other = _write(
        tmp_path / "b",
        [
            (0, "denoun", "success", "top", 0.1),
            (1, "denoun", "dropped", "top", 0.1),  # same grasp, physics differs
            (2, "denoun", "success", "side", 0.201),  # a grasp 1 mm away
            (3, "denoun", "no_grasp", None, NONE),
            *[(t, "suzuki", "dropped", "top", 0.3) for t in range(3)],
            (9, "suzuki", "success", "top", 0.3),  # only in B
        ],
    )
    return reference, other


def test_rows_are_matched_by_their_trial_and_method_and_plans_told_apart(runs):
    comparison = compare_runs(*runs)
    assert comparison["rows"] == 7
    assert (comparison["only_in_a"], comparison["only_in_b"]) == (0, 1)
    assert comparison["same_plan"] == 6  # all but trial 2's moved grasp; no grasp equals no grasp
    assert comparison["same_outcome"] == 2  # trials 0 and 3 of denoun
    assert comparison["same_outcome_of_same_plan"] == 2
    assert comparison["changes"] == {"success -> dropped": 4, "dropped -> success": 1}


def test_success_rates_and_paired_and_unpaired_tests_per_method_and_object(runs):
    comparison = compare_runs(*runs)
    denoun = comparison["per_method"]["denoun"]
    assert (denoun["n"], denoun["a"]["count"], denoun["b"]["count"]) == (4, 2, 2)
    assert (denoun["only_a"], denoun["only_b"]) == (1, 1)  # trial 1 lost, trial 2 won
    assert denoun["mcnemar_p"] == pytest.approx(1.0) and denoun["fisher_p"] == pytest.approx(1.0)
    suzuki = comparison["per_object"]["tube/suzuki"]
    assert (suzuki["a"]["rate"], suzuki["b"]["rate"]) == (1.0, 0.0)
    # paired: 3 trials succeeded in A only, none in B only: 2 * P(X <= 0 | n = 3) = 0.25
    assert suzuki["mcnemar_p"] == pytest.approx(0.25)
    # as if independent, 3 of 3 against 0 of 3: two-sided hypergeometric p = 2 / C(6, 3)
    assert suzuki["fisher_p"] == pytest.approx(0.1)


def test_cli_prints_the_table_and_writes_json(runs, tmp_path, capsys):
    out = tmp_path / "made" / "comparison.json"  # its folder made
    assert main(["compare", str(runs[0]), str(runs[1]), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "same grasp: 6 of 7" in printed
    assert "| tube/suzuki | 3 | 100.0% [44–100] | 0.0% [0–56] | 0.25 (3 / 0) | 0.1 |" in printed
    assert out.is_file()


@pytest.mark.parametrize(
    ("where", "why"),
    [
        ("{folder}", "cannot write it (Is a directory)"),
        ("{folder}/trials.parquet/c.json", "{folder}/trials.parquet is a file, not a folder"),
    ],
)
def test_a_json_file_that_cannot_be_written_is_a_one_line_error(runs, capsys, where, why):
    where, why = where.format(folder=runs[0]), why.format(folder=runs[0])
    assert main(["compare", str(runs[0]), str(runs[1]), "--json", where]) == EXIT_USER_ERROR
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"--json {where}: {why}" in error


def test_a_folder_without_a_run_is_a_one_line_error(runs, tmp_path, capsys):
    assert main(["compare", str(runs[0]), str(tmp_path)]) == EXIT_USER_ERROR
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "no trials.parquet" in error
    assert "written by graspeval run or sweep" in error


@pytest.mark.parametrize("command", ["compare", "report", "show"])
@pytest.mark.parametrize(
    ("given", "said"), [(None, "(no such folder)"), ("", "(a file, not a folder)")]
)
def test_a_mistyped_folder_is_said_to_be_missing(runs, tmp_path, capsys, command, given, said):
    missing = tmp_path / "no_such_run"
    if given is not None:
        missing.write_text(given)  # a run's file named for its folder
    args = {"compare": [str(runs[0]), str(missing)], "show": [str(missing), "--trial", "0"]}
    assert main([command, *args.get(command, [str(missing)])]) == EXIT_USER_ERROR
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith(f"graspeval {command}: error: {missing}: ")
    assert "trials.parquet" in error and said in error


@pytest.mark.parametrize("command", ["compare", "report", "show"])
def test_a_damaged_trials_file_is_a_one_line_error(runs, capsys, command):
    damaged = runs[1] / "trials.parquet"
    damaged.write_bytes(damaged.read_bytes()[:100])  # a copy cut short
    _manifest(runs[1])
    args = {"compare": [str(runs[0]), str(runs[1])], "show": [str(runs[1]), "--trial", "0"]}
    assert main([command, *args.get(command, [str(runs[1])])]) == EXIT_USER_ERROR
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"{damaged}: cannot read it as Parquet" in error


@pytest.mark.parametrize(
    ("content", "message"), [("{bad", "cannot read it"), ("[1]", "not what graspeval writes")]
)
def test_a_damaged_manifest_is_a_one_line_error(runs, capsys, content, message):
    (runs[1] / "manifest.json").write_text(content)
    assert main(["compare", str(runs[0]), str(runs[1])]) == EXIT_USER_ERROR
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"manifest.json: {message}" in error


def _manifest(folder: Path, **config) -> None:
    fields = {"objects": ["tube"], "seed": 0, "backend": "cpu", "workers": 0, "out": None}
    (folder / "manifest.json").write_text(json.dumps({"config": {**fields, **config}}))


def test_runs_of_other_trials_are_refused_in_one_line(runs, capsys):
    _manifest(runs[0])
    _manifest(runs[1], objects=["screwdriver"], seed=4)
    assert main(["compare", str(runs[0]), str(runs[1])]) == EXIT_USER_ERROR
    error = capsys.readouterr().err
    assert (
        error.count("\n") == 1
        and "not runs of the same trials: they differ in objects, seed" in error
    )


def test_runs_that_differ_only_in_how_they_ran_are_compared(runs):
    _manifest(runs[0], backend="cpu", workers=2)
    _manifest(runs[1], backend="mjx", mjx_impl="warp", workers=15, out="elsewhere")
    assert compare_runs(*runs)["rows"] == 7


def test_rows_of_other_objects_share_no_trial(tmp_path):
    a = _write(tmp_path / "a", [(0, "denoun", "success", "top", 0.1)])
    b = _write(tmp_path / "b", [(0, "denoun", "success", "top", 0.1)])
    frame = pd.read_parquet(b / "trials.parquet").assign(object="screwdriver")
    frame.to_parquet(b / "trials.parquet")
    with pytest.raises(CompareError, match="share no trial"):
        compare_runs(a, b)


def _sweep(folder: Path, grid: dict, outcomes: list[str]) -> Path:
    """A sweep folder: two points of the same trial, its outcome at each point."""
    rows = [(0, "denoun", outcome, "top", 0.1) for outcome in outcomes]
    _write(folder, rows)
    frame = pd.read_parquet(folder / "trials.parquet").assign(point=range(len(outcomes)))
    frame.to_parquet(folder / "trials.parquet")
    (folder / "sweep.json").write_text(json.dumps({"config": {"seed": 0}, "grid": grid}))
    return folder


def test_two_sweeps_of_one_grid_are_compared_point_by_point(tmp_path):
    grid = {"h": [0.2, 0.3]}
    a = _sweep(tmp_path / "a", grid, ["success", "dropped"])
    b = _sweep(tmp_path / "b", grid, ["success", "success"])
    comparison = compare_runs(a, b)
    assert comparison["rows"] == 2 and comparison["changes"] == {"dropped -> success": 1}


def test_a_sweep_against_a_run_or_another_grid_is_refused(tmp_path, runs):
    a = _sweep(tmp_path / "s1", {"h": [0.2, 0.3]}, ["success", "dropped"])
    b = _sweep(tmp_path / "s2", {"h": [0.2, 0.25]}, ["success", "dropped"])
    _manifest(runs[0])
    with pytest.raises(CompareError, match="is a sweep and the other a run"):
        compare_runs(a, runs[0])
    with pytest.raises(CompareError, match=r"sweep different grids: h=0\.2,0\.3 and h=0\.2,0\.25$"):
        compare_runs(a, b)


CPU_HOST = {"platform": "Linux-x86_64", "cpu": "Intel(R) Xeon(R) Processor", "cores": 16}


def _timed(folder: Path, backend: dict, machine: dict = CPU_HOST, **record) -> None:
    """A manifest of a run of the fixture's trials that took the milestones in ``record``."""
    config = {"objects": ["tube"], "seed": 0, "backend": backend["name"]}
    manifest = {"config": config, "backend": backend, "machine": machine, **record}
    (folder / "manifest.json").write_text(json.dumps(manifest))


POOL = {
    "name": "mjx", "device": "cuda:0", "device_kind": "NVIDIA H100 80GB HBM3",
    "trial_steps": 600, "pool_seconds": 1.5, "world_steps_per_trial_step": 1.07,
    "world_steps_per_second": 428, "gpu_busy": 0.84,
}  # fmt: skip


def test_runs_timed_on_one_host_are_set_side_by_side(runs):
    _timed(runs[0], {"name": "cpu"}, milestones={"all trials planned": 2.0, "physics done": 3.5})
    _timed(
        runs[1], POOL, resumed_rows=2, milestones={"all trials planned": 0.8, "physics done": 1.2}
    )
    speed = compare_runs(*runs)["speed"]
    # A: its 7 rows in 3.5 s, planned in 2.0; B: 8 rows, 2 of them resumed, in 1.2 s
    assert speed["a"]["rows_per_second"] == 2.0 and speed["a"]["planned_rows_per_second"] == 3.5
    assert speed["b"]["rows"] == 6 and speed["b"]["rows_per_second"] == 5.0
    assert speed["b"]["trial_steps_per_second"] == 400  # 600 trial steps in the pool's 1.5 s
    assert speed["b"]["device"] == "NVIDIA H100 80GB HBM3" and speed["b"]["gpu_busy"] == 0.84
    assert speed["b_over_a"] == 2.5 and speed["same_host"]
    printed = markdown(compare_runs(*runs))
    assert (
        "| B | mjx | NVIDIA H100 80GB HBM3 | 6 | 1.2 | 5.0 | 7.5 | 1.07 | 428 | 400 | 0.84 |"
        in printed
    )
    assert "B simulated 2.5x A's rows a second, on one kind of host (Intel(R) Xeon(R)" in printed


def test_runs_timed_on_other_hosts_are_said_to_be_so(runs):
    _timed(runs[0], {"name": "cpu"}, milestones={"physics done": 3.5})
    _timed(runs[1], POOL, {**CPU_HOST, "cores": 2}, milestones={"physics done": 1.0})
    comparison = compare_runs(*runs)
    assert not comparison["speed"]["same_host"]
    assert "on different hosts: not the backends' ratio alone" in markdown(comparison)


def test_runs_without_milestones_are_compared_without_speeds(runs):
    _timed(runs[0], {"name": "cpu"}, milestones={"physics done": 3.5})
    _timed(runs[1], POOL)  # a manifest from before the milestones
    comparison = compare_runs(*runs)
    assert comparison["speed"] is None and "## Speed" not in markdown(comparison)


def test_a_sweeps_speed_counts_the_rows_of_the_points_it_ran(tmp_path):
    grid = {"h": [0.2, 0.3]}
    a = _sweep(tmp_path / "a", grid, ["success", "dropped"])
    b = _sweep(tmp_path / "b", grid, ["success", "success"])
    done = {"physics done": 2.0}
    _timed(a, {"name": "cpu"}, milestones=done, points=[{"point": 0}, {"point": 1}])
    # b resumed: point 0 was written before, point 1 ran with none of its rows resumed
    _timed(b, POOL, milestones=done, points=[{"point": 1, "resumed_rows": 0}])
    speed = compare_runs(a, b)["speed"]
    assert (speed["a"]["rows"], speed["b"]["rows"]) == (2, 1) and speed["b_over_a"] == 0.5
