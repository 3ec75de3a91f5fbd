"""Inverse kinematics of the arm: mink's differential IK (a palm frame task, a light posture task,
joint and velocity limits, collision avoidance between the palm/forearm and the table) solved on
the arm's six DoFs alone.

The fingers may touch the table: the open EZGripper's fingertips reach 3 cm past the pad centre,
and on a flat object they scoop along the table as they close, as the real one does."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

# qpsolvers probes its jaxopt backend at import, which imports JAX (seconds, in every worker
# process) even where jaxopt is absent; the IK solves with daqp, so that probe is skipped.
if "qpsolvers" not in sys.modules:
    sys.modules.setdefault("qpsolvers.solvers.jaxopt_osqp_", None)

import daqp
import mink
import mujoco
import numpy as np

from mjcf.arm import HOME, JOINT_NAMES, JOINT_SPEED
from mjcf.cell import TABLE

_DAMPING = 1e-4  # Levenberg-Marquardt damping of every DoF (mink.solve_ik's ``damping``)
_LIMIT_GAIN = 0.95  # share of the distance to a joint limit one step may cover (mink's default)


@dataclass(frozen=True)
class IKConfig:
    """Differential IK settings; converged means within both tolerances."""

    position_tolerance: float = field(default=1e-3, metadata={"help": "converged within (m)"})
    orientation_tolerance_deg: float = field(
        default=1.0, metadata={"help": "converged within (degrees)"}
    )
    # Converging descents of the built-in objects' trials took at most 107 steps (1,723 solves);
    # failing ones crawl on (half past 95 steps), so the cap is most of their cost.
    max_iterations: int = field(default=150, metadata={"help": "IK steps before giving up"})
    stall_iterations: int = field(
        default=40, metadata={"help": "steps without 1 percent less error before a seed gives up"}
    )
    near_distance: float = field(
        default=0.01, metadata={"help": "a seed this near the target (m) counts near_iterations"}
    )
    near_iterations: int = field(
        default=20, metadata={"help": "steps near the target, not converged, before giving up"}
    )
    step: float = field(default=0.02, metadata={"help": "integration step of each IK update (s)"})
    posture_cost: float = field(default=1e-3, metadata={"help": "pull towards the home posture"})
    table_clearance: float = field(
        default=0.002, metadata={"help": "least palm/forearm distance to the table (m)"}
    )


@dataclass(frozen=True)
class IKResult:
    """Joint angles of the arm and how close they bring the palm to its target."""

    q: np.ndarray
    converged: bool
    position_error: float
    orientation_error_deg: float
    iterations: int


class ArmIK:
    """IK on a scene model; only the arm's six joints move, every other DoF is frozen."""

    def __init__(
        self, model: mujoco.MjModel, palm_site: str = "palm", config: IKConfig | None = None
    ):
        self.model = model
        self.config = config or IKConfig()
        self.palm_site = palm_site
        self._memo: dict[tuple[bytes, bytes, bytes], IKResult] = {}
        self._configuration = mink.Configuration(model)
        self._arm_qpos = np.array([model.joint(n).qposadr[0] for n in JOINT_NAMES])
        self._arm_dofs = np.array([model.joint(n).dofadr[0] for n in JOINT_NAMES])
        self._frame = mink.FrameTask(
            palm_site, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-6
        )
        ranges = np.array([model.joint(n).range for n in JOINT_NAMES])
        self._lower, self._upper = ranges[:, 0], ranges[:, 1]
        self._guarded = _moving_geoms(model)
        self._palm = [g for g in self._guarded if model.geom(g).name.startswith("palm")]
        self._table = model.geom(TABLE).id
        self._table_limit = mink.CollisionAvoidanceLimit(
            model,
            geom_pairs=[(self._guarded, [TABLE])],
            minimum_distance_from_collisions=self.config.table_clearance,
            collision_detection_distance=0.05,
            broadphase=False,  # a plane's bounding radius is 0 ("infinite"): check every pair
        )
        self._home = np.array(HOME)
        self._diagonal = np.diag_indices(len(JOINT_NAMES))
        self._reach = JOINT_SPEED * self.config.step  # the farthest a joint turns in one step
        self._no_rows = np.zeros((0, len(JOINT_NAMES)))

    def solve(self, position: np.ndarray, rotation: np.ndarray, q_start: np.ndarray) -> IKResult:
        """Joint angles putting the palm site at ``position`` with ``rotation`` (columns x, y, z).

        ``q_start`` is a full qpos of the model; its arm part is the first seed. Differential IK
        finds the nearest solution, so where that one fails, canonical seeds facing the target
        (wrist down, wrist turned) are tried; the first converged result, else the closest.
        """
        position, rotation = np.asarray(position, float), np.asarray(rotation, float)
        q_start = np.asarray(q_start, float)
        key = (position.tobytes(), rotation.tobytes(), q_start.tobytes())
        if key in self._memo:  # the planner's reachability check asks what the protocol asks
            return self._memo[key]
        if len(self._memo) >= 512:
            self._memo.clear()
        self._memo[key] = result = self._solve(position, rotation, q_start)
        return result

    def _solve(self, position: np.ndarray, rotation: np.ndarray, q_start: np.ndarray) -> IKResult:
        best = None
        for seed in self._seeds(position, q_start):
            result = self._descend(position, rotation, seed)
            if result.converged:
                return result
            if best is None or result.position_error < best.position_error:
                best = result
            if result.position_error <= self.config.near_distance and self._palm_at_table():
                break  # the palm's pose is the target's: no other seed gets it clear
        return best

    def _seeds(self, position: np.ndarray, q_start: np.ndarray):
        yield q_start
        pan = float(np.arctan2(position[1], position[0]))  # shoulder facing the target
        wrist_down = (pan, -1.3, 1.6, -1.87, -np.pi / 2, 0.0)
        # Tool level and pointing away, the wrist above it (wrist below would strike the table).
        wrist_up = (pan - 0.27, -1.25, 2.12, -0.86, 1.3, np.pi)
        for arm in (wrist_down, wrist_up):
            seed = q_start.copy()
            seed[self._arm_qpos] = arm
            yield seed

    def _descend(self, position: np.ndarray, rotation: np.ndarray, q_start: np.ndarray) -> IKResult:
        target = mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(np.asarray(rotation, dtype=float)), np.asarray(position, float)
        )
        self._frame.set_target(target)
        self._configuration.data.qpos[:] = q_start
        self._forward()
        cfg = self.config
        pos_err, rot_err = self._target_error()
        iterations, near = 0, 0
        best, last_progress = (np.inf, np.inf), 0
        while iterations < cfg.max_iterations:
            step = self._arm_step()
            if step is None:
                break  # no step keeps the arm within its limits and off the table
            iterations += 1
            self._move_arm(step)
            pos_err, rot_err = self._target_error()
            if pos_err <= cfg.position_tolerance and rot_err <= cfg.orientation_tolerance_deg:
                break
            # Near the target, converging descents finish within 9 steps (1,678 of the built-in
            # trials); one held off by the table (the palm at the target pose is too close to it)
            # creeps towards the clearance bound instead, to max_iterations.
            near += pos_err <= cfg.near_distance
            if near >= cfg.near_iterations:
                break
            # A stuck descent (against the table or a joint limit) would otherwise spend all
            # max_iterations on every seed.
            if pos_err < 0.99 * best[0] or rot_err < 0.99 * best[1]:
                best, last_progress = (min(pos_err, best[0]), min(rot_err, best[1])), iterations
            elif iterations - last_progress >= cfg.stall_iterations:
                break
        converged = (
            pos_err <= cfg.position_tolerance
            and rot_err <= cfg.orientation_tolerance_deg
            and self._clear_of_table()
        )
        return IKResult(
            q=self._configuration.q[self._arm_qpos].copy(),
            converged=converged,
            position_error=pos_err,
            orientation_error_deg=rot_err,
            iterations=iterations,
        )

    def _target_error(self) -> tuple[float, float]:
        """The palm's distance (m) and angle (degrees) from the target pose."""
        error = self._frame.compute_error(self._configuration)
        return float(np.linalg.norm(error[:3])), float(np.degrees(np.linalg.norm(error[3:])))

    def _arm_step(self) -> np.ndarray | None:
        """The arm's joint displacement over one IK step: the QP ``mink.solve_ik`` builds for
        these tasks and limits with every other DoF frozen, reduced to the six arm DoFs: the
        same minimiser in less than half the time (0.35 ms a step rather than 0.78 ms on a
        2-core VM), since the whole-model QP carries equality rows for the frozen DoFs.
        ``None`` where the QP is infeasible (where ``mink.solve_ik`` raises
        ``NoSolutionFound``): a seed outside the joint limits, whose bounds then cross."""
        cfg, arm, configuration = self.config, self._arm_dofs, self._configuration
        weighted_jacobian, weighted_error, lm_term = self._frame.compute_qp_residual(configuration)
        jacobian = weighted_jacobian[:, arm]
        q = configuration.data.qpos[self._arm_qpos]
        posture_weight = cfg.posture_cost**2
        hessian = jacobian.T @ jacobian
        hessian[self._diagonal] += posture_weight + _DAMPING + lm_term
        gradient = posture_weight * (q - self._home) - weighted_error @ jacobian
        upper = np.minimum(_LIMIT_GAIN * (self._upper - q), self._reach)
        lower = np.maximum(-_LIMIT_GAIN * (q - self._lower), -self._reach)
        table = self._table_limit.compute_qp_inequalities(configuration, cfg.step)
        near = np.isfinite(table.h)
        rows = self._no_rows
        if near.any():  # most steps keep the palm too far from the table for a bound
            rows = table.G[near][:, arm]
            upper = np.concatenate([upper, table.h[near]])
            lower = np.concatenate([lower, np.full(len(rows), -1e30)])
        sense = np.zeros(len(upper), dtype=np.intc)
        step, _, exitflag, _ = daqp.solve(hessian, gradient, rows, upper, lower, sense)
        return step if exitflag > 0 else None

    def _move_arm(self, step: np.ndarray) -> None:
        """Displaces the arm's joints (hinges: positions add)."""
        self._configuration.data.qpos[self._arm_qpos] += step
        self._forward()

    def _forward(self) -> None:
        """The frame poses and Jacobians that the tasks and the table limit read."""
        mujoco.mj_kinematics(self.model, self._configuration.data)
        mujoco.mj_comPos(self.model, self._configuration.data)

    def _palm_at_table(self) -> bool:
        """The palm is what holds the arm off the target: within the clearance and 1 mm."""
        return min(self._table_distances(self._palm)) < self.config.table_clearance + 1e-3

    def _table_distances(self, geoms: list[int]) -> list[float]:
        data, fromto = self._configuration.data, np.zeros(6)
        return [
            mujoco.mj_geomDistance(self.model, data, g, self._table, 0.05, fromto) for g in geoms
        ]

    def _clear_of_table(self) -> bool:
        """No guarded geom inside the table: the avoidance limit is a linearised velocity bound,
        which a fast descent can overshoot, so the end point is checked exactly."""
        return min(self._table_distances(self._guarded)) > -1e-3


def _moving_geoms(model: mujoco.MjModel) -> list[int]:
    """Collision geoms of the palm and the forearm/wrist links (not the fingers)."""
    names = ("palm", "link_3", "link_4", "link_5", "link_6")
    return [
        g
        for g in range(model.ngeom)
        if model.geom_contype[g] and (model.geom(g).name or "").startswith(names)
    ]
