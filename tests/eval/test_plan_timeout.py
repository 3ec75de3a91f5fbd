"""A planner that hangs ends its own trial, not the run: interrupted at the time limit (a
Python loop), or its worker process ended a grace period later (stuck where no signal reaches
it); a planner that keeps running past the limit stops the run in one line."""

from __future__ import annotations

import contextlib
import signal
import threading
import time

import pandas as pd
import pytest

import eval
from eval.cli import EXIT_USER_ERROR, main
from eval.execution import batches
from eval.execution.solo import Death, SoloWorker
from eval.trial import time_limit
from eval.trial.time_limit import PlanTimeout, plan_time_limit
from tests.eval import plugins, solo_tasks
from tests.eval.conftest import RUN, lost_trial

HANGS = "tests.eval.plugins:hangs"
HANGS_DEAF = "tests.eval.plugins:hangs_deaf"


def _spin(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def test_a_block_past_its_limit_is_interrupted_even_inside_except_exception():
    start = time.monotonic()
    catch_all = contextlib.suppress(Exception)  # a planner's own: it does not swallow it
    with pytest.raises(PlanTimeout) as raised, plan_time_limit(0.2), catch_all:
        _spin(30)  # were it not interrupted, it would return and raise nothing
    assert time.monotonic() - start >= 0.2
    assert raised.value.detail == "the planner took longer than 0.2 s (--plan-timeout)"
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_a_block_within_its_limit_leaves_the_alarm_and_handler_as_they_were():
    handler = signal.getsignal(signal.SIGALRM)
    with plan_time_limit(5):
        assert signal.getitimer(signal.ITIMER_REAL)[0] > 0
        _spin(0.05)
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    assert signal.getsignal(signal.SIGALRM) is handler
    with plan_time_limit(0):  # no limit
        assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_a_block_in_a_thread_signals_cannot_reach_is_interrupted_too():
    seen = []

    def plan(seconds: float) -> None:
        start = time.monotonic()
        try:
            with plan_time_limit(0.2), contextlib.suppress(Exception):
                seen.append(signal.getitimer(signal.ITIMER_REAL))  # no alarm: no signal
                _spin(seconds)
            seen.append("returned")
            _spin(0.5)  # past the limit after the block: nothing may land here
        except PlanTimeout as timeout:
            seen.append((timeout.detail, time.monotonic() - start >= 0.2))

    for seconds in (30, 0.05):
        thread = threading.Thread(target=plan, args=(seconds,))
        thread.start()
        thread.join(10)
        assert not thread.is_alive()
    assert seen == [
        (0.0, 0.0),
        ("the planner took longer than 0.2 s (--plan-timeout)", True),
        (0.0, 0.0),
        "returned",
    ]


def test_a_worker_stuck_deaf_in_its_planner_is_ended_and_says_so():
    worker = SoloWorker(solo_tasks.keep, (), solo_tasks.work)
    try:
        assert worker.run("hang") == Death(-signal.SIGKILL, "hung")  # not its 60 s sleep's end
    finally:
        worker.close()


def test_a_hanging_planner_loses_its_own_trial_and_no_other_row(reference, monkeypatch):
    monkeypatch.setenv(plugins.HANG_ON, str(reference["seed"][1]))
    rows = eval.evaluate(**RUN, methods=("denoun", HANGS), workers=1, plan_timeout=0.5).trials
    hung = lost_trial(rows, reference, HANGS, 1)
    assert hung["detail"] == "the planner took longer than 0.5 s (--plan-timeout)"


def test_a_worker_stuck_deaf_in_a_planner_costs_that_trial_only(
    small_shards, reference, monkeypatch, capsys
):
    monkeypatch.setenv(plugins.HANG_ON, str(reference["seed"][2]))  # the second shard's first
    capsys.readouterr()
    rows = eval.evaluate(**RUN, methods=("denoun", HANGS_DEAF), workers=2, plan_timeout=1).trials
    ended = "graspeval: a worker process was ended, its planner stuck past --plan-timeout, with "
    assert any(line.startswith(ended) for line in capsys.readouterr().err.splitlines())
    hung = lost_trial(rows, reference, HANGS_DEAF, 2)
    assert hung["detail"] == "the planner took longer than 1 s and did not return, also alone"


def test_a_planner_past_its_limit_on_every_view_stops_the_run_in_one_line(
    monkeypatch, tmp_path, capsys
):
    monkeypatch.setenv(plugins.HANG_ON, "all")
    monkeypatch.setattr(time_limit, "TIMEOUTS_BEFORE_STOP", 2)
    monkeypatch.setattr(batches, "SHARD_TRIALS", 2)  # two shards: the stop comes after one
    run = ["run", "--objects", "tube", "--poses", "1", "--reps", "4", "--workers", "1"]
    methods = ["--methods", f"denoun,{HANGS}", "--plan-timeout", "0.2"]
    code = main([*run, *methods, "--out", str(tmp_path / "run")])
    assert code == EXIT_USER_ERROR
    (error,) = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert error == (
        f"graspeval run: error: planner {HANGS} took longer than 0.2 s on 2 trials (the last: "
        "object tube's trial 1); mend it, raise --plan-timeout (0: no limit) or leave it out of "
        "--methods"
    )
    kept = [pd.read_parquet(f) for f in (tmp_path / "run" / "journal").glob("*.parquet")]
    assert len(pd.concat(kept)) == 2  # the first shard's, for the re-run
