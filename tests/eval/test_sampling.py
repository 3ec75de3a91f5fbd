"""Trials are reproducible from the seed and lie on the reachable part of the table."""

from __future__ import annotations

import numpy as np

from eval.config import Uncertainty
from eval.trial.sampling import REACH, TABLE_INSET, sample_trials
from mjcf.cell import CellConfig

CELL = CellConfig()


def test_same_seed_same_trials_and_positions_in_the_reachable_inset():
    a = sample_trials({"tube": 2, "gloves": 1}, poses=3, reps=4, seed=7, cell=CELL)
    b = sample_trials({"tube": 2, "gloves": 1}, poses=3, reps=4, seed=7, cell=CELL)
    c = sample_trials({"tube": 2, "gloves": 1}, poses=3, reps=4, seed=8, cell=CELL)
    assert a == b and a != c
    assert len(a) == 2 * 3 * 4 and len({t.seed for t in a}) == len(a)
    half = CELL.table_size / 2 - TABLE_INSET
    for t in a:
        offset = np.abs(np.subtract(t.xy, CELL.table_centre))
        assert np.all(offset <= half) and REACH[0] <= np.hypot(*t.xy) <= REACH[1]
    assert [t.pose for t in a if t.object == "tube" and t.rep == 0] == [0, 1, 0]
    assert {t.pose for t in a if t.object == "gloves"} == {0}


def test_jitter_does_not_move_the_trials():
    plain = sample_trials({"tube": 2}, 2, 3, seed=1, cell=CELL)
    jittered = sample_trials({"tube": 2}, 2, 3, 1, CELL, Uncertainty(mass=0.3))
    assert [t.xy for t in plain] == [t.xy for t in jittered]
    assert all(0.7 <= t.mass_scale <= 1.3 for t in jittered)
    assert any(t.mass_scale != 1.0 for t in jittered)
