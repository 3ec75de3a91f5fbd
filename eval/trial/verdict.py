"""A trial's verdict: the sensors a backend returns at the protocol's phase ends, read as
checkpoints, and the outcome class they give, whatever the backend.

The checks follow the paper: an empty gripper after the move is a failed attempt, an object
fallen during the 3 s hold is unstable, one fallen during the shake is dropped. The first check
that fails settles the outcome, as it ends a trial in the lab: what the sensors say after it is
never read, so a backend may end such a trial there (``HeldTest``, ``SETTLING``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from eval.trial.protocol import CHECKPOINTS, ProtocolConfig

# Every class a row can carry: the four the checks give, the two a trial meets before it is
# simulated (no reachable plan, no grasp from the planner) and a simulation that went wrong.
OUTCOMES = (
    "success",
    "failed_attempt",
    "unstable",
    "dropped",
    "unreachable",
    "no_grasp",
    "sim_error",
)
DIVERGED = 100.0  # m: a body this far from the cell has left it numerically, not physically
# Each check: the checkpoint where the object must be held, and the outcome if it is not.
CHECKS = (("moved", "failed_attempt"), ("held", "unstable"), ("shaken", "dropped"))
# The checkpoints (indices into CHECKPOINTS) where a failed check settles the outcome before
# the trial's end: a trial whose object is not held there may be ended there.
SETTLING = tuple(CHECKPOINTS.index(name) for name, _ in CHECKS[:-1])


@dataclass(frozen=True)
class Checkpoint:
    """Sensors at one phase end: object and TCP positions in the world, finger forces."""

    object_pos: np.ndarray
    tcp_pos: np.ndarray
    touch: np.ndarray


def read_checkpoints(
    model: mujoco.MjModel, touch_sensors: tuple[str, ...], rows: np.ndarray
) -> list[Checkpoint]:
    """Checkpoints from the sensor rows (k, nsensordata) a backend returns for one trial."""

    def read(row: np.ndarray, name: str) -> np.ndarray:
        sensor = model.sensor(name)
        return row[sensor.adr[0] : sensor.adr[0] + sensor.dim[0]]

    return [
        Checkpoint(
            object_pos=read(row, "object_pos"),
            tcp_pos=read(row, "tcp_pos"),
            touch=np.concatenate([read(row, name) for name in touch_sensors]),
        )
        for row in rows
    ]


def held(
    object_pos: np.ndarray, tcp_pos: np.ndarray, table_top: float, config: ProtocolConfig
) -> np.ndarray:
    """Whether the object is off the table and moving with the gripper, for positions (..., 3)
    (false where a position is NaN)."""
    lifted = object_pos[..., 2] > table_top + config.held_height
    near = np.linalg.norm(object_pos - tcp_pos, axis=-1) < config.held_distance
    return lifted & near


def is_held(point: Checkpoint, table_top: float, config: ProtocolConfig) -> bool:
    """The object is off the table and moving with the gripper."""
    return bool(held(point.object_pos, point.tcp_pos, table_top, config))


@dataclass(frozen=True)
class HeldTest:
    """``held`` read from rows of a model's sensor data, (..., nsensordata) -> (...,) bool: at
    a ``SETTLING`` checkpoint, a trial for which it is false has its outcome."""

    object_pos: slice
    tcp_pos: slice
    table_top: float
    config: ProtocolConfig

    @classmethod
    def of(cls, model: mujoco.MjModel, table_top: float, config: ProtocolConfig) -> HeldTest:
        """The test for the sensors of ``model`` (a scene of ``mjcf.scene``)."""
        object_pos, tcp_pos = model.sensor("object_pos"), model.sensor("tcp_pos")
        return cls(
            slice(object_pos.adr[0], object_pos.adr[0] + 3),
            slice(tcp_pos.adr[0], tcp_pos.adr[0] + 3),
            table_top,
            config,
        )

    def __call__(self, sensors: np.ndarray) -> np.ndarray:
        return held(sensors[..., self.object_pos], sensors[..., self.tcp_pos], self.table_top,
                    self.config)  # fmt: skip


def classify(trace: list[Checkpoint], table_top: float, config: ProtocolConfig) -> str:
    """Outcome class of a simulated trial from its checkpoints (in CHECKPOINTS order): the first
    check that fails, or a simulation gone wrong up to it; the checkpoints after it are not
    read."""
    for name, failure in CHECKS:
        upto = trace[: CHECKPOINTS.index(name) + 1]
        values = np.concatenate([np.r_[p.object_pos, p.tcp_pos, p.touch] for p in upto])
        positions = np.concatenate([np.r_[p.object_pos, p.tcp_pos] for p in upto])
        if not np.all(np.isfinite(values)) or np.any(np.abs(positions) > DIVERGED):
            return "sim_error"
        if not is_held(upto[-1], table_top, config):
            return failure
    return "success"
