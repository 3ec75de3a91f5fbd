"""The reference backend: C MuJoCo through ``mujoco.rollout``, on a pool of threads.

A batch holds one object's trials (C MuJoCo takes one model's data at a time), and a dataset run
has few trials an object: a batch of two trials would keep two of sixteen cores busy. So every
batch is cut into pieces of a few trials, and the pieces of one batch after another are
simulated side by side on ``workers`` threads (``rollout`` releases the GIL), one thread a piece,
the next batch taken as the last one's pieces are handed out: the cores stay busy whatever the
number of objects, and the batches not begun stay queued. A trial is rolled out to each of the
batch's stops in turn (``Batch.stops``), the solver's warm start carried from piece to piece, so
a trial that goes on has the sensors of one whole rollout to the bit, and one whose outcome is
settled at a stop is not simulated past it.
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
CONTROLS = int(mujoco.mjtState.mjSTATE_CTRL)  # a rollout's controls are the actuators' only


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
    data = mujoco.MjData(batch.models[rows[0]])
    if batch.stops is not None:
        return np.array([_until_settled(batch, row, data) for row in rows])
    states, sensors = rollout.rollout(
        [batch.models[i] for i in rows],
        data,
        batch.initial_states[rows],
        batch.padded_controls(rows),
        control_spec=CONTROLS,
    )
    sensors[_diverged(states)] = np.nan
    return sensors[np.arange(len(rows))[:, None], batch.checkpoints[rows]]


def _until_settled(batch: Batch, row: int, data: mujoco.MjData) -> np.ndarray:
    """Trial ``row``'s checkpoint sensors, its rollout stopped at the first of ``batch.stops``
    where it does not go on (NaN after it)."""
    model, controls, marks = batch.models[row], batch.controls[row], batch.checkpoints[row]
    out = np.full((len(marks), model.nsensordata), np.nan)
    state, warmstart, start = batch.initial_states[row], None, 0
    for stop in (*batch.stops.at, None):
        end = len(controls) if stop is None else marks[stop] + 1
        # the solver's warm start carried over: the pieces' sensors are the whole rollout's
        states, sensors = rollout.rollout(
            model, data, state, controls[None, start:end], control_spec=CONTROLS,
            initial_warmstart=warmstart,
        )  # fmt: skip
        diverged = _diverged(states)[0]
        sensors[0, diverged] = np.nan
        inside = (marks >= start) & (marks < end)
        out[inside] = sensors[0, marks[inside] - start]
        if diverged[-1] or (stop is not None and not batch.stops.goes_on(out[stop])):
            break
        state, warmstart, start = states[0, -1], data.qacc_warmstart.copy()[None], end
    return out


def _diverged(states: np.ndarray) -> np.ndarray:
    """(n, nstep) whether each rollout's state has been non-finite by each step: sensors are
    not recomputed from a NaN state, so they are blanked from there on."""
    return np.logical_or.accumulate(~np.isfinite(states).all(axis=-1), axis=1)
