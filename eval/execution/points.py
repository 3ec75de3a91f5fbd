"""Runs executed together: each a ``Point`` (a sweep's point, or a run on its own) with its
config, simulation and rows, all sharing one backend, so a sweep on MJX plans every point's
trials in one set of workers and simulates them in one pool of worlds (one model structure for
points that share their objects), each point's rows handed on as soon as they are complete."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from eval.backends import Backend
from eval.config import RunConfig
from eval.execution.batches import Simulation, padded_scenes, shards
from eval.execution.journal import RowJournal
from eval.execution.object_workers import build_in_workers
from eval.timer import Timer
from eval.trial.objects import (
    PreparedObject,
    objects_key,
    prepare_objects,
    warn_fewer_poses,
    warn_skipped,
)
from eval.trial.prepare import same_views, trial_specs
from eval.trial.protocol import ProtocolConfig
from eval.trial.sampling import TrialSpec
from eval.trial.time_limit import count_timeouts
from mjcf.padded import PaddedScenes


@dataclass
class Point:
    """One run of several executed together.

    Attributes:
        config: the run's fields.
        simulation: its objects, protocol, the shared backend and its timer.
        trials: its trials.
        finished: called once with the point's rows (ordered) when the last one is in.
        journal: where its rows are kept as they come, for a re-run to resume from.
        rows: the rows so far (those the journal held whole, then the new ones).
        left: the trials to run (all but those the journal held).
    """

    config: RunConfig
    simulation: Simulation
    trials: list[TrialSpec]
    finished: Callable[[list[dict]], None] | None = None
    journal: RowJournal | None = None
    rows: list[dict] = field(default_factory=list)
    left: list[TrialSpec] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _timeouts: dict[str, int] = field(default_factory=dict, repr=False)  # per method

    def __post_init__(self) -> None:
        if self.journal is None:
            self.left = list(self.trials)
        else:
            self.rows, self.left = self.journal.resume(self.trials, len(self.config.methods))

    @property
    def expected(self) -> int:
        """Rows the point makes: one a trial and method."""
        return len(self.trials) * len(self.config.methods)

    @property
    def timer(self) -> Timer:
        return self.simulation.timer

    def add(self, rows: list[dict]) -> None:
        """Rows of the point (from the main process or the simulation thread).

        Raises:
            PlannerTimeoutError: a planner has run past its time limit on too many trials.
        """
        with self._lock:
            self.rows.extend(rows)
            if self.journal is not None:
                self.journal.add(rows)
            count_timeouts(rows, self._timeouts, self.config.plan_timeout)
            complete = rows and len(self.rows) == self.expected
        if complete and self.finished is not None:
            self.finished(self.ordered())

    def ordered(self) -> list[dict]:
        """The rows by trial, then in the order of the methods."""
        return ordered(self.rows, self.config)


def ordered(rows: list[dict], config: RunConfig) -> list[dict]:
    """``rows`` by trial, then in the order of ``config.methods``."""
    return sorted(rows, key=lambda r: (r["trial"], config.methods.index(r["method"])))


def prepare_points(
    configs: list[RunConfig],
    protocol: ProtocolConfig,
    backend: Backend | None = None,
    finished: Callable[[int, list[dict]], None] | None = None,
    journals: list[RowJournal | None] | None = None,
) -> list[Point]:
    """The points of ``configs``, objects built once per ``objects_key``, on ``backend``, or on
    none yet (``attach_backend`` gives them theirs: a run's workers plan while it is made);
    ``finished(number, rows)`` is called as each point completes; ``journals`` (one a config,
    or None) keep their rows and resume them."""
    built: dict[tuple, tuple[dict[str, PreparedObject], dict]] = {}
    points = []
    for number, config in enumerate(configs):
        timer = Timer()
        key = objects_key(config)
        if key not in built:
            parts, skipped = build_in_workers(config)
            prepared = prepare_objects(config, timer, skipped=skipped, parts=parts)
            warn_skipped(skipped)
            warn_fewer_poses(config, prepared)
            built[key] = prepared, skipped
        prepared, skipped = built[key]
        timer.skipped = dict(skipped)
        simulation = Simulation(prepared, protocol, None, None, timer)
        done = None if finished is None else (lambda rows, n=number: finished(n, rows))
        journal = journals[number] if journals else None
        points.append(Point(config, simulation, trial_specs(config, prepared), done, journal))
    if backend is not None:
        attach_backend(points, backend)
    return points


def attach_backend(points: list[Point], backend: Backend) -> None:
    """Puts ``points`` on ``backend``, with the padded scenes of their objects where it pads
    them (once for points that share their objects: they share a pool of worlds)."""
    padded: dict[tuple, PaddedScenes | None] = {}
    for point in points:
        key = objects_key(point.config)
        if key not in padded:
            padded[key] = padded_scenes(point.simulation.prepared, point.config, backend)
        point.simulation.backend, point.simulation.padded = backend, padded[key]


def point_tasks(points: list[Point]) -> list[tuple]:
    """The shards of every point's trials left, as tasks ``(point numbers, object, its parts,
    trials)``: one task for the same shard of points with the same views (``same_views``: a
    sweep over h or the crop box), whose trials are rendered once for all of them."""
    tasks: list[list] = []
    alike: dict[tuple, list[list]] = {}  # (object, shard) -> the tasks of that shard
    for number, point in enumerate(points):
        for name, shard in shards(tuple(point.simulation.prepared), point.left):
            twins = alike.setdefault((name, tuple(shard)), [])
            task = next(
                (t for t in twins if same_views(points[t[0][0]].config, point.config)), None
            )
            if task is None:
                task = [[], name, point.simulation.prepared[name].parts, shard]
                twins.append(task)
                tasks.append(task)
            task[0].append(number)
    return [(tuple(numbers), *rest) for numbers, *rest in tasks]
