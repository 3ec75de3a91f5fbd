"""The backend fed as trials are planned: each batch handed to a simulation thread as soon as it
is full (or its group's last shard is in), so physics overlaps the planning of the next trials."""

from __future__ import annotations

import queue
import threading
from collections import Counter, defaultdict
from collections.abc import Callable

from tqdm import tqdm

from eval.execution.points import Point
from eval.trial.prepare import Pending


def take_full_batches(ready: list[Pending], size: int) -> list[list[Pending]]:
    """The batches of ``size`` trials that ``ready`` holds, taken out of it; the rest waits
    (a batch a little over the backend's chunk would cost it a second, mostly padded chunk)."""
    full = len(ready) // size * size
    batches = [ready[i : i + size] for i in range(0, full, size)]
    del ready[:full]
    return batches


class Simulator:
    """A thread that simulates the queued batches on the backend: one after another, or
    handed to a backend that takes a queue (``run_queue``) as they come."""

    def __init__(self, loop: Callable[[queue.Queue], None]) -> None:
        self.jobs: queue.Queue = queue.Queue()
        self.error: BaseException | None = None
        self._loop = loop
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self._loop(self.jobs)
        except BaseException as exc:  # re-raised in the main thread by close() or put()
            self.error = exc

    def put(self, job: object) -> None:
        """Queues a job (the queue is unbounded: the producer never waits).

        Raises:
            BaseException: the simulation thread's error, once it has failed: planning more
                trials would be for nothing.
        """
        if self.error is not None:
            raise self.error
        self.jobs.put(job)

    def drop_queued(self) -> None:
        """Forgets the jobs not yet started: only the one under way is finished."""
        try:
            while True:
                self.jobs.get_nowait()
        except queue.Empty:
            pass

    def close(self) -> None:
        """Waits for the jobs queued; stopped while waiting (Ctrl-C), drops them and leaves
        the thread to end with the one under way."""
        self.jobs.put(None)
        try:
            self.thread.join()
        except BaseException:
            self.drop_queued()
            self.jobs.put(None)  # the end, dropped with them
            raise
        if self.error is not None:
            raise self.error


class Batcher:
    """Fills the backend's batches as the workers' shards come back, and hands each full one
    (or a group's last, once all its shards are in) to the simulation thread. A group is a
    point's trials of one object, or of the objects that share a padded structure."""

    def __init__(self, points: list[Point], bar: tqdm) -> None:
        self.points = points
        self.bar = bar
        self.ready: dict[tuple, list[Pending]] = defaultdict(list)
        self.trials_left: Counter = Counter()
        self._planned = 0
        backend = points[0].simulation.backend
        self._queued = backend.takes_queue

        def one_by_one(jobs: queue.Queue) -> None:
            while (job := jobs.get()) is not None:
                number, pending = job
                points[number].add(points[number].simulation.run(pending, bar))

        def as_they_come(jobs: queue.Queue) -> None:
            def done(key: tuple, traces) -> None:
                number, group = key
                points[number].add(points[number].simulation.record(group, traces, bar))

            seconds = backend.run_queue(jobs, done)
            for point in points:
                point.timer.seconds["physics"] += seconds

        self._simulator = Simulator(as_they_come if self._queued else one_by_one)

    def _group(self, number: int, name: str) -> tuple:
        """The batch a trial of object ``name`` of point ``number`` joins."""
        return number, self.points[number].simulation.structure(name)

    def expect(self, shards) -> None:
        """Counts the trials each batch group waits for (``shards``: point number, object,
        trials)."""
        for number, name, trials in shards:
            self.trials_left[self._group(number, name)] += trials

    def add(self, number: int, name: str, result: tuple, trials: int) -> None:
        """``trials`` of object ``name`` of point ``number`` are prepared: ``result`` holds the
        rows of those that ended before simulation, the trials to simulate and the seconds per
        stage they took."""
        done, pending, seconds = result
        point = self.points[number]
        point.timer.milestones.reach("first trials planned")
        point.add(done)
        self._planned += len(done) + len(pending)
        self.bar.set_postfix_str(f"planned {self._planned}", refresh=False)
        self.bar.update(len(done))
        for stage, value in seconds.items():
            point.timer.seconds[stage] += value
        key = self._group(number, name)
        self.ready[key].extend(pending)
        self.trials_left[key] -= trials
        for batch in take_full_batches(self.ready[key], point.simulation.backend.chunk):
            self._submit(number, batch)
        if self.ready[key] and not self.trials_left[key]:
            self._submit(number, self.ready.pop(key))

    def _submit(self, number: int, pending: list[Pending]) -> None:
        if self._queued:
            job = (number, pending), self.points[number].simulation.batch(pending)
        else:
            job = number, pending
        self._simulator.put(job)

    def abandon(self) -> None:
        """Drops the batches queued and not yet started (a run stopped or failed)."""
        self._simulator.drop_queued()

    def close(self) -> None:
        """Waits for the simulation thread (re-raising its error)."""
        self._simulator.close()
