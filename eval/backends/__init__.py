"""Simulation backends: each runs a batch of (initial state, control sequence) trials of one
model and returns the sensors at each trial's checkpoints."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from eval.backends.batch import STATE_SPEC, Batch, SharedModel, Stops, initial_state

if TYPE_CHECKING:
    from eval.config import RunConfig

__all__ = [
    "STATE_SPEC",
    "Backend",
    "Batch",
    "SharedModel",
    "Stops",
    "initial_state",
    "make_backend",
]


class Backend(Protocol):
    """What the run asks of a backend; its capabilities are attributes, not probed methods.

    Attributes:
        name: the backend's name in the manifest.
        chunk: trials it steps together (the batches the host fills are sized to it).
        pads_objects: it batches several objects' scenes on one padded structure
            (``Batch.shared``); otherwise a batch holds one object's trials.
        mesh_slots: its padded structures point a few hull geoms at each world's meshes
            (``mjcf.padded``), so a structure's step costs the same for any number of
            objects and one structure takes them all.
        takes_queue: it also has ``run_queue(jobs, done) -> seconds``, taking ``(key, batch)``
            jobs from a queue until ``None`` as they fill, stepping them side by side and
            calling ``done(key, traces)`` for each; otherwise batches run one by one.
    """

    name: str
    chunk: int
    pads_objects: bool
    mesh_slots: bool
    takes_queue: bool

    def run(self, batch: Batch) -> np.ndarray:
        """Sensor data (n, k, nsensordata) at each trial's checkpoints (NaN: diverged, or
        after the checkpoint where the trial was ended, ``Batch.stops``)."""
        ...

    def record(self) -> dict:
        """The manifest's ``backend`` entry."""
        ...


def make_backend(config: RunConfig) -> Backend:
    """The backend named by the run configuration."""
    if config.backend == "cpu":
        from eval.backends.cpu import CpuBackend

        return CpuBackend(workers=config.workers)
    from eval.backends.mjx import MjxBackend  # optional: needs jax

    impl = None if config.mjx_impl == "auto" else config.mjx_impl
    return MjxBackend(
        impl,
        config.mjx_chunk,
        config.mjx_contacts,
        config.mjx_graph_mode,
        config.mjx_streams,
        config.mjx_pool,
    )
