"""A worker process that dies (a plug-in's C extension segfaulting, the kernel's out-of-memory
killer) takes its whole ``ProcessPoolExecutor`` with it: every shard under way fails as
``BrokenProcessPool``, the one that killed it among them.

So each worker keeps where it is (its shard, the trial in it, the stage: a slot of shared
memory, ``Whereabouts``). After a death the run prepares each trial that was under way again,
once per method, alone in a process of its own (``SoloWorker``): a method whose trial kills that
process too in its planner gets the trial's row as ``no_grasp`` with ``planner_error`` and the
signal, the other methods their rows as they would have been, and the shards' other trials go to
a new pool. A worker its ``Watchdog`` ended (a planner stuck in C code past the time limit) is
handled alike, its row a time-out. A death that is not a planner's (rendering, IK), or a planner
that kills its process on ``DEATHS_BEFORE_STOP`` trials, stops the run with one line (its rows
kept in the journal).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from tqdm import tqdm

from eval.errors import WorkerDiedError
from eval.execution.solo import Death, SoloWorker
from eval.trial.time_limit import PLAN_TIMEOUT

DEATHS_BEFORE_STOP = 10  # trials a planner kills its process on, alone, before the run stops
PLANNER_DEATH = "the worker process died in the planner"  # how such a row's detail begins
IDLE_DEATHS_BEFORE_STOP = 3  # pools in a row that die between trials before the run stops


def start_death(what: str) -> WorkerDiedError:
    """The error of worker processes that died before any ``what`` was under way."""
    return WorkerDiedError(
        f"a worker process died as it started, before any {what}; a script that calls "
        'eval.evaluate must call it under `if __name__ == "__main__":` (each worker imports the '
        "script again), or pass workers=1"
    )


def _death_error(death: Death, where: str) -> WorkerDiedError:
    """The error of a death that is not a planner's (``where``: the object and trial)."""
    doing = {"start": "building the scene", "render": "rendering the view", "ik": "solving the IK"}
    return WorkerDiedError(
        f"a worker process died ({death.cause}) {doing.get(death.stage, death.stage)} for "
        f"{where}, also when it ran alone"
    )


Task = tuple  # (point numbers, object name, its parts, the shard's trials)
Delivery = Callable[[int, str, tuple[list[dict], list, dict], int], None]


class Isolation:
    """Prepares, method by method in a ``SoloWorker``, the trial each shard of a dead pool was
    in, and says which of the shards' trials are left for the next pool.

    Args:
        points: the run's points (their configs, prepared objects).
        worker: the solo process, running the pool's task function.
    """

    def __init__(self, points: list, worker: SoloWorker) -> None:
        self._points = points
        self._worker = worker
        self._deaths: dict[str, list[str]] = {}
        self._idle_deaths = 0

    def retry(
        self, left: dict[int, Task], where: dict[int, tuple[int, str]], deliver: Delivery
    ) -> dict[int, Task]:
        """The tasks of ``left`` (those the dead pool had not finished) less the trial each of
        them was in (``where``: task -> trial index, stage), which is prepared here and handed to
        ``deliver(point, object, (rows, pending, seconds), 1)``.

        Raises:
            WorkerDiedError: no process had started a shard (a script without a main guard),
                pools died between trials ``IDLE_DEATHS_BEFORE_STOP`` times in a row, a
                trial's process died alone outside its planner, or a planner has killed its
                process on ``DEATHS_BEFORE_STOP`` trials.
        """
        started = [task for task in left if task in where]
        if not where:  # no process had taken a shard: they died as they started
            raise start_death("trial")
        if not started:  # it died between shards: no trial to set aside
            self._idle_deaths += 1
            if self._idle_deaths >= IDLE_DEATHS_BEFORE_STOP:
                raise WorkerDiedError(
                    f"worker processes died {self._idle_deaths} times in a row between trials "
                    "(the out-of-memory killer?); give fewer --workers"
                )
            tqdm.write(
                "graspeval: a worker process died between trials: the trials left go to a new pool",
                file=sys.stderr,
            )
            return dict(left)
        self._idle_deaths = 0
        others = sum(len(left[task][3]) for task in left) - len(started)
        hung = any(where[task][1] == "hung" for task in started)
        died = "was ended, its planner stuck past --plan-timeout," if hung else "died"
        tqdm.write(
            f"graspeval: a worker process {died} with {len(started)} trial(s) under way: each is "
            f"prepared again alone, method by method, and the other {others} in a new pool",
            file=sys.stderr,
        )
        left = dict(left)
        for task in started:
            numbers, name, parts, trials = left[task]
            index = max(where[task][0], 0)  # died building the scene: its first trial alone
            trial = trials[index]
            for number in numbers:  # whichever point's planning it died in
                deliver(number, name, self._alone(task, number, name, parts, trial), 1)
            rest = [*trials[:index], *trials[index + 1 :]]
            if rest:
                left[task] = (numbers, name, parts, rest)
            else:
                del left[task]
        return left

    def close(self) -> None:
        """Ends the solo process, if one was started."""
        self._worker.close()

    def _alone(self, task: int, number: int, name: str, parts, trial) -> tuple:
        """``trial`` prepared method by method; a method whose process dies gets its row."""
        from eval.trial.prepare import trial_columns
        from eval.trial.rows import trial_row

        point = self._points[number]
        rows, pending, seconds = [], [], {}
        for method in point.config.methods:
            result = self._worker.run(task, (number,), name, parts, [trial], (method,))
            if isinstance(result, Death):
                where = f"object {name}'s trial {trial.trial} ({method})"
                if result.stage == "hung":  # its Watchdog ended it: a time-out, not a crash
                    limit = point.config.plan_timeout
                    detail = f"{PLAN_TIMEOUT} {limit:g} s and did not return, also alone"
                elif result.stage == "plan":
                    self._count(method, result, where)
                    detail = f"{PLANNER_DEATH} ({result.cause}), also alone"
                else:
                    raise _death_error(result, where)
                item = point.simulation.prepared[name]
                row = trial_row(trial, method) | trial_columns(item, point.config, trial)
                rows.append(row | {"outcome": "no_grasp", "detail": detail, "planner_error": True})
                continue
            ((done, planned, spent),) = result  # the one point's
            rows += done
            pending += planned
            for stage, value in spent.items():
                seconds[stage] = seconds.get(stage, 0.0) + value
        return rows, pending, seconds

    def _count(self, method: str, death: Death, where: str) -> None:
        deaths = self._deaths.setdefault(method, [])
        deaths.append(where)
        if len(deaths) >= DEATHS_BEFORE_STOP:
            raise WorkerDiedError(
                f"planner {method} killed its worker process ({death.cause}) on {len(deaths)} "
                f"trials, each also when it ran alone (the first: {deaths[0]}); mend it or "
                "leave it out of --methods"
            )
