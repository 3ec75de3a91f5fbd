"""A trial's verdict: the sensors a backend returns at the protocol's phase ends, read as
checkpoints, and the outcome class they give, whatever the backend.

The checks follow the paper: an empty gripper after the move is a failed attempt, an object
fallen during the 3 s hold is unstable, one fallen during the shake is dropped.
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


def is_held(point: Checkpoint, table_top: float, config: ProtocolConfig) -> bool:
    """The object is off the table and moving with the gripper."""
    lifted = point.object_pos[2] > table_top + config.held_height
    near = np.linalg.norm(point.object_pos - point.tcp_pos) < config.held_distance
    return bool(lifted and near)


def classify(trace: list[Checkpoint], table_top: float, config: ProtocolConfig) -> str:
    """Outcome class of a simulated trial from its checkpoints (in CHECKPOINTS order)."""
    values = np.concatenate([np.r_[p.object_pos, p.tcp_pos, p.touch] for p in trace])
    positions = np.concatenate([np.r_[p.object_pos, p.tcp_pos] for p in trace])
    if not np.all(np.isfinite(values)) or np.any(np.abs(positions) > DIVERGED):
        return "sim_error"
    checks = dict(zip(CHECKPOINTS, trace, strict=True))
    if not is_held(checks["moved"], table_top, config):
        return "failed_attempt"
    if not is_held(checks["held"], table_top, config):
        return "unstable"
    if not is_held(checks["shaken"], table_top, config):
        return "dropped"
    return "success"
