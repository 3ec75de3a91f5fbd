"""The paper's stability check as one open-loop control sequence per trial, and its verdict.

pregrasp -> straight approach -> close -> move to a fixed location [check: empty gripper is a
failed attempt] -> lift and hold still 3 s [check: fallen is unstable] -> pre-programmed shake
[check: fallen is dropped] -> success. Every trial is fully described before simulation by an
initial state and the control sequence; the backends return the sensors at the phase ends
(``CHECKPOINTS``), which ``eval.trial.verdict`` turns into an outcome class.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from eval.trial.ik import ArmIK
from graspgen import Grasp
from mjcf.arm import HOME, JOINT_SPEED

CLOSE_RAMP = 0.1  # s: the gripper control steps to full effort, smoothed over this
# Phase ends at which the sensors are kept; the checks read the last three.
CHECKPOINTS = ("start", "closed", "moved", "held", "shaken")


@dataclass(frozen=True)
class ProtocolConfig:
    """Durations (s) and geometry (m, rad) of the trial's phases."""

    approach_speed: float = field(default=0.1, metadata={"help": "straight approach speed (m/s)"})
    approach_points: int = field(default=6, metadata={"help": "IK points along the approach"})
    close_time: float = field(default=1.5, metadata={"help": "time to close the gripper (s)"})
    close_effort: float = field(
        default=1.0,
        metadata={"help": "the gripper control while closing (EZGripper: share of the servo's "
                  "TORQUE_MAX)"},
    )  # fmt: skip
    hold_force: float = field(
        default=1.0,
        metadata={"help": "the control kept after the closing move, at most close_effort "
                  "(libezgripper: min(TORQUE_HOLD, closing torque))"},
    )  # fmt: skip
    lift_height: float = field(
        default=0.15, metadata={"help": "lift straight up after closing (m)"}
    )
    transport: tuple[float, float, float] = field(
        default=(0.45, -0.2, 0.35), metadata={"help": "the fixed location the palm moves to (m)"}
    )
    raise_height: float = field(default=0.1, metadata={"help": "lift before the static hold (m)"})
    hold_time: float = field(default=3.0, metadata={"help": "static hold (s), the paper's 3 s"})
    shake_amplitude: float = field(default=0.3, metadata={"help": "shake amplitude (rad)"})
    shake_frequency: float = field(default=1.45, metadata={"help": "shake frequency (Hz)"})
    shake_weights: tuple[float, float, float, float, float, float] = field(
        default=(0.25, 0.5, -0.5, 1.0, 0.0, 0.0),
        metadata={"help": "share of the shake on each arm joint: pan, lift and elbow against "
                  "each other (an up-down jolt), wrist 1 swinging the gripper"},
    )  # fmt: skip
    shake_time: float = field(default=3.0, metadata={"help": "shake duration (s)"})
    settle_time: float = field(default=0.5, metadata={"help": "still time before each check (s)"})
    speed_fraction: float = field(
        default=0.5, metadata={"help": "share of the joint speed limit used by joint moves"}
    )
    held_height: float = field(
        default=0.1, metadata={"help": "object above the table by this much counts as held (m)"}
    )
    held_distance: float = field(
        default=0.15, metadata={"help": "object centre within this of the TCP counts as held (m)"}
    )

    def __post_init__(self) -> None:
        # |d/dt A sin^2(pi t / T) sin(2 pi f t)| <= A (2 pi f + pi / T): within the joint limit
        peak = (
            self.shake_amplitude
            * max(abs(w) for w in self.shake_weights)
            * (2 * np.pi * self.shake_frequency + np.pi / self.shake_time)
        )
        if peak > JOINT_SPEED:
            raise ValueError(
                f"the shake would turn the wrist at up to {peak:.2f} rad/s, over the UR5's "
                f"{JOINT_SPEED:.2f}: lower shake_amplitude or shake_frequency"
            )


@dataclass(frozen=True)
class TrialPlan:
    """A trial before simulation: controls at every physics step and the checkpoint steps."""

    controls: np.ndarray  # (nstep, nu)
    checkpoints: np.ndarray  # (len(CHECKPOINTS),) step index whose sensors are kept


class UnreachableError(Exception):
    """A waypoint of the trial has no IK solution."""


@dataclass(frozen=True)
class Waypoints:
    """Joint targets of the arm (6,) at every Cartesian waypoint of the protocol."""

    via: tuple[np.ndarray, ...]  # on the way to the pregrasp (above it, for a side grasp)
    approach: tuple[np.ndarray, ...]  # pregrasp, then points of the straight approach to the grasp
    approach_length: float  # metres from pregrasp to grasp
    lift: np.ndarray
    transport: np.ndarray
    raised: np.ndarray


def plan_waypoints(
    ik: ArmIK, grasp: Grasp, q_start: np.ndarray, config: ProtocolConfig
) -> Waypoints:
    """IK of every waypoint, each seeded by the one before so the arm keeps one configuration.

    Raises:
        UnreachableError: naming the first waypoint IK cannot reach within tolerance.
    """
    seed = np.asarray(q_start, dtype=float).copy()
    arm = slice(0, 6)

    def reach(name: str, position: np.ndarray) -> np.ndarray:
        result = ik.solve(position, grasp.rotation, seed)
        if not result.converged:
            raise UnreachableError(
                f"{name}: IK ends {result.position_error * 1000:.1f} mm / "
                f"{result.orientation_error_deg:.1f} deg from the target"
            )
        seed[arm] = result.q
        return result.q.copy()

    up = np.array([0.0, 0.0, 1.0])
    # A side pregrasp is low beside the object: reach it from above, not by sweeping through.
    via = ()
    if grasp.kind == "side":
        via = (reach("above pregrasp", grasp.pregrasp + config.lift_height * up),)
    fractions = np.linspace(0.0, 1.0, config.approach_points + 1)
    approach = tuple(
        reach(
            "pregrasp" if f == 0 else "approach",
            grasp.pregrasp + f * (grasp.position - grasp.pregrasp),
        )
        for f in fractions
    )
    transport = np.asarray(config.transport, dtype=float)
    return Waypoints(
        via=via,
        approach=approach,
        approach_length=float(np.linalg.norm(grasp.position - grasp.pregrasp)),
        lift=reach("lift", grasp.position + config.lift_height * up),
        transport=reach("transport", transport),
        raised=reach("raised", transport + config.raise_height * up),
    )


def _move_time(start: np.ndarray, end: np.ndarray, speed: float, minimum: float = 0.3) -> float:
    """Duration of a smooth joint move whose peak speed (1.5x the mean) stays within ``speed``."""
    return max(minimum, 1.5 * float(np.max(np.abs(end - start))) / speed)


class _Sequence:
    """Joint and gripper targets at every physics step, built phase by phase as array blocks."""

    def __init__(self, timestep: float) -> None:
        self.timestep = timestep
        self.arm_blocks = [np.asarray(HOME, dtype=float)[None]]
        self.grip_blocks = [np.zeros(1)]
        self.length = 1

    @property
    def arm_end(self) -> np.ndarray:
        return self.arm_blocks[-1][-1]

    def _steps(self, seconds: float) -> np.ndarray:
        n = max(1, round(seconds / self.timestep))
        s = np.arange(1, n + 1) / n
        return s * s * (3.0 - 2.0 * s)  # smoothstep: starts and stops at rest

    def append(self, arm: np.ndarray, grip: np.ndarray) -> None:
        self.arm_blocks.append(arm)
        self.grip_blocks.append(grip)
        self.length += len(arm)

    def path(self, points: list[np.ndarray], seconds: float, gripper: float | None = None):
        """Along a polyline of joint targets, evenly in its index, with one smooth profile."""
        nodes = np.array([self.arm_end, *points])
        start_grip = self.grip_blocks[-1][-1]
        s = self._steps(seconds)
        u = s * (len(nodes) - 1)
        k = np.minimum(u.astype(int), len(nodes) - 2)
        arm = nodes[k] + (u - k)[:, None] * (nodes[k + 1] - nodes[k])
        grip = (
            np.full(len(s), start_grip)
            if gripper is None
            else start_grip + s * (gripper - start_grip)
        )
        self.append(arm, grip)

    def hold(self, seconds: float, gripper: float | None = None) -> None:
        self.path([self.arm_end], seconds, gripper)

    @property
    def last(self) -> int:
        return self.length - 1


def build_plan(
    waypoints: Waypoints, timestep: float, nu: int, gripper_index: int, config: ProtocolConfig
) -> TrialPlan:
    """The control sequence of a trial (see the module docstring) from its joint waypoints."""
    speed = config.speed_fraction * JOINT_SPEED
    seq = _Sequence(timestep)
    marks = {"start": 0}
    for target in (*waypoints.via, waypoints.approach[0]):
        seq.path([target], _move_time(seq.arm_end, target, speed))
    seq.path(list(waypoints.approach[1:]), waypoints.approach_length / config.approach_speed * 1.5)
    # The driver sets the closing effort at once and the servo runs the fingers in at its own
    # speed: a 0.1 s step of the control, then the close time at full effort.
    ramp = min(CLOSE_RAMP, config.close_time)
    seq.hold(ramp, gripper=config.close_effort)
    seq.hold(config.close_time - ramp)
    seq.hold(config.settle_time)
    # The driver closes at the closing effort, waits for the fingers to stop, then lowers the
    # servo's torque limit to its holding value for the rest of the grasp.
    seq.hold(config.settle_time, gripper=min(config.hold_force, config.close_effort))
    marks["closed"] = seq.last
    for target in (waypoints.lift, waypoints.transport):
        seq.path([target], _move_time(seq.arm_end, target, speed))
    seq.hold(config.settle_time)
    marks["moved"] = seq.last
    seq.path([waypoints.raised], _move_time(seq.arm_end, waypoints.raised, speed))
    seq.hold(config.hold_time)
    marks["held"] = seq.last
    t = np.arange(1, round(config.shake_time / timestep) + 1) * timestep
    envelope = np.sin(np.pi * t / config.shake_time) ** 2  # the shake starts and ends at rest
    wave = config.shake_amplitude * envelope * np.sin(2 * np.pi * config.shake_frequency * t)
    shake = seq.arm_end + wave[:, None] * np.asarray(config.shake_weights)
    seq.append(shake, np.full(len(t), seq.grip_blocks[-1][-1]))
    seq.hold(config.settle_time)
    marks["shaken"] = seq.last
    controls = np.zeros((seq.length, nu))
    controls[:, :6] = np.concatenate(seq.arm_blocks)
    controls[:, gripper_index] = np.concatenate(seq.grip_blocks)
    return TrialPlan(controls=controls, checkpoints=np.array([marks[c] for c in CHECKPOINTS]))
