"""Where each worker process of a pool is (its shard, the trial in it, the stage), kept in shared
memory so that it can still be read once a process has died and taken the pool with it."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass

from tqdm import tqdm

from eval.threads import one_thread_each
from eval.trial.time_limit import WatchdogTimer

# where a worker is in a shard; "start": its scene; "hung": ended by its Watchdog in the planner
STAGES = ("start", "render", "plan", "ik", "hung")
PARENT_CHECK_SECONDS = 1.0  # how often a worker looks whether its parent still lives


class Whereabouts:
    """Where each process of a pool is: its shard (task number), the trial's index in it and the
    stage, one slot of shared memory per process, still readable once the pool has died.

    Created in the parent and handed to each worker as it starts (``claim``)."""

    def __init__(self, processes: int) -> None:
        context = multiprocessing.get_context("spawn")
        self._slots = context.Array("q", [-1] * (3 * processes), lock=False)
        self._claimed = context.Value("i", 0)
        self._slot = -1
        self._stages: list[int] = []

    def claim(self) -> None:
        """Takes this process's slot (called once, in the worker)."""
        with self._claimed.get_lock():
            self._slot = self._claimed.value
            self._claimed.value += 1

    def task(self, task: int) -> None:
        """The worker starts shard ``task`` (building its object's scene first)."""
        self._stages = []
        self._write(task, -1, 0)

    def trial(self, index: int) -> None:
        """The worker starts the shard's trial ``index``."""
        self._stages = []
        self._write(self._slots[3 * self._slot], index, 0)

    def enter(self, stage: str) -> None:
        """The worker enters ``stage`` (nested: the planner's reachability check is IK; a
        stage not in ``STAGES`` counts as ``start``)."""
        self._stages.append(STAGES.index(stage) if stage in STAGES else 0)
        self._slots[3 * self._slot + 2] = self._stages[-1]

    def leave(self) -> None:
        """The worker is back in the stage around the one it leaves."""
        self._stages.pop()
        self._slots[3 * self._slot + 2] = self._stages[-1] if self._stages else 0

    def hung(self) -> None:
        """The worker is being ended, stuck in its planner past the time limit."""
        self._slots[3 * self._slot + 2] = STAGES.index("hung")

    def _write(self, task: int, index: int, stage: int) -> None:
        base = 3 * self._slot
        self._slots[base : base + 3] = [task, index, stage]

    def read(self) -> dict[int, tuple[int, str]]:
        """Task number -> (index of the trial it was in, -1 while building; its stage) for each
        process that had started one."""
        slots = list(self._slots)
        return {
            slots[i]: (slots[i + 1], STAGES[slots[i + 2]])
            for i in range(0, len(slots), 3)
            if slots[i] >= 0
        }


@dataclass
class WatchedTimer(WatchdogTimer):
    """A pool worker's timer that keeps its ``Whereabouts`` at each stage it times, and notes
    ``hung`` there before its watchdog ends the process.

    Attributes:
        whereabouts: the worker's slot.
    """

    whereabouts: Whereabouts | None = None

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Times the block as ``name`` (see ``WatchdogTimer.stage``), the process noted in it."""
        self.whereabouts.enter(name)
        try:
            with super().stage(name):
                yield
        finally:
            self.whereabouts.leave()

    def hung(self) -> None:
        """Notes that the watchdog ends the process in the planner."""
        self.whereabouts.hung()


def start_worker(initializer: Callable, *args) -> None:
    """A worker's start: ``initializer(*args)``, after three things of its own. Ctrl-C ignored:
    a terminal sends it to the whole process group, and the run's process is the one that
    stops the run (a worker it reached printed a ``KeyboardInterrupt`` traceback and lost the
    batch under way). tqdm's lock, whose default is a named semaphore that a worker killed (a
    segfault, SIGKILL) leaves behind for a "leaked semaphore objects" warning at the run's end.
    And a thread that ends the worker once its parent has gone (killed, the out-of-memory
    killer's choice): the pool's pipes are held open by the workers themselves, so nothing else
    would tell them and they would wait, each with its scene in memory, for ever."""
    if threading.current_thread() is threading.main_thread():  # a thread (a test's pool) cannot
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    tqdm.set_lock(threading.RLock())
    parent = os.getppid()
    threading.Thread(target=_end_with, args=(parent,), daemon=True, name="parent-watch").start()
    initializer(*args)


def _end_with(parent: int) -> None:
    """Ends this process once ``parent`` is no longer its parent (it died; another adopted it)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_SECONDS)
    os._exit(1)


class SpawnedWorkers:
    """A pool's worker processes, spawned and started (``initializer(*initargs, whereabouts)``)
    at once, before their tasks are known: a run's workers import and start while the main
    process sets up its backend and objects. ``WatchedPool`` takes them over; ``close`` ends
    them where it never did."""

    def __init__(self, processes: int, initializer: Callable, initargs: tuple) -> None:
        self.whereabouts = Whereabouts(processes)
        self.executor = ProcessPoolExecutor(
            processes,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=start_worker,
            initargs=(initializer, *initargs, self.whereabouts),
        )
        with one_thread_each():  # spawned as tasks are submitted: one each, none of them work
            for _ in range(processes):
                self.executor.submit(os.getpid)

    def close(self, wait: bool = False) -> None:
        """Ends the workers: those at a task (or still starting) terminated, unless ``wait``
        for them to finish."""
        # The executor's own record (private; Python 3.14 adds terminate_workers): without it,
        # as in a pool of threads standing in for one, the tasks under way are left to finish.
        workers = list((getattr(self.executor, "_processes", None) or {}).values())
        self.executor.shutdown(wait=wait, cancel_futures=True)
        if not wait:
            for worker in workers:
                worker.terminate()
            for worker in workers:
                worker.join()


class WatchedPool:
    """``(task, function(task, *tasks[task]))`` as each task finishes, in a pool of at most
    ``processes`` spawned workers, each started by ``initializer(*initargs, whereabouts)``
    (or in the workers ``spawned`` has started so), until all have finished or a worker has
    died (which breaks the pool); ``where`` then holds where each worker was
    (``Whereabouts.read``). The tasks are handed to the workers at once, before the first
    result is asked for: a run makes its backend meanwhile. Closed early (Ctrl-C, a failure),
    it starts no more tasks and ends those under way: their results would go unread, and an
    object's decomposition may take minutes."""

    def __init__(
        self,
        function: Callable,
        tasks: dict[int, tuple],
        processes: int,
        initializer: Callable,
        initargs: tuple,
        where: dict[int, tuple[int, str]],
        spawned: SpawnedWorkers | None = None,
    ) -> None:
        self._spawned = spawned or SpawnedWorkers(min(processes, len(tasks)), initializer, initargs)
        self._finished = False
        try:
            pool = self._spawned.executor
            futures = {pool.submit(function, task, *tasks[task]): task for task in tasks}
        except BaseException:
            self.close()
            raise
        self._results = self._as_finished(futures, where)

    def __iter__(self) -> WatchedPool:
        return self

    def __next__(self) -> tuple[int, object]:
        return next(self._results)

    def close(self) -> None:
        """Ends the workers: they finish once every task has, else are ended at once."""
        self._spawned.close(wait=self._finished)

    def _as_finished(self, futures: dict, where: dict) -> Iterator[tuple[int, object]]:
        died = False
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except BrokenProcessPool:  # a worker died: the others' results still come
                    died = True
                    continue
                yield futures[future], result
            if died:
                where.update(self._spawned.whereabouts.read())
            self._finished = True
        finally:
            self.close()
