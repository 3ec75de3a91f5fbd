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


def test_a_trial_settled_at_a_check_stops_there_the_others_run_on_as_one_rollout(twelve_trials):
    from dataclasses import replace

    from eval.backends import Stops
    from eval.trial.verdict import SETTLING

    backend = CpuBackend(workers=2)
    whole = backend.run(replace(twelve_trials, stops=None))
    # told that every trial goes on at every stop, the pieces give the whole rollout's sensors
    # to the bit (the solver's warm start carried from piece to piece)
    never = Stops(SETTLING, lambda sensors: np.ones(sensors.shape[:-1], bool))
    np.testing.assert_array_equal(backend.run(replace(twelve_trials, stops=never)), whole)
    stopped, goes_on = backend.run(twelve_trials), twelve_trials.stops.goes_on
    assert twelve_trials.stops.at == SETTLING
    for trial, full in zip(stopped, whole, strict=True):
        last = next((i for i in SETTLING if not goes_on(full[i])), len(full) - 1)
        np.testing.assert_array_equal(trial[: last + 1], full[: last + 1])
        assert np.isnan(trial[last + 1 :]).all()
    assert np.isnan(stopped[:, -1]).any()  # the tube's denoun trials fail: some stopped early
