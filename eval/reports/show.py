"""``graspeval show DIR --trial N``: replay one recorded trial (``eval.reports.sheet`` writes
its video and PNG sheet).

The trial is rebuilt from the folder's manifest, or a sweep point's config, and its row (object,
pose, place, seed, drawn mass, friction and softness), so the replay is the simulation that
produced the row; its checkpoints are classified again to show that it is.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd

import graspgen
from eval import configargs
from eval.backends.batch import initial_state
from eval.config import RunConfig
from eval.errors import ShowError
from eval.execution.batches import apply_draws, trial_model
from eval.progress import progress
from eval.results.files import SWEEP_INDEX, file_safe, read_trials, unfinished
from eval.studies.grid import point_file
from eval.studies.sweep import sweep_points
from eval.timer import Timer
from eval.trial.noise import make_noise
from eval.trial.objects import PreparedObject, prepare_objects
from eval.trial.prepare import Pending, open_camera, prepare_trials
from eval.trial.protocol import CHECKPOINTS, ProtocolConfig
from eval.trial.render import offscreen_renderer
from eval.trial.sampling import TrialSpec
from eval.trial.verdict import classify, read_checkpoints
from mjcf.scene import OBJECT_JOINT

CLOSE_UP = 0.45  # m from the replay's camera to what it looks at: a gripper fills the frame


@dataclasses.dataclass(frozen=True)
class Replay:
    """Frames of a replayed trial and what the sheet shows."""

    frames: list[np.ndarray]
    keyframes: dict[str, np.ndarray]
    depth: np.ndarray
    object_points: np.ndarray | None
    grasp: graspgen.Grasp | None
    outcome: str  # as the run recorded it
    replayed: str  # as the replay's checkpoints classify it (the recorded one if none ran)
    label: str  # object, resting pose, method and trial, for the sheet's title
    detail: str = ""  # the row's detail: why the planner gave no grasp, or what went wrong


def _recorded(folder: Path, point: int | None) -> tuple[RunConfig, Path]:
    """The config and rows file of a run's folder, or of point ``point`` of a sweep's."""
    if (folder / SWEEP_INDEX).is_file():
        configs = sweep_points(folder)
        if point is None or not 0 <= point < len(configs):
            said = "" if point is None else f" it has no point {point};"
            raise ShowError(
                f"{folder} holds a sweep;{said} name a point with --point 0 to {len(configs) - 1}"
            )
        rows = point_file(folder, point)
        if not rows.is_file():
            raise ShowError(f"{folder}: point {point} has not run yet (re-run the sweep to resume)")
        return configs[point], rows
    if point is not None:
        raise ShowError(f"{folder}: --point names a point of a sweep; this folder holds none")
    manifest, rows = folder / "manifest.json", folder / "trials.parquet"
    if not manifest.is_file() or not rows.is_file():
        raise ShowError(
            f"{folder}: needs manifest.json and trials.parquet from graspeval run, or a sweep's "
            f"{SWEEP_INDEX}{unfinished(folder)}"
        )
    return configargs.load_config_file(str(manifest), RunConfig), rows


def trial_stem(trial: int, method: str, point: int | None = None) -> str:
    """The name a trial's replay files share: ``[point_NNNN_]trial_NNNN[_METHOD]``."""
    where = "" if point is None else f"point_{point:04d}_"
    return f"{where}trial_{trial:04d}" + (f"_{method}" if method else "")


def _trial(
    folder: Path, trial: int, method: str | None, point: int | None
) -> tuple[RunConfig, TrialSpec, pd.Series]:
    config, trials = _recorded(folder, point)
    every = read_trials(trials)
    if method and method not in set(every["method"]):
        methods = ", ".join(sorted(set(every["method"])))
        where = folder if point is None else f"{folder} point {point}"
        raise ShowError(f"{where}: no rows of method {method!r}; its methods: {methods}")
    rows = every[every["trial"] == trial]
    if method:
        rows = rows[rows["method"] == method]
    if rows.empty:
        raise ShowError(
            f"{folder}: no trial {trial}; its trials are {every['trial'].min()} to "
            f"{every['trial'].max()}"
        )
    row = rows.iloc[0]
    spec = TrialSpec(
        trial=int(row["trial"]),
        object=str(row["object"]),
        pose=int(row["pose"]),
        pose_slot=int(row["pose_slot"]),
        rep=int(row["rep"]),
        xy=(float(row["x"]), float(row["y"])),
        yaw=float(row["yaw"]),
        mass_scale=float(row["mass_scale"]),
        friction_scale=float(row["friction_scale"]),
        seed=int(row["seed"]),
        camera_offset=tuple(float(row.get(f"camera_d{a}", 0.0)) for a in "xyz"),
        camera_tilt=tuple(float(row.get(f"camera_r{a}", 0.0)) for a in "xyz"),
        hold_shift=float(row.get("hold_shift", 0.0)),
        softness_scale=float(row.get("softness_scale", 1.0)),
    )
    return config, spec, row


@dataclasses.dataclass(frozen=True)
class _Rebuilt:
    """A recorded trial made again: what it ran with and where it starts."""

    config: RunConfig  # the run's, narrowed to the trial's object and method
    spec: TrialSpec
    row: pd.Series
    item: PreparedObject
    model: mujoco.MjModel  # the object's, with the trial's drawn mass, friction and softness
    data: mujoco.MjData  # the object placed, the arm at home
    pending: Pending | None  # None: the trial ended before simulation


def _rebuild(folder: Path, trial: int, method: str | None, point: int | None) -> _Rebuilt:
    config, spec, row = _trial(folder, trial, method, point)
    config = dataclasses.replace(config, objects=(spec.object,), methods=(str(row["method"]),))
    item = prepare_objects(config, Timer())[spec.object]
    data = item.built.home_data()
    item.built.place_object(data, item.resting[spec.pose], spec.xy, spec.yaw)
    failed = row.get("planner_error")
    if pd.notna(failed) and bool(failed):
        pending = []  # planned again, it could kill this process as it did its worker, or hang
    else:
        _, pending = prepare_trials(item, [spec], config, ProtocolConfig(), Timer())
    model = trial_model(item, spec)
    return _Rebuilt(config, spec, row, item, model, data, pending[0] if pending else None)


def export_trial(
    folder: Path, trial: int, method: str | None, out: Path, point: int | None = None
) -> Path:
    """Writes the trial's whole cell as MJCF (``out/[point_NNNN_]trial_NNNN_METHOD.xml``), its
    initial state the keyframe ``initial``: a trial that ended before simulation starts as it
    was placed, the arm at home."""
    from mjcf.export import export_cell

    made = _rebuild(folder, trial, method, point)
    if made.pending is not None:
        state, controls = made.pending.state, made.pending.controls
    else:
        state = initial_state(made.item.built.model, made.data)
        controls = made.data.ctrl[None].copy()
    name = file_safe(trial_stem(made.spec.trial, str(made.row["method"]), point))
    drawn = functools.partial(apply_draws, trial=made.spec)
    path = out / f"{name}.xml"
    return export_cell(made.item.asset, made.config.gripper, state, controls, path, drawn)


def view_live(
    folder: Path, trial: int, method: str | None = None, point: int | None = None
) -> None:
    """Replays the trial in ``mujoco.viewer`` in real time (needs a display)."""
    import time

    import mujoco.viewer

    made = _rebuild(folder, trial, method, point)
    model, data, pending = made.model, made.data, made.pending
    if pending is not None:
        mujoco.mj_setState(model, data, pending.state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    with mujoco.viewer.launch_passive(model, data) as viewer:
        for ctrl in pending.controls if pending is not None else []:
            if not viewer.is_running():
                return
            start = time.perf_counter()
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data)
            viewer.sync()
            time.sleep(max(0.0, model.opt.timestep - (time.perf_counter() - start)))


def replay(
    folder: Path, trial: int, method: str | None = None, fps: int = 25, point: int | None = None
) -> Replay:
    """Rebuilds and re-simulates the trial (of a sweep's ``point``), rendering ``fps`` frames
    per simulated second."""
    made = _rebuild(folder, trial, method, point)
    config, spec, row, model, pending = made.config, made.spec, made.row, made.model, made.pending
    item, built = made.item, made.item.built
    noise = make_noise(config.noise)
    with open_camera(item) as camera:
        view = camera.view(made.data, noise, spec.seed, spec.camera_error())
    depth, points = view.depth, view.points
    grasp_config = config.grasp_config(built.gripper).replace(seed=spec.seed)
    try:
        object_points = graspgen.analyse(points, grasp_config).segmentation.object_points
    except graspgen.GraspError:
        object_points = None
    grasp = recorded_grasp(row, built.gripper.finger_length, config.h)
    frames, keyframes, sensors = [], {}, []
    renderer = offscreen_renderer(model, height=360, width=480)

    def close_up(data: mujoco.MjData, checkpoint: str | None = None) -> np.ndarray:
        """The object and the gripper framed together; at the start the object alone (the
        arm is far, at home)."""
        place = data.joint(OBJECT_JOINT).qpos[:3]
        tcp = place if checkpoint == "start" else data.site(built.gripper.tcp_site).xpos
        renderer.update_scene(data, replay_view(place, tcp))
        return renderer.render()

    if pending is not None:
        trial_data = mujoco.MjData(model)
        mujoco.mj_setState(model, trial_data, pending.state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        every = max(1, round(1.0 / (fps * model.opt.timestep)))
        marks = dict(zip(pending.checkpoints.tolist(), CHECKPOINTS, strict=True))
        steps = progress(pending.controls, desc=f"replaying trial {spec.trial}", unit="step")
        for step, ctrl in enumerate(steps):
            trial_data.ctrl[:] = ctrl
            mujoco.mj_step(model, trial_data)
            if step % every == 0:
                frames.append(close_up(trial_data))
            if step in marks:
                keyframes[marks[step]] = close_up(trial_data, marks[step])
                sensors.append(trial_data.sensordata.copy())
    else:
        keyframes["start"] = close_up(made.data, "start")
        frames = [keyframes["start"]]
    renderer.close()
    outcome = replayed = str(row["outcome"])
    if sensors:
        checkpoints = read_checkpoints(model, built.gripper.touch_sensors, np.array(sensors))
        replayed = classify(checkpoints, built.cell.table_top, ProtocolConfig())
    label = (
        f"{spec.object}, pose {spec.pose} ({row.get('resting', 'resting')}), "
        f"{row['method']}, trial {spec.trial}" + ("" if point is None else f" of point {point}")
    )
    detail = "" if pd.isna(row.get("detail")) else str(row.get("detail"))
    return Replay(frames, keyframes, depth, object_points, grasp, outcome, replayed, label, detail)


def replay_view(object_position: np.ndarray, tcp: np.ndarray) -> mujoco.MjvCamera:
    """The replay's camera (the video's frames, the sheet's checkpoints): on the point between
    the object and the gripper's pads, close (0.45 m) while the gripper holds the object, drawn
    back to keep both in view once they are apart (twice their distance), so a grasp and a loss
    both show. It looks back at the robot's base from beyond the object, so the arm is behind
    the gripper."""
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (np.asarray(object_position) + np.asarray(tcp)) / 2
    camera.distance = max(CLOSE_UP, 2.0 * float(np.linalg.norm(np.subtract(object_position, tcp))))
    camera.azimuth = float(np.degrees(np.arctan2(-camera.lookat[1], -camera.lookat[0])))
    camera.elevation = -25.0
    return camera


def recorded_grasp(row: pd.Series, finger_length: float, h: float) -> graspgen.Grasp | None:
    """The grasp the row records (its pose and Euler angles; the centroid one finger length
    ahead, the pregrasp ``h`` behind it), none for a trial without one: never a re-planned one.
    """
    if pd.isna(row.get("grasp_x")) or row.get("grasp_kind") is None:
        return None
    rotation = graspgen.euler_to_rotation(row["theta_x"], row["theta_y"], row["theta_z"])
    position = np.array([row["grasp_x"], row["grasp_y"], row["grasp_z"]], dtype=float)
    fingertip = position + finger_length * rotation[:, 2]
    return graspgen.Grasp(
        kind=row["grasp_kind"], method=str(row["method"]), position=position,
        pregrasp=fingertip - h * rotation[:, 2],
        rotation=rotation, centroid=fingertip, width=float(row["width"]),
        finger_length=finger_length, upright=bool(row["upright"]),
        issues=tuple(filter(None, str(row.get("issues") or "").split("; "))),
    )  # fmt: skip
