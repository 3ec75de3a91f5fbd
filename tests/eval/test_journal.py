"""A run keeps its rows in ``OUT/journal`` as they come and, stopped, resumes from them."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import pandas as pd
import pandas.testing

from eval.cli import main
from eval.config import RunConfig
from eval.execution.journal import RowJournal
from eval.trial.sampling import TrialSpec

ARGS = ["run", "--objects", "tube", "--poses", "1", "--reps", "3", "--seed", "5"]
CONFIG = RunConfig(objects=("tube",), poses=1, reps=3, seed=5)  # ARGS' run


def _spec(trial: int, seed: int) -> TrialSpec:
    return TrialSpec(trial, "tube", 0, 0, trial, (0.6, 0.0), 0.0, 1.0, 1.0, seed)


def _row(trial: int, seed: int, method: str) -> dict:
    return {"trial": trial, "object": "tube", "pose": 0, "rep": trial, "method": method,
            "grasp_kind": "top", "outcome": "success", "seed": seed}  # fmt: skip


def test_the_trials_a_journal_holds_whole_are_kept_and_the_rest_left(tmp_path):
    journal = RowJournal(tmp_path / "journal", CONFIG, every_rows=100)
    journal.add([_row(0, 10, "denoun"), _row(0, 10, "suzuki"), _row(1, 11, "denoun")])
    journal.add([_row(2, 99, "denoun"), _row(2, 99, "suzuki")])  # trial 2 of another draw
    journal.flush()
    again = RowJournal(tmp_path / "journal", CONFIG)
    trials = [_spec(0, 10), _spec(1, 11), _spec(2, 12), _spec(3, 13)]
    rows, left = again.resume(trials, methods=2)
    assert sorted((r["trial"], r["method"]) for r in rows) == [(0, "denoun"), (0, "suzuki")]
    assert [t.trial for t in left] == [1, 2, 3]  # 1 half done, 2 drawn with another seed
    again.add([_row(2, 12, "denoun"), _row(2, 12, "suzuki"), _row(3, 13, "denoun")])
    again.add([_row(3, 13, "denoun"), _row(3, 13, "suzuki")])  # 3 run again, whole this time
    again.flush()
    rows, left = RowJournal(tmp_path / "journal", CONFIG).resume(trials, methods=2)
    assert sorted((r["trial"], r["seed"], r["method"]) for r in rows) == [
        (0, 10, "denoun"), (0, 10, "suzuki"), (2, 12, "denoun"), (2, 12, "suzuki"),
        (3, 13, "denoun"), (3, 13, "suzuki"),
    ]  # fmt: skip
    assert [t.trial for t in left] == [1]


def test_a_journal_writes_a_file_per_batch_of_rows_or_of_seconds(tmp_path):
    by_rows = RowJournal(tmp_path / "rows", CONFIG, every_rows=3, every_seconds=1e9)
    by_rows.add([_row(0, 10, "denoun"), _row(0, 10, "suzuki")])
    assert not list((tmp_path / "rows").glob("*.parquet"))
    by_rows.add([_row(1, 11, "denoun")])
    assert len(list((tmp_path / "rows").glob("*.parquet"))) == 1
    by_time = RowJournal(tmp_path / "time", CONFIG, every_rows=1000, every_seconds=0.0)
    by_time.add([_row(0, 10, "denoun")])
    by_time.add([_row(0, 10, "suzuki")])
    assert len(list((tmp_path / "time").glob("*.parquet"))) == 2


def test_a_stopped_run_resumes_from_its_journal_and_gives_the_whole_runs_rows(tmp_path, capsys):
    whole = tmp_path / "whole"
    assert main([*ARGS, "--out", str(whole)]) == 0
    assert not (whole / "journal").exists()  # its rows are all in trials.parquet
    assert json.loads((whole / "manifest.json").read_text())["resumed_rows"] == 0
    reference = pd.read_parquet(whole / "trials.parquet")
    assert len(reference) == 6
    # as a run stopped after trial 0's two rows and trial 1's first leaves it
    stopped = tmp_path / "stopped"
    journal = RowJournal(stopped / "journal", CONFIG)
    kept = reference[reference["trial"] == 0].assign(detail="made before the stop")
    half = reference[(reference["trial"] == 1) & (reference["method"] == "denoun")]
    journal.add(pd.concat([kept, half]).to_dict("records"))
    journal.flush()
    capsys.readouterr()
    assert main([*ARGS, "--out", str(stopped)]) == 0
    assert "resuming: 2 rows kept from before" in capsys.readouterr().err
    resumed = pd.read_parquet(stopped / "trials.parquet")
    assert list(resumed["detail"][resumed["trial"] == 0]) == ["made before the stop"] * 2
    pandas.testing.assert_frame_equal(
        resumed.drop(columns="detail"), reference.drop(columns="detail")
    )  # trial 0 not run again, trials 1 and 2 run whole, in order
    assert not (stopped / "journal").exists()
    assert json.loads((stopped / "manifest.json").read_text())["resumed_rows"] == 2


def test_a_run_written_elsewhere_removes_the_journal_it_kept_while_it_ran(tmp_path):
    import eval

    result = eval.evaluate(replace(CONFIG, reps=1, out=str(tmp_path / "kept")))
    assert (tmp_path / "kept" / "journal").is_dir()  # kept while it ran, until written
    result.write(tmp_path / "written")
    assert (tmp_path / "written" / "trials.parquet").is_file()
    assert not (tmp_path / "kept" / "journal").exists()


def test_a_journal_of_another_config_is_refused_and_overwrite_starts_afresh(tmp_path, capsys):
    other = RowJournal(tmp_path / "journal", RunConfig(objects=("tube",), seed=6))
    other.add([_row(0, 10, "denoun")])
    other.flush()
    assert main([*ARGS, "--out", str(tmp_path)]) == 2
    assert "of a run of another config (it differs in poses, reps, seed)" in capsys.readouterr().err
    assert main([*ARGS, "--out", str(tmp_path), "--overwrite"]) == 0
    assert len(pd.read_parquet(tmp_path / "trials.parquet")) == 6


def test_rows_made_before_a_run_is_stopped_are_kept_for_its_re_run(tmp_path, monkeypatch, capsys):
    from eval.execution import batches

    # a planner that raises: every row is made before simulation, which is then stopped
    failing = [*ARGS, "--methods", "tests.eval.plugins:broken", "--workers", "1"]

    def interrupted(self, pending, bar=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(batches.Simulation, "run", interrupted)
    assert main([*failing, "--out", str(tmp_path)]) == 130
    said = f"the rows made so far are kept in {tmp_path / 'journal'}; the same command with --out"
    assert said in capsys.readouterr().err
    for command in (["report", str(tmp_path)], ["show", str(tmp_path), "--trial", "0"]):
        assert main(command) == 2
        hint = f"(a run stopped part way: the same command with --out {tmp_path} finishes it)"
        assert hint in capsys.readouterr().err
    journaled = [pd.read_parquet(f) for f in (tmp_path / "journal").glob("*.parquet")]
    assert sum(map(len, journaled)) == 3 and not (tmp_path / "trials.parquet").exists()
    monkeypatch.undo()
    capsys.readouterr()
    assert main([*failing, "--out", str(tmp_path)]) == 0
    assert "resuming: 3 rows kept from before" in capsys.readouterr().err
    assert set(pd.read_parquet(tmp_path / "trials.parquet")["outcome"]) == {"no_grasp"}


def test_a_run_sent_sigterm_stops_as_on_ctrl_c_its_rows_kept(tmp_path, monkeypatch, capsys):
    import os
    import signal
    import time

    from eval.execution import batches

    # a scheduler's time limit (SIGTERM) while the simulation runs: without a handler, the
    # process ends where it stands, rows not yet written and its workers left behind
    failing = [*ARGS, "--methods", "tests.eval.plugins:broken", "--workers", "1"]

    def terminated(self, pending, bar=None):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(batches.Simulation, "run", terminated)
    assert main([*failing, "--out", str(tmp_path)]) == 128 + signal.SIGTERM
    err = capsys.readouterr().err
    assert f"the rows made so far are kept in {tmp_path / 'journal'}" in err
    assert err.endswith("graspeval: terminated (SIGTERM)\n")
    journaled = [pd.read_parquet(f) for f in (tmp_path / "journal").glob("*.parquet")]
    assert sum(map(len, journaled)) == 3
    assert signal.getsignal(signal.SIGTERM) is before  # the caller's handler again


def test_a_sweeps_point_stopped_part_way_resumes_from_its_own_journal(tmp_path, capsys):
    sweep = ["sweep", *ARGS[1:], "--methods", "denoun", "--grid", "h=0.15,0.2"]
    whole, stopped = tmp_path / "whole", tmp_path / "stopped"
    assert main([*sweep, "--out", str(whole)]) == 0
    reference = pd.read_parquet(whole / "trials.parquet")
    # as a sweep stopped after point 0 and point 1's first trial leaves it
    (stopped / "points").mkdir(parents=True)
    shutil.copy(whole / "sweep.json", stopped)
    shutil.copy(whole / "points" / "0000.parquet", stopped / "points")
    point = reference[reference["point"] == 1].drop(columns=["point", "h"])
    journal = RowJournal(
        stopped / "points" / "0001" / "journal", replace(CONFIG, h=0.2, methods=("denoun",))
    )
    journal.add(point[point["trial"] == 0].assign(detail="made before the stop").to_dict("records"))
    journal.flush()
    capsys.readouterr()
    assert main([*sweep, "--out", str(stopped)]) == 0
    assert "resuming: 1 rows kept from before" in capsys.readouterr().err
    resumed = pd.read_parquet(stopped / "trials.parquet")
    kept = (resumed["point"] == 1) & (resumed["trial"] == 0)
    assert list(resumed["detail"][kept]) == ["made before the stop"]
    pandas.testing.assert_frame_equal(
        resumed.drop(columns="detail"), reference.drop(columns="detail")
    )
    assert sorted(p.name for p in (stopped / "points").iterdir()) == [
        "0000.parquet",
        "0001.parquet",
    ]


def test_a_stopped_sweep_says_where_its_points_rows_wait(tmp_path, monkeypatch, capsys):
    from eval.execution import batches

    def interrupted(self, pending, bar=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(batches.Simulation, "run", interrupted)
    sweep = ["sweep", *ARGS[1:], "--methods", "tests.eval.plugins:broken", "--workers", "1"]
    assert main([*sweep, "--grid", "h=0.15,0.2", "--out", str(tmp_path)]) == 130
    said = f"graspeval sweep: the rows made so far are kept in {tmp_path / 'points'}; the same"
    assert said in capsys.readouterr().err
    # point 0's rows are all made before simulation (the planner raises): it is complete; the
    # stop came before point 1 began
    assert (tmp_path / "points" / "0000.parquet").is_file()
    assert not list((tmp_path / "points").glob("0001/journal/*.parquet"))
