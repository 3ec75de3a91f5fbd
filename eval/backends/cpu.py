"""The reference backend: C MuJoCo through ``mujoco.rollout``, on a pool of threads.

A batch holds one object's trials (C MuJoCo takes one model's data at a time), and a dataset run
has few trials an object: a batch of two trials would keep two of sixteen cores busy. So every
batch is cut into pieces of a few trials, and the pieces of one batch after another are
simulated side by side on ``workers`` threads (``rollout`` releases the GIL), one thread a piece,
the next batch taken as the last one's pieces are handed out: the cores stay busy whatever the
number of objects, and the batches not begun stay queued.
"""

from __future__ import annotations

import collections
import os
import queue
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait

import mujoco
import numpy as np
from mujoco import rollout

from eval.backends.batch import Batch, alone

# Most trials in a piece (a piece is one thread's work): a trial takes ~0.2 s here, a piece's
# set-up (its MjData, the rollout call) about a millisecond.
PIECE_TRIALS = 4
POLL_SECONDS = 0.05  # how often the loop looks for new batches while pieces run
IN_FLIGHT = 2  # pieces handed to each thread at a time: one running, one ready to follow

Done = Callable[[object, np.ndarray], None]  # called with a batch's key and its sensors


class CpuBackend:
    """Runs batches with ``mujoco.rollout`` on ``workers`` threads (0: every core)."""

    name = "cpu"
    pads_objects = False  # a batch of one object's trials: C MuJoCo takes a model per trial
    mesh_slots = False
    takes_queue = True

    def __init__(self, workers: int = 0, chunk: int = 32) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.chunk = chunk

    def record(self) -> dict:
        """The manifest's ``backend`` entry."""
        return {"name": self.name, "threads": self.workers, "precision": "float64"}

    def run(self, batch: Batch) -> np.ndarray:
        """Sensor data (n, k, nsensordata) at each trial's checkpoints; NaN from divergence on."""
        return alone(self._simulate_jobs, batch)

    def run_queue(self, jobs: queue.Queue, done: Done) -> float:
        """Simulates the batches put on ``jobs`` as ``(key, batch)`` until a ``None``, calling
        ``done(key, sensors)`` (``run``'s result) in this thread as each batch completes.
        Returns the seconds spent simulating (not waiting for batches)."""
        return self._simulate_jobs(jobs, done)

    def _simulate_jobs(self, jobs: queue.Queue, done: Done) -> float:
        # A batch is taken off ``jobs`` only once the last one's pieces are all handed to the
        # threads, and at most ``IN_FLIGHT`` pieces a thread are handed out: the batches not
        # begun stay queued, where a stopped run drops them (``eval.execution.local``).
        running: dict[Future, tuple[_Pending, np.ndarray]] = {}
        backlog: collections.deque[tuple[_Pending, np.ndarray]] = collections.deque()
        more, idle, start = True, 0.0, time.perf_counter()
        with ThreadPoolExecutor(self.workers, thread_name_prefix="rollout") as threads:
            while more or running or backlog:
                while more and not backlog:
                    waited = time.perf_counter()
                    try:
                        job = jobs.get(block=not running)
                    except queue.Empty:
                        break
                    if not running:
                        idle += time.perf_counter() - waited
                    if job is None:
                        more = False
                        break
                    pieces = self._pieces(len(job[1].controls))
                    pending = _Pending(*job, pieces=len(pieces))
                    if not pieces:  # an empty batch is done as it comes
                        done(pending.key, pending.out)
                    backlog.extend((pending, rows) for rows in pieces)
                while backlog and len(running) < IN_FLIGHT * self.workers:
                    pending, rows = backlog.popleft()
                    running[threads.submit(_simulate, pending.batch, rows)] = pending, rows
                finished, _ = wait(running, timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
                for future in finished:
                    pending, rows = running.pop(future)
                    pending.out[rows] = future.result()
                    pending.left -= 1
                    if pending.left == 0:
                        done(pending.key, pending.out)
        return time.perf_counter() - start - idle

    def _pieces(self, trials: int) -> list[np.ndarray]:
        """The trials' rows cut into pieces of at most ``PIECE_TRIALS``, as many as the threads
        where there are fewer trials than that."""
        size = max(1, min(PIECE_TRIALS, trials // self.workers))
        return [np.arange(i, min(i + size, trials)) for i in range(0, trials, size)]


class _Pending:
    """A batch whose pieces are being simulated: its key, its sensors so far, pieces left."""

    def __init__(self, key: object, batch: Batch, pieces: int) -> None:
        self.key, self.batch, self.left = key, batch, pieces
        width = batch.models[0].nsensordata if batch.models else 0
        self.out = np.empty((len(batch.controls), batch.checkpoints.shape[1], width))


def _simulate(batch: Batch, rows: np.ndarray) -> np.ndarray:
    """The checkpoint sensors of trials ``rows`` of ``batch``, on one thread."""
    model = batch.models[rows[0]]
    states, sensors = rollout.rollout(
        [batch.models[i] for i in rows],
        mujoco.MjData(model),
        batch.initial_states[rows],
        batch.padded_controls(rows),
        control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
    )
    # Sensors are not recomputed from a NaN state: blank them once the state diverged.
    diverged = np.logical_or.accumulate(~np.isfinite(states).all(axis=-1), axis=1)
    sensors[diverged] = np.nan
    return sensors[np.arange(len(rows))[:, None], batch.checkpoints[rows]]
