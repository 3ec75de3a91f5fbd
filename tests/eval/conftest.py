"""What the tests of runs with a misbehaving planner (one that dies, one that hangs) share: a
small run, its reference rows from one process, and shards small enough for two workers."""

from __future__ import annotations

import pandas as pd
import pytest

import eval

RUN = {"objects": ("tube",), "poses": 1, "reps": 4, "seed": 3}
GRASP = ["grasp_x", "grasp_y", "grasp_z", "theta_x", "theta_y", "theta_z", "width", "outcome"]


@pytest.fixture
def small_shards(monkeypatch):
    """Shards of two trials, so that four make two workers' work."""
    from eval.execution import batches, spawning

    monkeypatch.setattr(batches, "SHARD_TRIALS", 2)
    monkeypatch.setattr(spawning, "SHARD_TRIALS", 2)


def by_trial(rows: pd.DataFrame, method: str) -> pd.DataFrame:
    """The rows of ``method``, indexed by trial."""
    return rows[rows["method"] == method].set_index("trial").sort_index()


@pytest.fixture(scope="module")
def reference() -> pd.DataFrame:
    """Denoun's rows of ``RUN``, in one process: what a misbehaving planner beside it, or a
    worker process it kills, may not change."""
    rows = by_trial(eval.evaluate(**RUN, methods=("denoun",), workers=1).trials, "denoun")
    assert len(rows) == 4
    return rows


def lost_trial(rows: pd.DataFrame, reference: pd.DataFrame, method: str, trial: int) -> pd.Series:
    """``method``'s row of ``trial``, after checking that it is a planner failure and that every
    other row (denoun's, and ``method``'s of the other trials, planned as denoun) is the
    reference's."""
    pd.testing.assert_frame_equal(by_trial(rows, "denoun")[GRASP], reference[GRASP])
    mine = by_trial(rows, method)
    others = [t for t in reference.index if t != trial]
    pd.testing.assert_frame_equal(mine.loc[others, GRASP], reference.loc[others, GRASP])
    lost = mine.loc[trial]
    assert lost["outcome"] == "no_grasp" and lost["planner_error"]
    return lost
