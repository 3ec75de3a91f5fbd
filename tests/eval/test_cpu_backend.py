"""The cpu backend's queue: batches are taken as the threads need them, so a stopped run's
queued batches can still be dropped."""

from __future__ import annotations

import queue

import numpy as np
import pytest

from eval.backends.cpu import CpuBackend
from eval.config import RunConfig
from eval.execution.batches import Simulation
from eval.timer import Timer
from eval.trial.objects import prepare_objects
from eval.trial.prepare import prepare_trials, trial_specs
from eval.trial.protocol import ProtocolConfig


@pytest.fixture(scope="module")
def twelve_trials():
    """A batch of twelve of the tube's trials: three pieces of four on one thread."""
    config = RunConfig(objects=("tube",), poses=1, reps=16, methods=("denoun",), workers=1)
    prepared = prepare_objects(config, Timer())
    _, pending = prepare_trials(
        prepared["tube"], trial_specs(config, prepared), config, ProtocolConfig(), Timer()
    )
    assert len(pending) >= 12, "twelve trials must reach the simulation"
    simulation = Simulation.for_run(prepared, config, ProtocolConfig(), Timer())
    return simulation.batch(pending[:12])


def test_a_batch_is_taken_only_once_the_last_ones_pieces_are_handed_out(twelve_trials):
    backend = CpuBackend(workers=1)
    jobs: queue.Queue = queue.Queue()
    for key in range(3):
        jobs.put((key, twelve_trials))
    results = {}

    def done(key, sensors) -> None:
        results[key] = sensors
        if key == 0:  # the run stops: what is still queued is dropped (feeding.Simulator)
            while not jobs.empty():
                jobs.get_nowait()
            jobs.put(None)

    backend.run_queue(jobs, done)
    # batch 1 was taken when batch 0's last piece was handed out; batch 2 never was
    assert sorted(results) == [0, 1]
    np.testing.assert_array_equal(results[0], backend.run(twelve_trials))
    np.testing.assert_array_equal(results[1], results[0])
