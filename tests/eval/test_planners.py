"""Planners named three ways (built-in, module:function, entry point), through the CLI and the
Python API, and what a failing plug-in does to a run."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import eval
import graspgen
from eval.cli import EXIT_USER_ERROR, main
from eval.errors import EvalError, RunConfigError

SMALL = ["--objects", "tube", "--poses", "1", "--reps", "2", "--seed", "3"]


def _rows(folder) -> pd.DataFrame:
    return pd.read_parquet(folder / "trials.parquet")


def test_a_planner_raising_on_every_view_ends_its_trials_not_the_run(tmp_path, capfd):
    out = tmp_path / "run"
    methods = ["--methods", "denoun,tests.eval.plugins:broken", "--workers", "1"]
    code = main(["run", *SMALL, *methods, "--out", str(out)])
    assert code == 0
    rows = _rows(out)
    mine = rows[rows["method"] == "tests.eval.plugins:broken"]
    assert len(mine) == 2 and (mine["outcome"] == "no_grasp").all() and mine["planner_error"].all()
    assert set(mine["detail"]) == {"RuntimeError: index out of range in my network"}
    assert not rows.loc[rows["method"] == "denoun", "planner_error"].any()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["planner_errors"] == {"tests.eval.plugins:broken": 2}
    warnings = [line for line in capfd.readouterr().err.splitlines() if "failed on" in line]
    assert warnings == [
        "graspeval: planner tests.eval.plugins:broken failed on 2 of 2 views, recorded as "
        "no_grasp (first: RuntimeError: index out of range in my network)"
    ]


def test_a_planner_calling_sys_exit_ends_its_trials_not_the_run(capfd):
    result = eval.evaluate(objects="tube", poses=1, reps=2, methods=("tests.eval.plugins:exits",))
    rows = result.trials
    assert (rows["outcome"] == "no_grasp").all() and rows["planner_error"].all()
    assert set(rows["detail"]) == {"SystemExit: sys.exit(2)"}
    assert "my_planner: error: unrecognized arguments" in capfd.readouterr().err  # its own


def test_a_planner_returning_something_else_or_a_grasp_no_gripper_takes_is_a_planner_error():
    methods = ("tests.eval.plugins:not_a_grasp", "tests.eval.plugins:nan_position")
    result = eval.evaluate(objects="tube", poses=1, reps=1, methods=methods, workers=1)
    rows = result.trials.set_index("method")
    assert (rows["outcome"] == "no_grasp").all() and rows["planner_error"].all()
    assert rows["detail"].to_dict() == {  # the NaN grasp was "unreachable: IK ends nan mm"
        methods[0]: "TypeError: returned dict, not a graspgen.Grasp",
        methods[1]: "ValueError: position must be 3 finite numbers, got [nan, 0.0, 0.0]",
    }


def test_a_grasp_given_as_lists_runs_as_the_same_grasp_in_arrays():
    methods = ("denoun", "tests.eval.plugins:as_lists")
    rows = eval.evaluate(objects="tube", poses=1, reps=2, methods=methods, workers=1).trials
    ours, lists = (rows[rows["method"] == m].reset_index(drop=True) for m in methods)
    assert not lists["planner_error"].any()
    columns = ["outcome", "grasp_kind", "grasp_x", "grasp_y", "grasp_z", "theta_z", "detail"]
    pd.testing.assert_frame_equal(ours[columns], lists[columns])


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("nosuch.module:fn", "cannot import nosuch.module"),
        ("tests.eval.plugins:missing", "has no function 'missing'"),
        ("magic", "unknown planner 'magic'; available: denoun, suzuki"),
        (
            "tests.eval.plugins:two_arguments",
            "two_arguments(points, config) cannot be called as planner(points, config, reachable)",
        ),
    ],
)
def test_a_planner_name_that_does_not_resolve_is_one_line_before_any_work(
    name, message, tmp_path, capsys
):
    out = tmp_path / "never"
    assert main(["run", *SMALL, "--methods", name, "--out", str(out)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("module", "message"),
    [
        ("fails_on_import", "failed: RuntimeError: CUDA driver version is insufficient for"),
        ("exits_on_import", "failed: SystemExit: sys.exit(2)"),
    ],
)
def test_a_planner_module_failing_as_it_is_imported_is_one_line_before_any_work(
    module, message, tmp_path, capsys
):
    name = f"tests.eval.{module}:plan"
    out = tmp_path / "never"
    assert main(["run", *SMALL, "--methods", name, "--out", str(out)]) == EXIT_USER_ERROR
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after the module's own output
    assert last.startswith(f"graspeval run: error: methods: planner '{name}': importing ")
    assert message in last
    assert not out.exists()


def test_the_context_carries_the_view_the_cloud_came_from():
    views = ("tests.eval.plugins:seen_views", "tests.eval.plugins:needs_context")
    result = eval.evaluate(
        objects=("tube",), poses=1, reps=1, methods=("denoun", *views), workers=1
    )
    rows = result.trials
    assert not rows["planner_error"].any()
    ours = rows.iloc[0]
    for _, theirs in rows.iloc[1:].iterrows():
        assert theirs["outcome"] == ours["outcome"] and theirs["grasp_x"] == ours["grasp_x"]


def test_a_planner_writing_into_its_view_changes_no_other_planners():
    methods = ("tests.eval.plugins:scribbles", "tests.eval.plugins:seen_views")
    rows = eval.evaluate(objects=("tube",), poses=1, reps=1, methods=methods, workers=1).trials
    assert not rows["planner_error"].any() and (rows["outcome"] != "no_grasp").all()
    assert rows["grasp_x"].iloc[0] == rows["grasp_x"].iloc[1]


def test_a_planner_drawing_from_the_global_random_state_draws_the_same_for_the_same_trial():
    def grasps():
        methods = ("denoun", "tests.eval.plugins:global_draws")
        rows = eval.evaluate(objects=("tube",), poses=1, reps=2, methods=methods, workers=1).trials
        return rows.pivot(index="trial", columns="method", values="grasp_x").to_numpy()

    first = grasps()
    assert (first[:, 0] != first[:, 1]).all()  # it drew
    np.random.seed(1)  # whatever the global states hold between runs
    assert np.array_equal(grasps(), first)


def test_a_planner_object_with_settings_runs_like_the_function_it_wraps():
    methods = ("denoun", "tests.eval.plugins:configured")
    rows = eval.evaluate(objects=("tube",), poses=1, reps=1, methods=methods, workers=1).trials
    assert not rows["planner_error"].any(), rows["detail"].tolist()
    ours, theirs = rows.iloc[0], rows.iloc[1]
    assert theirs["outcome"] == ours["outcome"] and theirs["grasp_x"] == ours["grasp_x"]


def install_entry_point(folder, name: str, target: str) -> None:
    """A distribution installed in ``folder`` whose entry point ``name`` names ``target``."""
    info = folder / "userplanners-1.2.3.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: userplanners\nVersion: 1.2.3\n")
    (info / "entry_points.txt").write_text(f"[graspeval.planners]\n{name} = {target}\n")


def test_an_installed_entry_point_is_listed_and_runs(tmp_path, monkeypatch, capsys):
    install_entry_point(tmp_path / "site", "lab_denoun", "graspgen.planner:denoun")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    graspgen.planners.resolve.cache_clear()
    assert main(["planners"]) == 0
    listing = capsys.readouterr().out
    assert "lab_denoun\tgraspgen.planner:denoun\tentry point of userplanners\t" in listing
    out = tmp_path / "run"
    args = ["run", *SMALL, "--methods", "denoun,lab_denoun", "--out", str(out)]
    assert main(args) == 0
    rows = _rows(out)
    theirs = rows[rows["method"] == "lab_denoun"].reset_index(drop=True)
    ours = rows[rows["method"] == "denoun"].reset_index(drop=True)
    pd.testing.assert_series_equal(theirs["outcome"], ours["outcome"])
    pd.testing.assert_series_equal(theirs["grasp_x"], ours["grasp_x"])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["planners"]["lab_denoun"]["source"] == "entry point of userplanners"
    graspgen.planners.resolve.cache_clear()


def test_evaluate_returns_the_rows_and_writes_what_the_cli_writes(tmp_path, monkeypatch):
    result = eval.evaluate(objects=("tube",), poses=1, reps=2, seed=3, methods=("denoun",))
    assert list(result.trials["method"]) == ["denoun", "denoun"]
    assert result.summary["methods"]["denoun"]["n"] == 2
    assert result.manifest["planners"]["denoun"]["source"] == "builtin"
    result.write(tmp_path / "api")
    assert main(["run", *SMALL, "--methods", "denoun", "--out", str(tmp_path / "cli")]) == 0
    api, cli = tmp_path / "api", tmp_path / "cli"
    assert sorted(p.name for p in api.iterdir()) == sorted(p.name for p in cli.iterdir())
    pd.testing.assert_frame_equal(_rows(api), _rows(cli))
    for name in ("summary.json", "summary.md"):
        assert (api / name).read_text() == (cli / name).read_text()
    config = json.loads((api / "manifest.json").read_text())["config"]
    config.pop("out")
    cli_config = json.loads((cli / "manifest.json").read_text())["config"]
    cli_config.pop("out")
    assert config == cli_config

    def interrupted(*_):
        raise KeyboardInterrupt

    monkeypatch.setattr("eval.api.plot", interrupted)  # Ctrl-C after the rows, before the rest
    with pytest.raises(KeyboardInterrupt):
        result.write(tmp_path / "cut")
    assert list((tmp_path / "cut").iterdir()) == []  # no half run that report or show would read
    monkeypatch.undo()
    with pytest.raises(
        EvalError, match="give a new out_dir, remove that folder, or pass overwrite=True"
    ):
        result.write(api)  # the API's own argument names, not the CLI's flags
    (tmp_path / "file").write_text("")
    with pytest.raises(EvalError, match=f"out_dir {tmp_path}/file/run: {tmp_path}/file is a file"):
        result.write(tmp_path / "file" / "run")


def test_evaluate_takes_a_planner_function_or_object_and_refuses_one_it_cannot_name():
    from tests.eval.plugins import broken, configured

    result = eval.evaluate(
        objects=("tube",), poses=1, reps=1, methods=(broken, configured), workers=1
    )
    names = ["tests.eval.plugins:broken", "tests.eval.plugins:configured"]
    assert result.trials["method"].tolist() == names

    def local(points, config, reachable=None):
        raise AssertionError("never called")

    with pytest.raises(graspgen.UnknownPlannerError, match="top level of a module"):
        eval.evaluate(objects=("tube",), methods=(local,))
    with pytest.raises(graspgen.UnknownPlannerError, match="top level of a module"):
        eval.evaluate(objects=("tube",), methods=(type(configured)(),))  # bound to no name
    with pytest.raises(graspgen.UnknownPlannerError, match="not NoneType None"):
        eval.evaluate(objects=("tube",), methods=(None,))  # was run as planner 'None:None'
    with pytest.raises(RunConfigError, match="unknown run field"):
        eval.evaluate(objects=("tube",), no_such_field=1)
    with pytest.raises(RunConfigError, match=r"config must be an eval.RunConfig, got dict"):
        eval.evaluate({"poses": 1})  # was a TypeError from dataclasses.replace
