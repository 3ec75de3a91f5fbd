"""A run end to end: for each trial render -> plan (each method) -> IK -> protocol -> backend ->
classify, one row per (trial, method)."""

from __future__ import annotations

import copy
import dataclasses
import sys
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

import graspgen
from eval import tool
from eval.backends import Batch, SharedModel, initial_state
from eval.config import RunConfig
from eval.ik import ArmIK
from eval.noise import make_noise
from eval.protocol import (
    CHECKPOINTS,
    ProtocolConfig,
    UnreachableError,
    build_plan,
    classify,
    plan_waypoints,
    read_checkpoints,
)
from eval.render import DepthCamera, scene_camera
from eval.rows import grasp_columns, ordered, trial_row
from eval.sampling import TrialSpec, sample_trials
from eval.timer import Timer
from mjcf import library, poses, scene
from mjcf.objects import ObjectAsset
from mjcf.padded import PaddedScene, pad_scenes


@dataclass(frozen=True)
class PreparedObject:
    """An object's compiled scene and everything reused across its trials."""

    asset: ObjectAsset
    built: scene.Scene
    resting: list[poses.RestingPose]


def make_backend(config: RunConfig):
    """The backend named by the run configuration."""
    if config.backend == "cpu":
        from eval.backends.cpu import CpuBackend

        return CpuBackend(workers=config.workers)
    from eval.backends.mjx import MjxBackend  # optional: needs jax

    impl = None if config.mjx_impl == "auto" else config.mjx_impl
    return MjxBackend(
        impl, config.mjx_chunk, config.mjx_contacts, config.mjx_graph_mode, config.mjx_streams
    )


def prepare_objects(config: RunConfig, timer: Timer) -> dict[str, PreparedObject]:
    """Builds (or loads from the cache) every object of the run and its scene."""
    prepared = {}
    for name in tqdm(config.objects, desc="objects", unit="obj", leave=False):
        with timer.stage("build"):
            asset = library.resolve(name, friction=config.friction)
            built = scene.build_scene(asset, config.gripper)
            prepared[name] = PreparedObject(asset, built, poses.stable_poses(asset, config.poses))
    return prepared


def warn_fewer_poses(config: RunConfig, prepared: dict[str, PreparedObject]) -> None:
    """One line per object with fewer distinct resting poses than the run asks for: its pose
    slots reuse them, and the per-pose tables show each pose with its own n."""
    for name, item in prepared.items():
        if len(item.resting) < config.poses:
            tqdm.write(
                f"graspeval: {name} has {len(item.resting)} distinct resting pose(s), not "
                f"{config.poses}: its {config.poses * config.reps} trials share them",
                file=sys.stderr,
            )


def run_trial_specs(config: RunConfig, prepared: dict[str, PreparedObject]) -> list[TrialSpec]:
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


def run_trials(
    config: RunConfig, protocol: ProtocolConfig | None = None, out: Path | None = None
) -> tuple[list, Timer]:
    """Runs every trial of ``config``; returns the rows (dicts) and the time per stage.

    With ``config.ray`` the trials run as shards on a Ray cluster, kept in ``out/shards``.
    """
    protocol = protocol or ProtocolConfig()
    timer = Timer()
    prepared = prepare_objects(config, timer)
    gripper = next(iter(prepared.values())).built.gripper
    config.grasp_config(gripper)  # refuse bad planner parameters before any trial
    tool.tool_site(config, gripper)
    warn_fewer_poses(config, prepared)
    trials = run_trial_specs(config, prepared)
    if config.ray:
        from eval.distributed import run_on_ray

        with timer.stage("ray"):
            rows = run_on_ray(config, trials, out or Path("runs") / "ray", protocol)
        return ordered(rows, config), timer
    from eval.workers import process_count, run_in_processes

    rows: list[dict] = []
    backend = make_backend(config)  # one for all objects: MJX keeps its compilations
    padded = padded_scene(prepared, config, backend)
    processes = process_count(config, len(trials))
    with tqdm(total=len(trials) * len(config.methods), desc="trials", unit="trial") as bar:
        if processes > 1:
            rows = run_in_processes(
                config, protocol, prepared, trials, backend, timer, bar, processes, padded
            )
        else:
            pending = []
            for name, item in prepared.items():
                mine = [t for t in trials if t.object == name]
                pending += prepare_trials(item, mine, config, protocol, timer, rows, bar)
            simulate(prepared, pending, config, protocol, timer, rows, bar, backend, padded)
    timer.backend = backend.record()
    return ordered(rows, config), timer


@dataclass
class Pending:
    """A trial planned and ready to simulate (small enough to pass between processes)."""

    row: dict
    trial: TrialSpec
    state: np.ndarray
    controls: np.ndarray
    checkpoints: np.ndarray


def _trial_model(item: PreparedObject, trial: TrialSpec) -> mujoco.MjModel:
    model = item.built.model
    if (trial.mass_scale, trial.friction_scale, trial.softness_scale) == (1.0, 1.0, 1.0):
        return model
    model = copy.copy(model)  # this trial's object differs: its own model
    body = model.body(scene.OBJECT).id
    model.body_mass[body] *= trial.mass_scale
    model.body_inertia[body] *= trial.mass_scale
    model.geom_friction[model.geom_bodyid == body, 0] *= trial.friction_scale
    model.geom_solref[model.geom_bodyid == body, 0] *= trial.softness_scale
    mujoco.mj_setConst(model, mujoco.MjData(model))  # derived quantities follow the new mass
    return model


def prepare_trials(
    item: PreparedObject,
    trials: list[TrialSpec],
    config: RunConfig,
    protocol: ProtocolConfig,
    timer: Timer,
    rows: list[dict],
    bar: tqdm | None = None,
    camera: DepthCamera | None = None,
) -> list[Pending]:
    """Renders, plans and solves the IK of ``trials``; returns those left to simulate.

    ``camera`` (on ``item``'s model) is kept open by a caller that comes back with more
    trials (an OpenGL context costs tens of milliseconds); by default one is opened here.

    Trials that end before simulation (no_grasp, unreachable) are appended to ``rows``.
    """
    built = item.built
    ik = ArmIK(built.model, tool.tool_site(config, built.gripper))
    hold = tool.hold_force(config, built.gripper)
    kinds = [poses.resting_kind(item.asset, pose) for pose in item.resting]
    noise = make_noise(config.noise)
    grasp_config = config.grasp_config(built.gripper)
    gripper_index = built.model.actuator(built.gripper.actuator).id
    pending = []
    with nullcontext(camera) if camera is not None else open_camera(item) as camera:
        for trial in trials:
            data = built.home_data()
            built.place_object(data, item.resting[trial.pose], trial.xy, trial.yaw)
            with timer.stage("render"):
                points = camera.points(data, noise, trial.seed, trial.camera_error())
            gripping = dataclasses.replace(
                protocol, close_effort=config.close_effort, hold_force=trial.hold_force(hold)
            )
            drawn = {"resting": kinds[trial.pose], "hold_force": gripping.hold_force}
            for method in config.methods:
                row = trial_row(trial, method) | drawn
                with timer.stage("plan"):
                    try:
                        grasp = graspgen.plan(
                            points, method, grasp_config.replace(seed=trial.seed),
                            reachable=lambda g, q=data.qpos: _reachable(ik, g, q, protocol, timer),
                        )  # fmt: skip
                    except graspgen.GraspError as exc:
                        rows.append({**row, "outcome": "no_grasp", "detail": str(exc)})
                        if bar is not None:
                            bar.update()
                        continue
                row.update(grasp_columns(grasp))
                with timer.stage("ik"):
                    try:
                        waypoints = plan_waypoints(ik, grasp, data.qpos, protocol)
                    except UnreachableError as exc:
                        rows.append({**row, "outcome": "unreachable", "detail": str(exc)})
                        if bar is not None:
                            bar.update()
                        continue
                    plan = build_plan(
                        waypoints, built.model.opt.timestep, built.model.nu, gripper_index, gripping
                    )
                state = initial_state(built.model, data)
                pending.append(Pending(row, trial, state, plan.controls, plan.checkpoints))
    return pending


def open_camera(item: PreparedObject) -> DepthCamera:
    """The depth camera of ``item``'s scene, with the object's and the table's reflectivity."""
    return scene_camera(item.built, item.asset)


def _reachable(
    ik: ArmIK, grasp: graspgen.Grasp, q: np.ndarray, protocol: ProtocolConfig, timer: Timer
) -> bool:
    """Whether the arm reaches every waypoint of the trial's protocol for ``grasp`` from ``q``,
    each seeded by the one before as the trial does (the grasp itself from the pregrasp, not
    from home: a third of the IK steps); ``ik`` keeps the solves for the trial's own call."""
    with timer.stage("ik"):
        try:
            plan_waypoints(ik, grasp, q, protocol)
        except UnreachableError:
            return False
    return True


def padded_scene(
    prepared: dict[str, PreparedObject], config: RunConfig, backend
) -> PaddedScene | None:
    """The objects padded to one model structure, for a backend that batches them together."""
    if not getattr(backend, "pads_objects", False):
        return None
    return pad_scenes([item.asset for item in prepared.values()], config.gripper)


def simulate(
    prepared: dict[str, PreparedObject],
    pending: list[Pending],
    config: RunConfig,
    protocol: ProtocolConfig,
    timer: Timer,
    rows: list[dict],
    bar: tqdm | None = None,
    backend=None,
    padded: PaddedScene | None = None,
) -> None:
    """Runs the pending trials on ``backend`` (default: the configured one): one batch of all
    objects on the ``padded`` scene, else a batch per object."""
    backend = backend or make_backend(config)
    if padded is None:
        groups = [[p for p in pending if p.trial.object == name] for name in prepared]
    else:
        groups = [pending]
    for group in filter(None, groups):
        with timer.stage("physics"):
            traces = backend.run(make_batch(prepared, group, padded))
        record_traces(prepared, group, traces, protocol, rows, bar)


def make_batch(
    prepared: dict[str, PreparedObject], group: list[Pending], padded: PaddedScene | None
) -> Batch:
    """The backend's batch of ``group``'s trials (on the ``padded`` scene if given)."""
    models = [_trial_model(prepared[p.trial.object], p.trial) for p in group]
    return Batch(
        models=models,
        initial_states=np.array([p.state for p in group]),
        controls=[p.controls for p in group],
        checkpoints=np.array([p.checkpoints for p in group]),
        shared=_shared(padded, group, models) if padded else None,
    )


def record_traces(
    prepared: dict[str, PreparedObject],
    group: list[Pending],
    traces: np.ndarray,
    protocol: ProtocolConfig,
    rows: list[dict],
    bar: tqdm | None = None,
) -> None:
    """Classifies each simulated trial of ``group`` from its checkpoint sensors; appends rows."""
    for p, trace in zip(group, traces, strict=True):
        built = prepared[p.trial.object].built
        points = read_checkpoints(built.model, built.gripper.touch_sensors, trace)
        outcome = classify(points, built.cell.table_top, protocol)
        moved = points[CHECKPOINTS.index("moved")]
        rows.append({**p.row, "outcome": outcome, "object_z_moved": float(moved.object_pos[2])})
        if bar is not None:
            bar.update()


def _shared(padded: PaddedScene, pending: list[Pending], models: list) -> SharedModel:
    """The padded model and each trial's values (computed once per distinct model)."""
    values: dict[int, dict] = {}
    for p, model in zip(pending, models, strict=True):
        if id(model) not in values:
            values[id(model)] = padded.values(p.trial.object, model)
    return SharedModel(padded.model, [values[id(model)] for model in models])
