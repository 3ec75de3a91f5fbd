"""A worker process that dies (a segfaulting planner, the out-of-memory killer): the trials it
was in are prepared again alone, a planner that kills its process alone too loses only its own
rows, and a death that no planner can be blamed for stops the run in one line."""

from __future__ import annotations

import contextlib
import os
import signal
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

import eval
from eval.cli import EXIT_USER_ERROR, main
from eval.errors import WorkerDiedError
from eval.execution import worker_deaths
from eval.execution.solo import Death, SoloWorker
from eval.execution.whereabouts import Whereabouts
from tests.eval import plugins, solo_tasks
from tests.eval.conftest import GRASP, RUN, by_trial, lost_trial

SEGFAULTS = "tests.eval.plugins:segfaults"
KILLED_ONCE = "tests.eval.plugins:killed_once"


def _told_of_deaths(capsys) -> list[str]:
    died = "graspeval: a worker process died with "
    return [line for line in capsys.readouterr().err.splitlines() if line.startswith(died)]


def test_a_dying_planner_loses_its_own_trials_and_no_other_row(
    small_shards, reference, monkeypatch, capsys
):
    monkeypatch.setenv(plugins.SEGFAULT_ON, str(reference["seed"][1]))  # the first shard's second
    capsys.readouterr()
    rows = eval.evaluate(**RUN, methods=("denoun", SEGFAULTS), workers=2).trials
    told = _told_of_deaths(capsys)
    assert told and all("trial(s) under way: each is prepared again alone" in t for t in told)
    died = lost_trial(rows, reference, SEGFAULTS, 1)
    assert died["detail"] == "the worker process died in the planner (SIGSEGV), also alone"
    shared = ["seed", "x", "y", "yaw", "resting", "hold_force"]
    assert died[shared].to_dict() == reference.loc[1, shared].to_dict()
    assert not rows.loc[rows["method"] != SEGFAULTS, "planner_error"].fillna(False).any()


def test_a_planner_killed_once_loses_no_row(small_shards, reference, monkeypatch, tmp_path):
    # the only death of the run, so it happens in the pool, never first in the solo process
    monkeypatch.setenv(plugins.KILLED_ONCE_ON, str(reference["seed"][2]))  # the second shard's
    monkeypatch.setenv(plugins.KILLED_ONCE_IN, str(tmp_path))
    rows = eval.evaluate(**RUN, methods=("denoun", KILLED_ONCE), workers=2).trials
    assert [p.name for p in tmp_path.iterdir()] == [str(reference["seed"][2])]  # it was killed
    for method in ("denoun", KILLED_ONCE):  # it planned the view alone: as if it had never died
        pd.testing.assert_frame_equal(by_trial(rows, method)[GRASP], reference[GRASP])
    assert not rows["planner_error"].fillna(False).any()


def test_a_planner_dying_on_every_view_stops_the_run_in_one_line(
    small_shards, monkeypatch, tmp_path, capsys
):
    monkeypatch.setenv(plugins.SEGFAULT_ON, "all")
    monkeypatch.setattr(worker_deaths, "DEATHS_BEFORE_STOP", 2)
    run = ["run", "--objects", "tube", "--poses", "1", "--reps", "4", "--workers", "2"]
    code = main([*run, "--methods", f"denoun,{SEGFAULTS}", "--out", str(tmp_path / "run")])
    assert code == EXIT_USER_ERROR
    (error,) = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert error.startswith(
        f"graspeval run: error: planner {SEGFAULTS} killed its worker process (SIGSEGV) on 2 "
        "trials, each also when it ran alone (the first: object tube's trial "
    )
    assert error.endswith("mend it or leave it out of --methods")


def test_a_death_outside_the_planners_stops_the_run_and_says_where():
    class Dies:
        def run(self, *task):
            return Death(-signal.SIGSEGV, "render")

    point = SimpleNamespace(config=SimpleNamespace(methods=("denoun",)))
    isolation = worker_deaths.Isolation([point], Dies())
    task = ((0,), "tube", None, [SimpleNamespace(trial=7), SimpleNamespace(trial=8)])
    with pytest.raises(WorkerDiedError) as raised:
        isolation.retry({3: task}, {3: (1, "render")}, deliver=None)
    assert str(raised.value) == (
        "a worker process died (SIGSEGV) rendering the view for object tube's trial 8 (denoun), "
        "also when it ran alone"
    )


def test_a_script_calling_evaluate_without_a_main_guard_is_told_how_to(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "sweep_mine.py"
    script.write_text(
        "import eval\n"
        "eval.evaluate(objects=('tube',), poses=1, reps=9, methods=('denoun',), workers=2)\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert done.returncode != 0
    assert (
        done.stderr.strip()
        .splitlines()[-1]
        .startswith(
            "eval.errors.WorkerDiedError: a worker process died as it started, before any trial; a "
            'script that calls eval.evaluate must call it under `if __name__ == "__main__":`'
        )
    )


def test_a_small_run_of_a_plug_in_plans_in_a_worker_so_its_crash_is_the_trials_alone(tmp_path):
    import subprocess
    import sys

    # one trial, one shard: with the built-ins alone it would run in this process
    run = ["run", "--objects", "tube", "--poses", "1", "--reps", "1", "--seed", "3"]
    command = [*run, "--methods", f"denoun,{SEGFAULTS}", "--out", str(tmp_path / "run")]
    cli = "import sys; from eval.cli import main; sys.exit(main(sys.argv[1:]))"
    environment = {**os.environ, plugins.SEGFAULT_ON: "all"}
    done = subprocess.run(
        [sys.executable, "-c", cli, *command], env=environment, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    rows = pd.read_parquet(tmp_path / "run" / "trials.parquet")
    died = rows[rows["method"] == SEGFAULTS]
    assert len(died) == 1 and died["outcome"].item() == "no_grasp"
    assert died["detail"].item().startswith(worker_deaths.PLANNER_DEATH)


def test_trials_are_prepared_here_only_where_no_plug_in_could_crash_the_run():
    from eval.config import RunConfig
    from eval.execution.spawning import plans_in_workers

    builtins, plugin = RunConfig(methods=("denoun", "suzuki")), RunConfig(methods=(SEGFAULTS,))
    assert not plans_in_workers([builtins], 1)
    assert plans_in_workers([builtins], 2)
    assert plans_in_workers([builtins, plugin], 1)  # a sweep's point with a plug-in
    assert not plans_in_workers([RunConfig(methods=(SEGFAULTS,), workers=1)], 1)  # as asked


def test_a_death_before_any_shard_began_is_not_blamed_on_a_trial():
    isolation = worker_deaths.Isolation([], SoloWorker(solo_tasks.keep, (), solo_tasks.work))
    with pytest.raises(WorkerDiedError, match="died as it started, before any trial"):
        isolation.retry({0: ((0,), "tube", None, [])}, {}, deliver=None)


def test_a_death_between_shards_sends_them_all_to_a_new_pool_until_it_repeats(capsys):
    isolation = worker_deaths.Isolation([], SoloWorker(solo_tasks.keep, (), solo_tasks.work))
    left = {1: ((0,), "tube", None, [10, 11]), 2: ((0,), "tube", None, [12])}
    finished_only = {0: (7, "ik")}  # the dead process's last shard had come back
    for _ in range(worker_deaths.IDLE_DEATHS_BEFORE_STOP - 1):
        assert isolation.retry(left, finished_only, deliver=None) == left
    assert "died between trials: the trials left go to a new pool" in capsys.readouterr().err
    with pytest.raises(WorkerDiedError, match="died 3 times in a row between trials"):
        isolation.retry(left, finished_only, deliver=None)


def test_the_trials_left_are_the_shards_less_the_one_each_was_in():
    class Lives:
        def run(self, task, points, name, parts, trials, methods):
            assert len(points) == 1  # alone: one point at a time
            return [
                (
                    [{"trial": trials[0], "method": methods[0], "point": points[0]}],
                    [],
                    {"plan": 1.0},
                )
            ]

    point = SimpleNamespace(config=SimpleNamespace(methods=("a", "b")))
    isolation = worker_deaths.Isolation([point, point], Lives())
    delivered = []
    left = {
        0: ((0,), "tube", None, [10, 11, 12]),
        1: ((0,), "tube", None, [20]),
        2: ((0,), "x", None, [30]),
        3: ((0, 1), "x", None, [40, 41]),  # two points' shard: their views shared
    }
    where = {0: (1, "plan"), 1: (-1, "start"), 3: (0, "plan"), 5: (0, "plan")}  # 1: died building
    rest = isolation.retry(left, where, lambda *args: delivered.append(args))
    assert rest == {
        0: ((0,), "tube", None, [10, 12]),
        2: ((0,), "x", None, [30]),
        3: ((0, 1), "x", None, [41]),
    }
    assert [(d[0], d[1], [r["trial"] for r in d[2][0]], d[3]) for d in delivered] == [
        (0, "tube", [11, 11], 1), (0, "tube", [20, 20], 1),
        (0, "x", [40, 40], 1), (1, "x", [40, 40], 1),
    ]  # fmt: skip
    assert [r["point"] for r in delivered[3][2][0]] == [1, 1]  # each point's trial alone
    assert delivered[0][2][2] == {"plan": 2.0}  # both methods' seconds


def test_a_solo_worker_returns_raises_or_tells_its_death_and_starts_again():
    worker = SoloWorker(solo_tasks.keep, (), solo_tasks.work)
    try:
        first = worker.run("live")
        assert first != os.getpid() and worker.run("live") == first  # one process, kept
        with pytest.raises(KeyError, match="a bug in the task"):
            worker.run("raise")
        assert worker.run("SIGSEGV", "ik") == Death(-signal.SIGSEGV, "ik")
        assert Death(-signal.SIGSEGV, "ik").cause == "SIGSEGV"
        assert worker.run("SIGKILL").cause == "SIGKILL"
        fresh = worker.run("live")
        assert fresh not in (first, os.getpid())  # a fresh process
        assert worker.run("child") not in (fresh, os.getpid())  # it may start processes
    finally:
        worker.close()
    assert Death(3, "plan").cause == "exit status 3"


def test_a_killed_worker_leaves_no_semaphore_behind(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "killed.py"
    script.write_text(
        "from eval.execution.solo import SoloWorker\n"
        "from tests.eval import solo_tasks\n"
        "if __name__ == '__main__':\n"
        "    worker = SoloWorker(solo_tasks.keep, (), solo_tasks.work)\n"
        "    print(worker.run('SIGKILL', 'plan', True).cause)\n"
        "    worker.close()\n"
    )
    environment = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    done = subprocess.run(
        [sys.executable, str(script)], env=environment, capture_output=True, text=True
    )
    assert done.returncode == 0 and done.stdout == "SIGKILL\n", done.stderr
    assert "leaked semaphore" not in done.stderr  # the resource tracker's, at the script's end


def test_a_pool_worker_ends_soon_after_its_parent_is_killed(tmp_path):
    import subprocess
    import sys
    import time

    pid_file = tmp_path / "worker.pid"
    script = tmp_path / "parent.py"
    script.write_text(
        "import os, signal, threading, time\n"
        "from eval.execution.whereabouts import WatchedPool\n"
        "from tests.eval import solo_tasks\n"
        "if __name__ == '__main__':\n"
        f"    tasks = {{0: ({str(pid_file)!r},)}}\n"
        "    pool = WatchedPool(solo_tasks.tell_and_sleep, tasks, 1, solo_tasks.keep, (), {})\n"
        "    threading.Thread(target=next, args=(pool,), daemon=True).start()  # it waits\n"
        f"    while not os.path.exists({str(pid_file)!r}):\n"
        "        time.sleep(0.1)\n"
        "    os.kill(os.getpid(), signal.SIGKILL)  # as the out-of-memory killer ends a run\n"
    )
    environment = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    with open(tmp_path / "output", "w") as output:  # not a pipe: the worker would hold it open
        done = subprocess.run([sys.executable, str(script)], env=environment, stdout=output,
                              stderr=subprocess.STDOUT)  # fmt: skip
    assert done.returncode == -signal.SIGKILL, (tmp_path / "output").read_text()
    worker = int(pid_file.read_text())
    try:
        for _ in range(100):  # its task sleeps a minute: gone before it, or it waits for ever
            if not _alive(worker):
                break
            time.sleep(0.1)
        assert not _alive(worker)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(worker, signal.SIGKILL)


def test_a_pool_worker_finishes_its_task_through_a_terminal_ctrl_c(tmp_path):
    import threading
    import time

    from eval.execution.whereabouts import WatchedPool

    pid_file = tmp_path / "worker.pid"

    def ctrl_c_once_at_work() -> None:  # a terminal sends SIGINT to every process of the group
        while not pid_file.exists() or not pid_file.read_text():
            time.sleep(0.05)
        os.kill(int(pid_file.read_text()), signal.SIGINT)

    threading.Thread(target=ctrl_c_once_at_work, daemon=True).start()
    pool = WatchedPool(solo_tasks.tell_and_nap, {0: (str(pid_file),)}, 1, solo_tasks.keep, (), {})
    assert list(pool) == [(0, "rested")]  # the run's process decides what Ctrl-C stops


def test_a_pool_closed_early_ends_the_tasks_under_way_rather_than_waiting(tmp_path):
    import time

    from eval.execution.whereabouts import WatchedPool

    quick, slow = tmp_path / "quick.pid", tmp_path / "slow.pid"
    tasks = {0: (str(quick),), 1: (str(slow),)}
    both = {0: solo_tasks.tell_and_nap, 1: solo_tasks.tell_then_finish_late}
    pool = WatchedPool(solo_tasks.call, {k: (both[k], *v) for k, v in tasks.items()}, 2,
                        solo_tasks.keep, (), {})  # fmt: skip
    assert next(pool) == (0, "rested")
    while not slow.exists() or not slow.read_text():
        time.sleep(0.05)
    pool.close()  # as Ctrl-C or a failed task leaves it: an object's decomposition under way
    assert not _alive(int(slow.read_text()))
    assert not Path(f"{slow}.done").exists()  # ended, not waited for


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        status = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return status != "Z"


def test_whereabouts_follow_nested_stages_and_outlive_the_writer():
    where = Whereabouts(2)
    assert where.read() == {}
    where.claim()
    where.task(4)
    assert where.read() == {4: (-1, "start")}
    where.trial(2)
    where.enter("plan")
    where.enter("ik")  # the planner's reachability check
    assert where.read() == {4: (2, "ik")}
    where.leave()
    assert where.read() == {4: (2, "plan")}
    where.enter("build")  # a stage it does not tell apart
    assert where.read() == {4: (2, "start")}


def test_show_replays_a_planner_death_without_planning_it_again(monkeypatch, tmp_path):
    import subprocess
    import sys

    monkeypatch.setenv(plugins.SEGFAULT_ON, "1")  # no view's seed: the run plans as denoun
    run = tmp_path / "run"
    eval.evaluate(objects=("tube",), poses=1, reps=1, methods=(SEGFAULTS,), workers=1).write(run)
    rows = pd.read_parquet(run / "trials.parquet")
    rows.loc[0, "outcome"], rows.loc[0, "planner_error"] = "no_grasp", True
    rows.loc[0, "detail"] = f"{worker_deaths.PLANNER_DEATH} (SIGSEGV), also alone"
    rows.loc[0, [c for c in GRASP if c != "outcome"]] = float("nan")
    rows.to_parquet(run / "trials.parquet", index=False)
    show = "import sys; from eval.cli import main; sys.exit(main(sys.argv[1:]))"
    command = [sys.executable, "-c", show, "show", str(run), "--trial", "0", "--format", "gif"]
    environment = {**os.environ, plugins.SEGFAULT_ON: "all"}  # planned again, it would die
    done = subprocess.run(command, env=environment, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert [p.suffix for p in sorted((run / "show").iterdir())] == [".gif", ".png"]


def test_workers_start_with_one_blas_thread_each_unless_the_user_set_one(monkeypatch):
    from eval.execution.whereabouts import WatchedPool
    from eval.threads import worker_threads

    for name in solo_tasks.THREAD_SETTINGS:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    expected = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "3"}
    pool = WatchedPool(solo_tasks.threads, {0: (), 1: ()}, 2, solo_tasks.keep, (), {})
    assert [settings for _, settings in pool] == [expected, expected]
    solo = SoloWorker(solo_tasks.keep, (), solo_tasks.threads)
    try:
        assert solo.run(0) == expected
    finally:
        solo.close()
    assert "OMP_NUM_THREADS" not in os.environ  # this process's own environment is unchanged
    assert worker_threads() == expected  # what the manifest says the workers started with
