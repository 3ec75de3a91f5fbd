"""Randomised trials, every draw from one seed: a run is reproducible, and each trial carries
its own seed (for its depth noise), so it can be re-run alone."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjcf.cell import CellConfig

REACH = (0.45, 0.8)  # m from the robot base: top and side grasps both reachable (see eval.ik)
TABLE_INSET = 0.08  # m kept clear of the table edges


@dataclass(frozen=True)
class TrialSpec:
    """One randomised placement of an object, shared by every method that is evaluated on it.

    Attributes:
        trial: index in the run.
        object: object name or mesh path.
        pose: index of the resting pose (``mjcf.poses.stable_poses`` order).
        pose_slot: which of the requested poses this is; objects with fewer distinct resting
            poses than requested reuse them in order, so ``pose`` may repeat.
        rep: repetition of this (object, pose slot).
        xy: position on the table.
        yaw: turn about the vertical, radians.
        mass_scale: factor on the object's mass.
        friction_scale: factor on the object's friction.
        seed: the trial's own seed (depth noise, RANSAC).
    """

    trial: int
    object: str
    pose: int
    pose_slot: int
    rep: int
    xy: tuple[float, float]
    yaw: float
    mass_scale: float
    friction_scale: float
    seed: int


def reachable_position(rng: np.random.Generator, cell: CellConfig) -> tuple[float, float]:
    """A uniform point of the table, inset from its edges, at a reachable distance from the base."""
    half = cell.table_size / 2 - TABLE_INSET
    centre = np.asarray(cell.table_centre)
    while True:
        xy = centre + rng.uniform(-half, half, 2)
        if REACH[0] <= np.hypot(*xy) <= REACH[1]:
            return float(xy[0]), float(xy[1])


def sample_trials(
    objects: dict[str, int],
    poses: int,
    reps: int,
    seed: int,
    cell: CellConfig,
    mass_jitter: float = 0.0,
    friction_jitter: float = 0.0,
) -> list[TrialSpec]:
    """Trials for every object x pose slot x repetition.

    Args:
        objects: object name -> number of distinct resting poses it has.
        poses: pose slots per object (the paper: 3).
        reps: repetitions per slot (the paper: 5).
        seed: the run's seed; the same seed gives the same trials.
        cell: the table the positions are drawn on.
        mass_jitter: relative half-range of a uniform mass factor (0: none).
        friction_jitter: relative half-range of a uniform friction factor (0: none).
    """
    rng = np.random.default_rng(seed)
    trials = []
    for name, available in objects.items():
        for slot in range(poses):
            for rep in range(reps):
                xy = reachable_position(rng, cell)
                trials.append(
                    TrialSpec(
                        trial=len(trials),
                        object=name,
                        pose=slot % available,
                        pose_slot=slot,
                        rep=rep,
                        xy=xy,
                        yaw=float(rng.uniform(-np.pi, np.pi)),
                        mass_scale=float(1.0 + rng.uniform(-mass_jitter, mass_jitter)),
                        friction_scale=float(1.0 + rng.uniform(-friction_jitter, friction_jitter)),
                        seed=int(rng.integers(0, 2**31 - 1)),
                    )
                )
    return trials
