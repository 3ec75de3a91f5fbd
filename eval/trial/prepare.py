"""A trial up to the physics (its object prepared by ``eval.trial.objects``): the view, each
method's grasp, the IK and the control sequence; what the backend takes (``Pending``), or the
row of a trial that ended before simulation (no_grasp, unreachable)."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass

import mujoco
import numpy as np

import graspgen
from eval.backends import initial_state
from eval.config import RunConfig
from eval.timer import Timer
from eval.trial import tool
from eval.trial.ik import ArmIK
from eval.trial.noise import make_noise
from eval.trial.objects import PreparedObject, objects_key
from eval.trial.protocol import ProtocolConfig, UnreachableError, build_plan, plan_waypoints
from eval.trial.render import DepthCamera, View, scene_camera
from eval.trial.rows import grasp_columns, trial_row
from eval.trial.sampling import TrialSpec, sample_trials
from eval.trial.time_limit import PlanTimeout, plan_time_limit
from graspgen.planners import PLANNER_FAILURES, failure_line, seed_global_random
from mjcf import poses


def trial_specs(config: RunConfig, prepared: dict[str, PreparedObject]) -> list[TrialSpec]:
    """The trials of a run: every object's poses, repetitions and jitter, from its seed."""
    any_scene = next(iter(prepared.values())).built
    return sample_trials(
        {name: len(p.resting) for name, p in prepared.items()},
        config.poses,
        config.reps,
        config.seed,
        any_scene.cell,
        config.uncertainty(),
    )


def trial_columns(item: PreparedObject, config: RunConfig, trial: TrialSpec) -> dict:
    """The columns every method's row of ``trial`` shares: its pose's resting kind, its holding
    force and the object's shape features."""
    return {
        "resting": poses.resting_kind(item.asset, item.resting[trial.pose]),
        "hold_force": trial.hold_force(tool.hold_force(config, item.built.gripper)),
        **item.shape,
    }


def open_camera(item: PreparedObject) -> DepthCamera:
    """The depth camera of ``item``'s scene, with the object's and the table's reflectivity."""
    return scene_camera(item.built, item.asset)


@dataclass
class Pending:
    """A trial planned and ready to simulate (small enough to pass between processes)."""

    row: dict
    trial: TrialSpec
    state: np.ndarray
    controls: np.ndarray  # (nstep, nu), in the backend's precision (``control_dtype``)
    checkpoints: np.ndarray


def control_dtype(config: RunConfig) -> type:
    """The precision a run's controls are made in: float32 for the mjx backend, whose every
    path steps them so (cast here rather than in the main process: half the bytes to send and
    to receive there, beside the simulation thread; ``bench_host.py`` here: the main process's
    CPU 0.61 -> 0.42 ms a trial), else float64."""
    return np.float32 if config.backend == "mjx" else np.float64


def prepare_trials(
    item: PreparedObject,
    trials: list[TrialSpec],
    config: RunConfig,
    protocol: ProtocolConfig,
    timer: Timer,
    camera: DepthCamera | None = None,
    starting: Callable[[int], None] | None = None,
) -> tuple[list[dict], list[Pending]]:
    """Renders, plans and solves the IK of ``trials``: the rows of the trials that ended before
    simulation, and the trials left to simulate.

    ``camera`` (on ``item``'s model) is kept open by a caller that comes back with more
    trials (an OpenGL context costs tens of milliseconds); by default one is opened here.
    ``starting(index)`` is called before each trial.
    """
    ((done, pending),) = prepare_for_points(
        item, trials, [(config, timer)], protocol, camera, starting
    )
    return done, pending


def prepare_for_points(
    item: PreparedObject,
    trials: list[TrialSpec],
    points: list[tuple[RunConfig, Timer]],
    protocol: ProtocolConfig,
    camera: DepthCamera | None = None,
    starting: Callable[[int], None] | None = None,
) -> list[tuple[list[dict], list[Pending]]]:
    """``prepare_trials`` for several points (each a config and its timer) whose views of
    ``trials`` are the same (``same_views``: a sweep's points that differ in what is done with
    a view): each trial rendered once, under the first point's timer, and planned and solved
    for every point. One ``(done, pending)`` a point."""
    preparers = [TrialPreparer(item, config, protocol, timer) for config, timer in points]
    results: list[tuple[list[dict], list[Pending]]] = [([], []) for _ in points]
    with nullcontext(camera) if camera is not None else open_camera(item) as camera:
        for index, trial in enumerate(trials):
            if starting is not None:
                starting(index)
            data, view = preparers[0].look(trial, camera)
            for preparer, (done, pending) in zip(preparers, results, strict=True):
                for result in preparer.planned(trial, data, view):
                    (pending if isinstance(result, Pending) else done).append(result)
    return results


def same_views(a: RunConfig, b: RunConfig) -> bool:
    """Whether two points render the same view of a trial they share: the same object scenes
    (``objects_key``: the objects, their physics, the gripper) and noise model; the trial (its
    placement, seed and camera error) is the rest of what a view is drawn from."""
    return objects_key(a) == objects_key(b) and a.noise == b.noise


class TrialPreparer:
    """Prepares the trials of one object: holds what they share (IK, planners, noise model)."""

    def __init__(
        self, item: PreparedObject, config: RunConfig, protocol: ProtocolConfig, timer: Timer
    ) -> None:
        built = item.built
        self.item, self.config, self.protocol, self.timer = item, config, protocol, timer
        self.ik = ArmIK(built.model, tool.tool_site(config, built.gripper))
        self.noise = make_noise(config.noise)
        self.grasp_config = config.grasp_config(built.gripper)
        self.gripper_index = built.model.actuator(built.gripper.actuator).id
        self.planners = [graspgen.resolve(method) for method in config.methods]

    def look(self, trial: TrialSpec, camera: DepthCamera) -> tuple[mujoco.MjData, View]:
        """The trial's start (the arm at home, the object placed) and its view from it."""
        built = self.item.built
        data = built.home_data()
        built.place_object(data, self.item.resting[trial.pose], trial.xy, trial.yaw)
        with self.timer.stage("render"):
            view = camera.view(data, self.noise, trial.seed, trial.camera_error())
        return data, view

    def planned(self, trial: TrialSpec, data: mujoco.MjData, view: View) -> list[Pending | dict]:
        """One entry per method: its trial ready to simulate, or its finished row (``data``,
        the trial's start, and ``view`` are read, not changed: a planner gets copies)."""
        built = self.item.built
        drawn = trial_columns(self.item, self.config, trial)
        gripping = dataclasses.replace(
            self.protocol, close_effort=self.config.close_effort, hold_force=drawn["hold_force"]
        )
        results: list[Pending | dict] = []
        for planner in self.planners:
            row = trial_row(trial, planner.name) | drawn
            grasp = self._plan(planner, view, data, trial, row)
            if grasp is None:
                results.append(row)
                continue
            row.update(grasp_columns(grasp))
            with self.timer.stage("ik"):
                try:
                    waypoints = plan_waypoints(self.ik, grasp, data.qpos, self.protocol)
                except UnreachableError as exc:
                    results.append({**row, "outcome": "unreachable", "detail": str(exc)})
                    continue
                model = built.model
                plan = build_plan(
                    waypoints, model.opt.timestep, model.nu, self.gripper_index, gripping
                )
            state = initial_state(model, data)
            controls = plan.controls.astype(control_dtype(self.config), copy=False)
            results.append(Pending(row, trial, state, controls, plan.checkpoints))
        return results

    def _plan(
        self,
        planner: graspgen.ResolvedPlanner,
        view: View,
        data: mujoco.MjData,
        trial: TrialSpec,
        row: dict,
    ) -> graspgen.Grasp | None:
        """The method's grasp, or ``None`` with ``row`` marked no_grasp: the planner found none
        (``GraspError``) or failed in any other way, ``sys.exit`` included (``planner_error``,
        its one-line message in ``detail``): a plug-in's bug ends its own trials, not the run.
        Each planner is given at most ``plan_timeout`` seconds (one that hangs ends its trial,
        not the run) and its own copy of the view, so one writing into its cloud changes no
        other method's, and the global random states seeded by the trial, so a plug-in drawing
        from ``np.random`` or ``random`` draws the same in any worker and any run."""
        context = graspgen.PlanContext(view.depth.copy(), view.intrinsics, view.pose.copy())
        config = self.grasp_config.replace(seed=trial.seed)
        reachable = functools.partial(self._reachable, data=data)
        seed_global_random(trial.seed)
        with self.timer.stage("plan"):
            try:
                with plan_time_limit(self.config.plan_timeout):
                    grasp = planner(view.points.copy(), config, reachable, context)
            except PlanTimeout as timeout:
                row.update(outcome="no_grasp", detail=timeout.detail, planner_error=True)
                return None
            except graspgen.GraspError as exc:
                row.update(outcome="no_grasp", detail=str(exc))
                return None
            except PLANNER_FAILURES as exc:  # a plug-in's own failure, with its row
                row.update(outcome="no_grasp", detail=failure_line(exc), planner_error=True)
                return None
        return grasp

    def _reachable(self, grasp: graspgen.Grasp, data: mujoco.MjData) -> bool:
        """Whether the arm reaches every waypoint of the trial's protocol for ``grasp`` from the
        trial's start, each seeded by the one before as the trial does (the grasp itself from
        the pregrasp, not from home: a third of the IK steps); the IK keeps the solves for the
        trial's own call."""
        with self.timer.stage("ik"):
            try:
                plan_waypoints(self.ik, grasp, data.qpos, self.protocol)
            except UnreachableError:
                return False
        return True
