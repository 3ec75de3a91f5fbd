"""The row on which MuJoCo Warp and C MuJoCo disagreed on one host (a 2-core CPU, rendering and
plan identical: ``scripts/parity_backends.py --graph-mode native``, trial 3 of the five objects,
one pose, seed 0: duct tape, denoun; C MuJoCo failed attempt, Warp unstable) is at a bifurcation
of the physics: C MuJoCo itself lifts the object from some starts a float32 rounding apart. Which
held outcome those starts end in moves with the packages' rounding too: unstable under the
packages of the parity run, dropped under NumPy 2.4.6, SciPy 1.17.1 (2 of 80 either way). The
noise model has drawn differently since: the row's grasp is the one planned then (a plug-in
planner returns it)."""

from __future__ import annotations

import dataclasses

import numpy as np

from eval.config import RunConfig
from eval.studies.marginal import RELATIVE_NOISE, marginal_outcomes, perturbed, summarise_marginal

FIVE = ("tube", "screwdriver", "gloves", "duct_tape", "adversarial")


def test_perturbed_starts_differ_by_float32_rounding_only():
    from eval.trial.prepare import Pending

    state = np.linspace(-2.0, 3.0, 40)
    pending = Pending({}, None, state, np.zeros((5, 2)), np.zeros(2, dtype=int))
    copies = perturbed(pending, 200, np.random.default_rng(1))
    relative = np.array([c.state / state - 1 for c in copies])
    assert 0.8 * RELATIVE_NOISE < relative.std() < 1.2 * RELATIVE_NOISE
    assert all(c.controls is pending.controls for c in copies)


def test_the_row_the_backends_disagreed_on_flips_in_c_mujoco_itself():
    recorded = "tests.eval.plugins:duct_tape_trial_3"
    config = RunConfig(objects=FIVE, poses=1, reps=1, methods=(recorded,), seed=0)
    frame = marginal_outcomes(config, repeats=80, trials={3})  # 2 of these 80 flip
    (row,) = frame.itertuples()
    assert row.object == "duct_tape" and row.outcome == "failed_attempt"  # as the cpu ran it
    held = set(row.perturbed) - {"failed_attempt"}  # lifted from a start 1e-7 away, as Warp did
    assert held and held <= {"unstable", "dropped", "success"}
    summary = summarise_marginal(frame)[recorded]
    assert summary["rows_changed_by_any_start"] == 1.0
    assert 0 < summary["starts_that_changed_the_outcome"] < 1
    # The row of an mjx run is studied as the cpu backend runs it: its controls in float64,
    # not the float32 the mjx backend's workers make (at this bifurcation they would move it)
    mjx_run = dataclasses.replace(config, backend="mjx")
    again = marginal_outcomes(mjx_run, repeats=80, trials={3})
    assert list(again.perturbed) == list(frame.perturbed) and list(again.outcome) == [row.outcome]
