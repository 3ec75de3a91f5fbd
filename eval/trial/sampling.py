"""Randomised trials, every draw from one seed: a run is reproducible, and each trial carries
its own seed (for its depth noise), so it can be re-run alone."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eval.config import Uncertainty
from mjcf.cell import CellConfig

REACH = (0.45, 0.8)  # m from the robot base: top and side grasps both reachable (see eval.trial.ik)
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
        friction_scale: factor on the object's friction (the run's scale times its jitter).
        seed: the trial's own seed (depth noise, RANSAC).
        camera_offset: error of the camera's believed position (m, camera frame).
        camera_tilt: error of its believed orientation (rad, about the camera's x, y, z).
        hold_shift: added to the gripper's holding share of the closing torque.
        softness_scale: factor on the time constant of the object's contacts.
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
    camera_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_tilt: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hold_shift: float = 0.0
    softness_scale: float = 1.0

    def hold_force(self, nominal: float) -> float:
        """This trial's holding share of the closing torque around ``nominal``."""
        return float(np.clip(nominal + self.hold_shift, 0.0, 1.0))

    def camera_error(self) -> np.ndarray | None:
        """4x4 camera-frame pose error of this trial's view (None when there is none)."""
        if not any(self.camera_offset) and not any(self.camera_tilt):
            return None
        from scipy.spatial.transform import Rotation

        error = np.eye(4)
        error[:3, :3] = Rotation.from_rotvec(self.camera_tilt).as_matrix()
        error[:3, 3] = self.camera_offset
        return error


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
    uncertainty: Uncertainty | None = None,
) -> list[TrialSpec]:
    """Trials for every object x pose slot x repetition.

    Args:
        objects: object name -> number of distinct resting poses it has.
        poses: pose slots per object (the paper: 3).
        reps: repetitions per slot (the paper: 5).
        seed: the run's seed; the same seed gives the same trials.
        cell: the table the positions are drawn on.
        uncertainty: the physical values drawn per trial. Mass and friction come from the run's
            stream; the camera, the hold and the softness from each trial's own seed, so that
            the placements do not depend on them.
    """
    draws = uncertainty or Uncertainty()
    rng = np.random.default_rng(seed)
    trials = []
    for name, available in objects.items():
        for slot in range(poses):
            for rep in range(reps):
                xy = reachable_position(rng, cell)
                yaw = float(rng.uniform(-np.pi, np.pi))
                mass_scale = float(1.0 + rng.uniform(-draws.mass, draws.mass))
                friction = float(1.0 + rng.uniform(-draws.friction, draws.friction))
                trial_seed = int(rng.integers(0, 2**31 - 1))
                own = np.random.default_rng([trial_seed, 1])
                trials.append(
                    TrialSpec(
                        trial=len(trials),
                        object=name,
                        pose=slot % available,
                        pose_slot=slot,
                        rep=rep,
                        xy=xy,
                        yaw=yaw,
                        mass_scale=mass_scale,
                        friction_scale=draws.friction_scale * friction,
                        seed=trial_seed,
                        camera_offset=_draw(own, draws.camera_mm * 1e-3),
                        camera_tilt=_draw(own, np.radians(draws.camera_deg)),
                        hold_shift=_draw(own, draws.hold)[0],
                        softness_scale=1.0 + _draw(own, draws.softness)[0],
                    )
                )
    return trials


def _draw(rng: np.random.Generator, half_range: float) -> tuple[float, float, float]:
    """Three uniform values in +-half_range (zeros, drawing nothing, when it is 0)."""
    if half_range == 0:
        return (0.0, 0.0, 0.0)
    return tuple(float(v) for v in rng.uniform(-half_range, half_range, 3))
