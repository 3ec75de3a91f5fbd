"""``graspeval tune``: a resumable Optuna study with a trial budget; bad spaces refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from eval.cli import main

TUNE = ["tune", "--objects", "tube", "--poses", "1", "--reps", "1", "--param", "h=0.2:0.3"]


def test_study_resumes_up_to_its_budget(tmp_path, capsys):
    out = tmp_path / "t"
    assert (
        main([*TUNE, "--param", "axis_rule=results,literal", "--budget", "2", "--out", str(out)])
        == 0
    )
    assert json.loads((out / "best.json").read_text())["trials"] == 2
    # an int field's range draws ints
    assert main([*TUNE, "--param", "ransac_iterations=100:128", "--budget", "1",
                 "--out", str(tmp_path / "int")]) == 0  # fmt: skip
    drawn = json.loads((tmp_path / "int" / "best.json").read_text())["params"]
    assert isinstance(drawn["ransac_iterations"], int) and 100 <= drawn["ransac_iterations"] <= 128
    assert (
        main([*TUNE, "--param", "axis_rule=results,literal", "--budget", "3", "--out", str(out)])
        == 0
    )
    best = json.loads((out / "best.json").read_text())
    assert best["trials"] == 3 and 0.0 <= best["value"] <= 1.0
    assert 0.2 <= best["params"]["h"] <= 0.3 and best["params"]["axis_rule"] in (
        "results",
        "literal",
    )
    assert (out / "study.db").stat().st_size > 0
    # the same folder with another fixed config is another study: refused, not mixed in
    assert main([*TUNE, "--param", "axis_rule=results,literal", "--budget", "4",
                 "--seed", "7", "--out", str(out)]) == 2  # fmt: skip
    assert "holds another study (its run fields differ in seed)" in capsys.readouterr().err
    assert main([*TUNE, "--budget", "4", "--out", str(out)]) == 2
    space = "its search space h=0.2:0.3 axis_rule=results,literal, not h=0.2:0.3"
    assert space in capsys.readouterr().err
    assert main([*TUNE, "--param", "axis_rule=results,literal", "--budget", "4",
                 "--method", "suzuki", "--out", str(out)]) == 2  # fmt: skip
    assert "(of method denoun, not suzuki)" in capsys.readouterr().err
    assert json.loads((out / "best.json").read_text())["trials"] == 3


def test_the_best_and_the_runs_own_values_are_checked_on_held_out_trials(
    tmp_path, monkeypatch, capsys
):
    import pandas as pd

    from eval.execution import dispatch
    from eval.results.stats import mcnemar_p

    trials = ["--objects", "tube", "duct_tape", "--poses", "1", "--reps", "2"]
    out = tmp_path / "t"
    assert main(["tune", *trials, "--param", "h=0.2:0.3", "--budget", "2", "--seed", "3",
                 "--out", str(out)]) == 0  # fmt: skip
    best = json.loads((out / "best.json").read_text())
    h = str(best["params"]["h"])
    printed = capsys.readouterr().out  # the values as a user reads them, not Python's repr
    assert f"(number {best['best_trial']}): h={best['params']['h']:.4g}, denoun " in printed
    assert "the run's own h=0.25 " in printed

    def run(seed: int, *flags: str) -> dict[int, bool]:
        """Trial -> success of denoun in a plain run of the same trials."""
        folder = tmp_path / f"run{seed}{''.join(flags)}"
        argv = ["run", *trials, "--methods", "denoun", "--seed", str(seed), *flags]
        assert main([*argv, "--out", str(folder)]) == 0
        rows = pd.read_parquet(folder / "trials.parquet")
        return dict(zip(rows["trial"], rows["outcome"] == "success", strict=True))

    tuned, best_held, own_held = run(3, "--h", h), run(4, "--h", h), run(4)
    assert best["tuning"]["count"] == sum(tuned.values()) and best["tuning"]["n"] == 4
    assert best["value"] == sum(tuned.values()) / 4
    held = best["held_out"]
    assert held["seed"] == 4 and held["own"]["params"] == {"h": 0.25}  # the run's default h
    assert held["best"]["count"] == sum(best_held.values())
    assert held["own"]["count"] == sum(own_held.values()) and held["own"]["n"] == 4
    only_best = sum(best_held[t] and not own_held[t] for t in own_held)
    only_own = sum(own_held[t] and not best_held[t] for t in own_held)
    assert held["mcnemar_p"] == mcnemar_p(only_best, only_own)
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "held-out trials (seed 4:" in text and f"p = {held['mcnemar_p']:.3g}" in text
    assert f"| the best | h={best['params']['h']:.4g} | " in text
    own = f"({sum(own_held.values())}/4) |"
    assert any(line.startswith("| the run's own | h=0.25 | ") and line.endswith(own)
               for line in text.splitlines())  # fmt: skip
    # resumed with its budget spent, the same best and held-out seed: nothing runs again
    tune = ["tune", *trials, "--param", "h=0.2:0.3", "--budget", "2", "--seed", "3"]
    for runs in ("run_trials", "run_points"):
        monkeypatch.setattr(dispatch, runs, lambda *a, **k: pytest.fail("ran trials again"))
    assert main([*tune, "--held-out-seed", "4", "--out", str(out)]) == 0
    assert json.loads((out / "best.json").read_text()) == best
    # another held-out seed is another check: the best and the own values run together on that
    # seed's trials
    seeds = []

    class RanTrialsError(Exception):
        pass

    def record(configs, *args, **kwargs):
        seeds.append([config.seed for config in configs])
        raise RanTrialsError

    monkeypatch.setattr(dispatch, "run_points", record)
    with pytest.raises(RanTrialsError):
        main([*tune, "--held-out-seed", "9", "--out", str(out)])
    assert seeds == [[9, 9]]


def test_a_study_reports_its_trials_ranked_with_their_counts_and_a_figure_a_field(tmp_path):
    import pandas as pd

    out = tmp_path / "t"
    params = ["--param", "axis_rule=results,literal", "--budget", "3", "--no-held-out"]
    assert main([*TUNE, *params, "--out", str(out)]) == 0
    best = json.loads((out / "best.json").read_text())
    assert "held_out" not in best and best["method"] == "denoun"
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    study = pd.read_csv(out / "study_trials.csv")
    lines = {line.split("|")[1].strip(): line for line in text.splitlines() if line[:2] == "| "}
    for row in study.itertuples():  # each study trial with its values and its own count
        cells = [cell.strip() for cell in lines[str(row.number)].split("|")]
        assert f"{row.params_h:.4g}" in cells and row.params_axis_rule in cells
        assert cells[-2].endswith(f"({row.user_attrs_successes}/{row.user_attrs_trials})")
    cells = [line.split("|")[1].strip() for line in text.splitlines() if line.startswith("| ")]
    ranked = [int(cell) for cell in cells if cell.isdigit()]  # the ranking's study trials
    rates = dict(zip(study["number"], study["value"], strict=True))
    assert [rates[n] for n in ranked] == sorted(rates.values(), reverse=True)
    assert f"the best for denoun is number {best['best_trial']}" in text
    assert "No held-out check was run" in text
    for field in ("h", "axis_rule"):
        assert (out / f"success_vs_{field}.png").read_bytes()[:4] == b"\x89PNG"
        assert f"![success_vs_{field}](success_vs_{field}.png)" in text
    assert "data:image/png;base64," in (out / "report.html").read_text()


def test_a_study_not_yet_finished_reports_in_one_line(tmp_path, capsys):
    (tmp_path / "study.db").write_bytes(b"")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no best.json yet; run graspeval tune there" in err[0]


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (["h=0.3:0.2"], "must be below"),
        (["methods=denoun"], "not a tunable"),
        (["colour=red"], "not a tunable run field; one of scale, mass,"),
        (["hh=0.1:0.2"], "not a tunable run field (did you mean 'h'?)"),
        (["h"], "NAME=LO:HI"),
        (["h=0.2:0.3", "h=0.25:0.3"], "--param 'h' given twice"),
        (["ransac_iterations=100:128.5"], "ransac_iterations must be an integer"),
        (["gripper=a:b"], "a range LO:HI needs a number field"),
        (["centroid_correction=0:1"], "a range LO:HI needs a number field"),
        (["axis_rule=results,results"], "a choice given twice"),
        (["h=0.05:0.3"], "pregrasp_distance (0.05) must be at least finger_length"),
        (["min_object_points=0:20"], "min_object_points must be positive"),
        (["reps=1:3"], "--param reps: it sets the trials every study trial is compared on; give"),
        (["objects=tube,gloves"], "--param objects: it sets the trials every study trial is"),
        (["seed=1:3"], "--param seed: it sets the trials every study trial is compared on"),
        (["tool_point=palm,wrist"], "tool_point must be one of"),
        (["camera_jitter=0:2"], "camera_jitter: a field of several values cannot be tuned"),
        (["camera_jitter=1,2"], "sweep it: sweep --grid 'camera_jitter=A,B;C,D'"),
    ],
)
def test_bad_search_space_is_refused_in_one_line(tmp_path, capsys, params, message):
    flags = [flag for param in params for flag in ("--param", param)]
    assert main(["tune", *flags, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.parametrize("budget", ["0", "-1"])
def test_a_budget_under_one_is_refused_in_one_line(tmp_path, capsys, budget):
    assert main([*TUNE, "--budget", budget, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--budget must be at least 1" in err[0]
    assert not (tmp_path / "x").exists()  # refused before any study or trial


def test_a_batch_under_one_is_refused_in_one_line(tmp_path, capsys):
    assert main([*TUNE, "--batch", "0", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--batch must be at least 1 study trial, got 0" in err[0]
    assert not (tmp_path / "x").exists()  # refused before any study or trial


def test_study_trials_asked_together_run_together_as_each_would_alone(tmp_path, monkeypatch):
    import pandas as pd

    from eval.execution import dispatch

    together, run_points = [], dispatch.run_points

    def kept(configs, *args, **kwargs):
        points = run_points(configs, *args, **kwargs)
        pairs = zip(configs, points, strict=True)
        together.append([(config.h, config.tool_point, point.ordered()) for config, point in pairs])
        return points

    monkeypatch.setattr(dispatch, "run_points", kept)
    # held at full effort by its palm the EZGripper wraps the duct tape; by its fingertips not
    trials = ["--objects", "duct_tape", "tube", "--poses", "1", "--reps", "2", "--hold-force", "1"]
    out = tmp_path / "t"
    assert main(["tune", *trials, "--param", "h=0.15:0.35", "--param",
                 "tool_point=palm,fingertips", "--budget", "3", "--batch", "2",
                 "--out", str(out)]) == 0  # fmt: skip
    # two study trials, then the budget's last, then the best and the own values held out
    assert [len(ran) for ran in together] == [2, 1, 2]
    asked = [entry for ran in together[:2] for entry in ran]
    study = pd.read_csv(out / "study_trials.csv")
    assert study["params_h"].tolist() == [h for h, _, _ in asked]
    assert study["params_tool_point"].tolist() == [tool for _, tool, _ in asked]
    told = study["user_attrs_successes"].tolist()
    assert len(set(told)) > 1  # study trials told apart: each value must be its own trials'
    for (h, tool, rows), successes in zip(asked, told, strict=True):
        folder = tmp_path / f"h{h}"
        flags = ["--methods", "denoun", "--h", repr(h), "--tool-point", tool]
        assert main(["run", *trials, *flags, "--out", str(folder)]) == 0
        alone = pd.read_parquet(folder / "trials.parquet")
        assert [r["outcome"] for r in rows] == alone["outcome"].tolist()
        assert successes == (alone["outcome"] == "success").sum()
        # where each object ended (m): the same simulation, not only the same verdict
        moved = [r["object_z_moved"] for r in rows]
        np.testing.assert_array_equal(moved, alone["object_z_moved"].to_numpy())


@pytest.mark.parametrize("seed", ["0", "-1"])
def test_a_held_out_seed_that_is_the_runs_own_or_negative_is_refused(tmp_path, capsys, seed):
    flags = ["--budget", "1", "--seed", "0", "--held-out-seed", seed]
    assert main([*TUNE, *flags, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        len(err) == 1 and "--held-out-seed must be 0 or more and not the run's --seed 0" in err[0]
    )
    assert not (tmp_path / "x").exists()  # refused before any study or trial


@pytest.mark.parametrize(
    ("storage", "message"),
    [
        ("not-a-url", "Could not parse SQLAlchemy URL"),
        ("sqlite:////no/such/folder/study.db", "unable to open database file"),
        (None, "file is not a database"),  # the study.db in --out, damaged
    ],
)
def test_a_storage_that_cannot_be_opened_is_refused_in_one_line(tmp_path, capsys, storage, message):
    out = tmp_path / "x"
    out.mkdir()
    (out / "study.db").write_text("not SQLite")
    flags = [] if storage is None else ["--storage", storage]
    assert main([*TUNE, "--budget", "1", *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot be opened" in err[0] and message in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["study.db"]  # no trial ran
    if storage is not None:  # refused into a folder it would have made: none is left
        fresh = tmp_path / "new" / "study"
        assert main([*TUNE, "--budget", "1", *flags, "--out", str(fresh)]) == 2
        assert "cannot be opened" in capsys.readouterr().err
        assert not (tmp_path / "new").exists()


@pytest.mark.parametrize(
    ("marker", "command", "message"),
    [
        ("manifest.json", [*TUNE, "--budget", "1"], "holds a run (manifest.json), not a study"),
        ("sweep.json", [*TUNE, "--budget", "1"], "holds a sweep (sweep.json), not a study"),
        ("study.db", ["run", "--objects", "tube"], "holds a study (study.db), not a run"),
        ("best.json", ["sweep", "--grid", "h=0.2,0.3"], "holds a study (best.json), not a sweep"),
    ],
)
def test_a_folder_of_another_kind_is_refused_in_one_line(
    tmp_path, capsys, marker, command, message
):
    (tmp_path / marker).write_text("{}")
    assert main([*command, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{tmp_path} {message}; give a new --out" in err[0]
    assert [p.name for p in tmp_path.iterdir()] == [marker]  # nothing written beside it


def test_a_run_that_stops_a_study_trial_stops_the_study_in_one_line(tmp_path):
    import subprocess
    import sys

    # a planner past its time limit on 10 trials stops the run: Optuna must not add the
    # failed study trial's traceback
    hangs = "tests.eval.plugins:always_hangs"
    command = ["tune", "--objects", "tube", "--poses", "1", "--reps", "10", "--methods", hangs,
               "--param", "h=0.2:0.3", "--budget", "2", "--plan-timeout", "0.1", "--workers", "1",
               "--out", str(tmp_path / "t")]  # fmt: skip
    cli = "import sys; from eval.cli import main; sys.exit(main(sys.argv[1:]))"
    done = subprocess.run([sys.executable, "-c", cli, *command], capture_output=True, text=True)
    assert done.returncode == 2
    printed = done.stdout + done.stderr
    assert "Traceback" not in printed and "failed with" not in printed, printed
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f"graspeval tune: error: planner {hangs} took longer than 0.1 s")
