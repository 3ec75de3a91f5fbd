"""The reference backend: C MuJoCo through ``mujoco.rollout``, multithreaded."""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import rollout

from eval.backends.batch import Batch


class CpuBackend:
    """Runs batches with ``mujoco.rollout`` on ``workers`` threads (0: every core)."""

    name = "cpu"
    pads_objects = False  # a batch of one object's trials: C MuJoCo takes a model per trial
    takes_queue = False

    def __init__(self, workers: int = 0, chunk: int = 32) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.chunk = chunk

    def record(self) -> dict:
        """The manifest's ``backend`` entry."""
        return {"name": self.name, "threads": self.workers, "precision": "float64"}

    def run(self, batch: Batch) -> np.ndarray:
        """Sensor data (n, k, nsensordata) at each trial's checkpoints; NaN from divergence on."""
        model = batch.models[0]
        datas = [mujoco.MjData(model) for _ in range(self.workers)]
        n = len(batch.controls)
        out = np.empty((n, batch.checkpoints.shape[1], model.nsensordata))
        for start in range(0, n, self.chunk):
            stop = min(start + self.chunk, n)
            states, sensors = rollout.rollout(
                batch.models[start:stop],
                datas,
                batch.initial_states[start:stop],
                batch.padded_controls(np.arange(start, stop)),
                control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
            )
            # Sensors are not recomputed from a NaN state: blank them once the state diverged.
            diverged = np.logical_or.accumulate(~np.isfinite(states).all(axis=-1), axis=1)
            sensors[diverged] = np.nan
            rows = np.arange(stop - start)[:, None]
            out[start:stop] = sensors[rows, batch.checkpoints[start:stop]]
        return out
