"""What a backend takes: a batch of trials, each an initial state and a control sequence; and,
for a backend fed from a queue, the queue (``Feed``) and a batch in flight (``BatchRun``)."""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

# The state a trial starts from and the backends exchange.
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class SharedModel:
    """One model structure for trials whose own models differ (objects, masses, frictions).

    Attributes:
        model: the padded scene's model (``mjcf.padded``).
        values: per trial, the per-world fields that make ``model`` that trial's own model.
    """

    model: mujoco.MjModel
    values: list[dict[str, np.ndarray]]


@dataclass(frozen=True)
class Stops:
    """Where a trial's outcome may be settled before its end, and how to tell: a trial for which
    ``goes_on`` is false at one of the checkpoints ``at`` may be ended there, the sensors of its
    later checkpoints left NaN; a backend that runs every trial to its end is as right.

    Attributes:
        at: checkpoint indices (columns of ``Batch.checkpoints``), in order.
        goes_on: (..., nsensordata) sensors at such a checkpoint -> (...,) bool.
    """

    at: tuple[int, ...]
    goes_on: Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Batch:
    """Trials of one scene, or of several objects' scenes that share one padded structure.

    Attributes:
        models: the compiled scene of each trial (what the cpu backend simulates); without
            ``shared``, all share one size signature (they differ at most in values such as
            the object's mass or friction).
        initial_states: (n, nstate) full physics states (``STATE_SPEC``).
        controls: n arrays (nstep_i, nu) of actuator controls, one row per physics step.
        checkpoints: (n, k) step indices: the sensors after the control of that step acted.
        shared: the trials' models as one structure with per-trial values, for a backend that
            batches differing models (MuJoCo Warp); ``None`` when ``models`` suffice.
        stops: where trials may end before their controls do (``None``: nowhere).
    """

    models: list[mujoco.MjModel]
    initial_states: np.ndarray
    controls: list[np.ndarray]
    checkpoints: np.ndarray
    shared: SharedModel | None = None
    stops: Stops | None = None

    def padded_controls(
        self, rows: np.ndarray | None = None, length: int | None = None, dtype=np.float64
    ) -> np.ndarray:
        """(len(rows), length, nu) controls of ``rows`` (default: all), ``length`` steps long
        (default: the longest of them); a trial holds its last control to the end."""
        rows = np.arange(len(self.controls)) if rows is None else rows
        length = length or max(len(self.controls[r]) for r in rows)
        out = np.empty((len(rows), length, self.models[0].nu), dtype=dtype)
        for i, row in enumerate(rows):
            controls = self.controls[row]
            out[i, : len(controls)] = controls
            out[i, len(controls) :] = controls[-1]
        return out


def initial_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The full physics state of ``data`` as a backend starts from it."""
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    return state


def alone(simulate: Callable[[queue.Queue, Callable], object], batch: Batch) -> np.ndarray:
    """``batch``'s sensors from a backend loop that takes its batches from a queue
    (``run_queue``'s signature): the batch alone on a queue of its own."""
    jobs: queue.Queue = queue.Queue()
    jobs.put((None, batch))
    jobs.put(None)
    results: dict = {}
    simulate(jobs, results.__setitem__)
    return results[None]


class BatchRun:
    """A batch in flight: the sensors of its trials that have run, and whom to tell when all
    have (``done(key, sensors)``, ``run_queue``'s callback)."""

    def __init__(self, key, batch: Batch, done: Callable[[object, np.ndarray], None]) -> None:
        self.key, self.batch, self.done = key, batch, done
        nsensordata = batch.models[0].nsensordata
        self.out = np.empty((len(batch.controls), batch.checkpoints.shape[1], nsensordata))
        self.running = 0

    def finish(self, row: int, sensors: np.ndarray) -> None:
        """Trial ``row`` has run (a pool's trials end one by one)."""
        self.out[row] = sensors
        self.running -= 1
        if not self.running:
            self.done(self.key, self.out)


class Feed:
    """The queue of ``(key, batch)`` jobs, whether it has ended, and the seconds spent waiting
    on it (time not spent simulating)."""

    def __init__(self, jobs: queue.Queue) -> None:
        self.jobs, self.more, self.idle = jobs, True, 0.0

    def take(self, wait: bool):
        """The next job; None when none is there yet (``wait`` false) or the queue has ended."""
        if not self.more:
            return None
        asked = time.perf_counter()
        try:
            job = self.jobs.get(block=wait)
        except queue.Empty:
            return None
        finally:
            if wait:
                self.idle += time.perf_counter() - asked
        self.more = job is not None
        return job
