"""``graspeval run`` end to end on a tiny protocol, and its reproducibility."""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import time

import numpy as np
import pandas as pd
import pandas.testing
import pytest

from eval.backends.cpu import CpuBackend
from eval.cli import main
from eval.execution import dispatch
from eval.trial.verdict import OUTCOMES

TINY = ["--objects", "tube,duct_tape", "--poses", "1", "--reps", "1", "--seed", "3"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    exe = shutil.which("graspeval")
    done = subprocess.run([exe, "run", *TINY, "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return out, done


def test_run_writes_every_output_with_the_contract_columns(tiny_run):
    out, done = tiny_run
    for name in (
        "trials.parquet",
        "summary.json",
        "summary.md",
        "failure_rates.png",
        "failure_rates.svg",
        "manifest.json",
    ):
        assert (out / name).stat().st_size > 0
    frame = pd.read_parquet(out / "trials.parquet")
    assert {"trial", "object", "pose", "rep", "method", "grasp_kind", "outcome", "seed"} <= set(
        frame
    )
    assert len(frame) == 2 * 2  # 2 objects x 1 pose x 1 rep x 2 methods
    assert set(frame["outcome"]) <= set(OUTCOMES)
    summary = json.loads((out / "summary.json").read_text())
    for method in ("denoun", "suzuki"):
        entry = summary["methods"][method]
        assert entry["n"] == 2 and set(entry["counts"]) == set(OUTCOMES)
        assert sum(entry["counts"].values()) == 2
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["objects"] == ["tube", "duct_tape"] and manifest["seed"] == 3
    assert "failed attempt" in done.stdout and "| denoun |" in done.stdout


def test_same_seed_gives_identical_trials(tiny_run, tmp_path):
    out, _ = tiny_run
    assert main(["run", *TINY, "--out", str(tmp_path), "--workers", "1"]) == 0
    pandas.testing.assert_frame_equal(
        pd.read_parquet(out / "trials.parquet"), pd.read_parquet(tmp_path / "trials.parquet")
    )


# 10 trials of the tube, the reference for the tests that make the same rows another way
TEN = ["run", "--objects", "tube", "--poses", "2", "--reps", "5", "--seed", "5"]


@pytest.fixture(scope="module")
def one_process_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("one")
    assert main([*TEN, "--out", str(out), "--workers", "1"]) == 0
    return pd.read_parquet(out / "trials.parquet")


def test_worker_processes_give_the_rows_of_one_process(one_process_rows, tmp_path):
    # Two tasks of eight and two trials, planned in two spawned workers while the main process
    # simulates; the rows must not depend on where or in which order they were made.
    began = time.perf_counter()
    assert main([*TEN, "--out", str(tmp_path / "two"), "--workers", "2"]) == 0
    wall = time.perf_counter() - began
    one = one_process_rows
    two = pd.read_parquet(tmp_path / "two" / "trials.parquet")
    assert len(one) == 2 * 5 * 2
    pandas.testing.assert_frame_equal(one, two)
    manifest = json.loads((tmp_path / "two" / "manifest.json").read_text())
    assert manifest["seconds"]["host_wall"] > 0 and manifest["backend"]["name"] == "cpu"
    # The run's milestones, in the order the pipeline reaches them, all within its wall.
    milestones = manifest["milestones"]
    assert list(milestones) == [
        "workers spawned",
        "objects ready",
        "backend made",
        "first trials planned",
        "all trials planned",
        "physics done",
    ]
    assert min(milestones.values()) >= 0
    assert sorted(milestones.values()) == list(milestones.values())
    assert milestones["physics done"] < wall


def test_the_workers_plan_while_the_backend_is_made(one_process_rows, tmp_path, monkeypatch):
    # The backend is made only once a worker is at one of its trials (its whereabouts say so):
    # a run that gave out its tasks after making its backend would wait here for ever.
    spawned = []
    start_workers, make_backend = dispatch.start_workers, dispatch.make_backend

    def start_and_keep(*args):
        spawned.append(start_workers(*args))
        return spawned[-1]

    def made_once_a_trial_is_under_way(config):
        deadline = time.monotonic() + 120
        while not any(i >= 0 for i, _ in spawned[0].whereabouts.read().values()):
            if time.monotonic() > deadline:
                raise RuntimeError("no worker was at a trial while the backend was made")
            time.sleep(0.01)
        return make_backend(config)

    monkeypatch.setattr(dispatch, "start_workers", start_and_keep)
    monkeypatch.setattr(dispatch, "make_backend", made_once_a_trial_is_under_way)
    assert main([*TEN, "--out", str(tmp_path), "--workers", "2"]) == 0
    rows = pd.read_parquet(tmp_path / "trials.parquet")
    pandas.testing.assert_frame_equal(one_process_rows, rows)  # and the rows are the same


class _QueueTakingBackend(CpuBackend):
    """The cpu backend behind the interface of one that takes its batches from a queue (the
    mjx backend's), finishing them in reverse order of arrival."""

    takes_queue = True

    def run_queue(self, jobs: queue.Queue, done) -> float:
        taken = list(iter(jobs.get, None))
        for key, batch in reversed(taken):
            done(key, self.run(batch))
        self.batch_sizes = [len(batch.controls) for _, batch in taken]
        return 1.0


def test_a_backend_taking_a_queue_gets_every_batch_and_gives_the_same_rows(
    one_process_rows, tmp_path, monkeypatch
):
    backend = _QueueTakingBackend(workers=1)
    backend.chunk = 4  # batches of 4 as the two tasks' trials come, the rest at the end
    monkeypatch.setattr(dispatch, "make_backend", lambda config: backend)
    assert main([*TEN, "--out", str(tmp_path / "queued"), "--workers", "2"]) == 0
    rows = pd.read_parquet(tmp_path / "queued" / "trials.parquet")
    pandas.testing.assert_frame_equal(one_process_rows, rows)
    simulated = (~rows["outcome"].isin(["no_grasp", "unreachable"])).sum()
    assert sum(backend.batch_sizes) == simulated and len(backend.batch_sizes) >= 3
    assert max(backend.batch_sizes) == 4
    manifest = json.loads((tmp_path / "queued" / "manifest.json").read_text())
    assert manifest["seconds"]["physics"] == 1.0  # what the backend said it spent


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--objects", "teapot"], "unknown object"),
        (["--methods", "magic"], "methods"),
        (["--reps", "0"], "reps must be at least 1"),
        (["--crop-z-min", "1", "--crop-z-max", "0"], "exceeds max"),
        (["--backend", "gpu"], "invalid choice|must be one of"),
        (["--backend", "mjx", "--mjx-impl", "jax", "--mass-jitter", "0.1"], "warp"),
        (["--friction-scale", "0"], "friction_scale must be positive"),
        (["--friction-scale", "-0.5"], "friction_scale must be positive"),
        (["--decompose-timeout", "0"], "decompose_timeout must be positive"),
        (["--decompose-timeout", "1e12"], "decompose_timeout must be positive seconds up to 86400"),
        (["--plan-timeout", "1e12"], "plan_timeout must be 0 (no limit) or positive seconds up to"),
        (["--plan-timeout", "-1"], "plan_timeout must be 0 (no limit) or positive seconds up to"),
        (["--noise", "kinect_v1"], "invalid choice|must be one of"),
        (["--tool-point", "wrist"], "invalid choice|must be one of"),
        (["--camera-jitter", "2"], "camera_jitter needs 2"),
        (["--camera-jitter", "2,-1"], "camera_jitter must be two non-negative"),
        (["--hold-force", "1.5"], "hold_force must be in"),
        (["--close-effort", "0"], "close_effort must be in"),
        (["--softness-jitter", "1"], "softness_jitter must be in"),
        (["--mass-jitter", "1"], "mass_jitter must be in [0, 1), got 1.0"),
        (["--friction-jitter", "-0.1"], "friction_jitter must be in [0, 1), got -0.1"),
        (["--scale", "-0.001"], "scale must be positive"),
        (["--mass", "0"], "mass must be positive"),
        (["--min-object-points", "0"], "min_object_points must be positive"),
        (["--h", "0.05"], "pregrasp_distance (0.05) must be at least finger_length"),
        (["--methods", "denoun,denoun"], "name each planner once"),
        (["--methods", ","], "methods: name at least one planner (graspeval planners lists"),
        (["--seed", "-1"], "seed must be 0 or more"),
        (["--seed", "-1", "--objects", "pybullet:3"], "seed must be 0 or more"),
        (["--h", "nan"], "h must be a finite number"),
        (["--friction", "inf"], "friction must be a finite number"),
    ],
)
def test_bad_run_flags_are_refused_in_one_line(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        raise SystemExit(main(["run", *args, "--out", str(tmp_path / "x")]))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and any(m in err[0] for m in message.split("|"))


def test_config_file_says_what_the_flags_say(tmp_path, tiny_run):
    out, _ = tiny_run
    toml = tmp_path / "tiny.toml"
    toml.write_text('objects = ["tube", "duct_tape"]\nposes = 1\nreps = 1\nseed = 3\nworkers = 1\n')
    assert main(["run", "--config", str(toml), "--out", str(tmp_path / "a")]) == 0
    pandas.testing.assert_frame_equal(
        pd.read_parquet(out / "trials.parquet"), pd.read_parquet(tmp_path / "a" / "trials.parquet")
    )
    # the manifest of a run feeds back in; a flag given with it wins
    manifest = out / "manifest.json"
    assert (
        main(["run", "--config", str(manifest), "--reps", "1", "--out", str(tmp_path / "b")]) == 0
    )
    again = json.loads((tmp_path / "b" / "manifest.json").read_text())["config"]
    assert {k: v for k, v in again.items() if k != "out"} == {
        k: v for k, v in json.loads(manifest.read_text())["config"].items() if k != "out"
    }


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("bad.toml", "colour = 'red'\n", "unknown field 'colour'; see --help"),
        ("bad.toml", "fricton = 0.5\n", "unknown field 'fricton' (did you mean 'friction'?)"),
        ("bad.toml", "poses = 'many'\n", "must be an integer"),
        ("bad.toml", "= =", "cannot read"),
        ("bad.toml", "h = [0.3]\n", "h takes one value, not a list; got [0.3]"),
        ("bad.toml", "mass = [0.3]\n", "mass takes one value, not a list"),  # optional: float
        ("empty.obj", "", "a config file is TOML (.toml, run fields) or a run's manifest.json"),
        ("other.json", '{"a": 1}', "not a run's manifest.json"),
    ],
)
def test_bad_config_file_is_refused_in_one_line(tmp_path, capsys, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    assert main(["run", "--config", str(path), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_show_writes_a_video_whose_frames_differ_and_a_sheet(tiny_run):
    import imageio.v2 as imageio
    import numpy as np

    out, _ = tiny_run
    show = ["show", str(out), "--trial", "0", "--method", "denoun", "--format", "gif"]
    assert main([*show, "--fps", "5"]) == 0
    video = out / "show" / "trial_0000_denoun.gif"
    frames = imageio.mimread(video, memtest=False)
    assert len(frames) >= 6 * 5  # the static hold and the shake alone last 6 s
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0  # the arm moved
    assert (out / "show" / "trial_0000_denoun.png").read_bytes()[:4] == b"\x89PNG"
    assert main([*show, "--fps", "0"]) == 2


@pytest.mark.parametrize(
    ("tcp", "lookat", "distance"),
    [
        ((0.6, 0.2, 0.05), (0.6, 0.2, 0.05), 0.45),  # holding it: a close-up
        ((0.6, 0.2, 0.45), (0.6, 0.2, 0.25), 0.8),  # 0.4 m above it: both in view
    ],
)
def test_the_replays_camera_frames_object_and_gripper_from_beyond_the_object(tcp, lookat, distance):
    import mujoco

    from eval.reports.show import replay_view

    camera = replay_view(np.array([0.6, 0.2, 0.05]), np.array(tcp))
    np.testing.assert_allclose(camera.lookat, lookat)
    assert camera.distance == pytest.approx(distance)
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    data, scene = mujoco.MjData(model), mujoco.MjvScene(model, maxgeom=10)
    mujoco.mjv_updateScene(
        model, data, mujoco.MjvOption(), None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene
    )
    eye = np.mean([scene.camera[i].pos for i in range(2)], axis=0)  # MuJoCo's own placement
    assert np.linalg.norm(eye - lookat) == pytest.approx(distance, rel=1e-3)
    away = np.array(lookat[:2]) / np.linalg.norm(lookat[:2])  # from the robot's base outwards
    assert np.dot(eye[:2] - np.array(lookat[:2]), away) == pytest.approx(
        distance * np.cos(np.radians(25)), rel=1e-3
    )  # straight beyond the object, so the arm, coming from the base, is behind the gripper


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--trial", "99"], "no trial 99; its trials are 0 to 1"),
        (
            ["--trial", "0", "--method", "magic"],
            "no rows of method 'magic'; its methods: denoun, suzuki",
        ),
    ],
)
def test_show_names_the_trials_and_methods_a_run_has(tiny_run, capsys, flags, message):
    out, _ = tiny_run
    assert main(["show", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


JITTERED = [
    *("run", "--objects", "tube", "--poses", "2", "--reps", "2", "--seed", "9", "--workers", "1"),
    *("--friction-jitter", "0.3", "--mass-jitter", "0.2", "--hold-jitter", "0.05"),
    *("--camera-jitter", "3,0.5", "--friction-scale", "0.8", "--softness-jitter", "0.3"),
]


def test_a_jittered_run_repeats_with_its_seed_and_records_every_draw(tmp_path):
    frames = []
    for name in ("a", "b"):
        assert main([*JITTERED, "--out", str(tmp_path / name)]) == 0
        frames.append(pd.read_parquet(tmp_path / name / "trials.parquet"))
    pandas.testing.assert_frame_equal(*frames)
    rows = frames[0]
    assert rows["friction_scale"].between(0.8 * 0.7, 0.8 * 1.3).all()
    assert rows["friction_scale"].nunique() == 4  # one draw per trial, shared by the methods
    assert rows["mass_scale"].between(0.8, 1.2).all() and rows["mass_scale"].nunique() == 4
    assert (rows["hold_force"] - 0.13).abs().max() <= 0.05 and rows["hold_force"].nunique() == 4
    for axis in "xyz":
        assert rows[f"camera_d{axis}"].abs().max() <= 0.003
        assert rows[f"camera_r{axis}"].abs().max() <= np.radians(0.5)
    assert rows["camera_dx"].nunique() == 4
    assert rows["softness_scale"].between(0.7, 1.3).all() and rows["softness_scale"].nunique() == 4


def test_a_run_into_a_folder_holding_a_run_is_refused_before_any_work(tiny_run, capsys):
    out, _ = tiny_run
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()}
    assert main(["run", *TINY, "--out", str(out)]) == 2
    assert f"{out} already holds a run (manifest.json)" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()} == before


@pytest.mark.parametrize(
    "command", [["run"], ["sweep", "--grid", "h=0.2,0.3"], ["tune", "--param", "h=0.2:0.3"]]
)
def test_an_out_folder_that_cannot_be_written_is_refused_before_any_work(command, tmp_path, capsys):
    not_a_folder = tmp_path / "a_file"
    not_a_folder.write_text("")
    out = not_a_folder / "run"
    assert main([*command, *TINY, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: {not_a_folder} is a file; give a folder" in err
    assert "trials:" not in err  # no trial was started
    pipe = tmp_path / "pipe"  # nor a file's other kinds (a pipe, a device such as /dev/null)
    os.mkfifo(pipe)
    assert main([*command, *TINY, "--out", str(pipe)]) == 2
    assert f"--out {pipe}: {pipe} is a file; give a folder" in capsys.readouterr().err


def test_the_report_of_a_run_shows_its_figure_and_renders_its_markdown(tiny_run):
    out, _ = tiny_run
    assert main(["report", str(out), "--worst", "1"]) == 0
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 1  # the failure figure, inlined
    assert "<em>failed attempt</em>" in page and "*failed attempt*" not in page
    assert "`" not in page.split("<body>")[1]  # code spans rendered, not shown raw
    assert (out / "success_vs_shape.svg").is_file()  # two objects: success against their shape
    rows = pd.read_parquet(out / "trials.parquet")
    rates = rows.groupby(["object", "method"])["outcome"].apply(lambda o: (o == "success").mean())
    differ = (rates.unstack()["denoun"] != rates.unstack()["suzuki"]).any()
    said = "Where denoun and suzuki differ most:" if differ else "succeed equally often"
    assert said in (out / "report.md").read_text()
    for method in ("denoun", "suzuki"):  # a failed trial of an object with its lowest rate
        mine = rows[rows["method"] == method]
        rates = mine.groupby("object")["outcome"].apply(lambda o: (o == "success").mean())
        if rates.min() < 1:
            sheets = [p.name for p in (out / "worst").glob(f"{method}_*.png")]
            assert sheets in (
                [f"{method}_{name}.png"] for name in rates[rates == rates.min()].index
            )
            assert f"](worst/{sheets[0]})" in (out / "report.md").read_text()


def test_the_worst_objects_are_the_lowest_rates_earliest_failures_then_more_trials_first():
    from eval.reports.worst import worst_objects

    # s success, d dropped (lost in the shake), f failed attempt (never held), u unstable
    outcomes = {"a": "ssd", "b": "sd", "c": "ddd", "d": "d", "e": "s", "f": "fu", "g": "u"}
    names = {"s": "success", "d": "dropped", "f": "failed_attempt", "u": "unstable"}
    frame = pd.DataFrame(
        [
            {"object": name, "method": "m", "outcome": names[o]}
            for name, text in outcomes.items()
            for o in text
        ]
    )
    # f: never held once, and lost while held once; g lost while held; c, d lost in the shake
    assert worst_objects(frame, "m", 5) == [
        ("f", 0, 2),
        ("g", 0, 1),
        ("c", 0, 3),
        ("d", 0, 1),
        ("b", 1, 2),
    ]


def test_overwrite_replaces_a_run_and_its_replays(tmp_path):
    out = tmp_path / "run"
    args = ["run", "--objects", "tube", "--poses", "1", "--reps", "1", "--methods", "denoun"]
    assert main([*args, "--out", str(out)]) == 0
    assert main(["report", str(out)]) == 0
    (out / "show").mkdir()
    (out / "show" / "trial_0000.png").write_bytes(b"an old trial's sheet")
    (out / "notes.txt").write_text("the user's own")
    assert main([*args, "--seed", "8", "--out", str(out), "--overwrite"]) == 0
    assert not (out / "show").exists() and (out / "notes.txt").exists()
    assert not any((out / name).exists() for name in ("report.html", "report_failure_rates.svg"))
    assert json.loads((out / "manifest.json").read_text())["seed"] == 8


def test_an_overwrite_stopped_before_it_is_done_leaves_the_old_run(tmp_path, monkeypatch):
    out = tmp_path / "run"
    args = ["run", "--objects", "tube", "--poses", "1", "--reps", "1", "--methods", "denoun"]
    assert main([*args, "--out", str(out)]) == 0
    (out / "show").mkdir()
    (out / "show" / "trial_0000.png").write_bytes(b"the old trial's sheet")

    def interrupted(*_, **__):
        raise KeyboardInterrupt

    monkeypatch.setattr("eval.api.run_trials", interrupted)
    assert main([*args, "--seed", "8", "--out", str(out), "--overwrite"]) == 130
    assert json.loads((out / "manifest.json").read_text())["seed"] == 0
    assert (out / "show" / "trial_0000.png").exists() and (out / "trials.parquet").exists()


def test_a_run_too_large_for_the_memory_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    from eval.config import RunConfig
    from eval.errors import RunConfigError

    monkeypatch.setattr("eval.execution.dispatch.physical_memory", lambda: 19_000_000)
    monkeypatch.setattr("eval.execution.points.build_in_workers", pytest.fail)  # nothing built
    never = tmp_path / "never"
    args = ["run", "--objects", "tube", "--poses", "3", "--reps", "1000", "--out", str(never)]
    assert main(args) == 2
    assert not never.exists()  # nor a journal left behind
    # 3,000 trials x 600 B + 6,000 rows x 3,000 B = 19.8 MB, over the 19 MB given
    expected = "3,000 trials (6,000 rows) need about 19.8 MB to hold their rows, more than this "
    assert expected + "machine's 19.0 MB" in capsys.readouterr().err
    dispatch.refuse_oversized([RunConfig(objects=("tube",), reps=900)])  # 17.8 MB: it fits
    with pytest.raises(RunConfigError, match="5,400 trials"):  # a sweep's points together
        dispatch.refuse_oversized([RunConfig(objects=("tube",), reps=900)] * 2)


def test_run_and_plan_share_the_knobs_names():
    from eval.cli import build_parser
    from eval.cli.common import run_config

    parser = build_parser({"run"})
    as_plan = run_config(parser.parse_args(
        ["run", "--crop", "0.1,-0.2,-0.05,0.8,0.2,0.4", "--pregrasp-distance", "0.3"]
    ))  # fmt: skip
    six = ["--crop-x-min", "0.1", "--crop-y-min", "-0.2", "--crop-z-min", "-0.05",
           "--crop-x-max", "0.8", "--crop-y-max", "0.2", "--crop-z-max", "0.4"]  # fmt: skip
    as_run = run_config(parser.parse_args(["run", *six, "--h", "0.3"]))
    assert as_plan == as_run and as_run.h == 0.3 and as_run.crop_y_min == -0.2
    assert main(["run", "--crop", "0,0,0", "--out", "never"]) == 2


def test_run_help_puts_every_field_in_exactly_one_section(capsys):
    import dataclasses
    import re

    from eval.cli.common import run_flag_sections
    from eval.config import RunConfig

    sections = run_flag_sections()
    named = [name for names in sections.values() for name in names]
    assert sorted(named) == sorted(f.name for f in dataclasses.fields(RunConfig))
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    headings = re.findall(r"^run parameters — (.+):$", text, flags=re.MULTILINE)
    assert headings == list(sections)
    parts = re.split(r"^run parameters — .+:$", text, flags=re.MULTILINE)[1:]
    blocks = dict(zip(headings, parts, strict=True))
    planner = set(re.findall(r"^  (--[a-z-]+)", blocks["planner"], flags=re.MULTILINE))
    assert {"--h", "--crop-x-min", "--min-object-points", "--axis-rule"} <= planner
    assert "--hold-force" in blocks["grasp and contact physics"] and "--hold-force" not in planner


def test_a_value_list_that_starts_with_a_minus_sign_is_a_value(capsys):
    """argparse reads "-0.4,..." as an unknown option unless told it is a number list."""
    from eval.cli import build_parser
    from eval.cli.common import run_config

    parser = build_parser({"run"})
    config = run_config(parser.parse_args(["run", "--crop", "-0.4,-0.2,-0.05,-0.1,0.2,0.4"]))
    assert (config.crop_x_min, config.crop_y_min, config.crop_x_max) == (-0.4, -0.2, -0.1)
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "--crop", "-x"])  # still an option, and an unknown one
    assert "argument --crop: expected one argument" in capsys.readouterr().err


def test_booleans_are_flags_with_a_no_form():
    from eval.cli import build_parser
    from eval.cli.common import run_config

    parser = build_parser({"run"})
    assert (
        run_config(parser.parse_args(["run", "--no-centroid-correction"])).centroid_correction
        is False
    )
    assert run_config(parser.parse_args(["run"])).centroid_correction is True


def test_flags_of_several_values_take_them_apart_or_comma_separated():
    # ``--objects meshes/*.obj`` reaches graspeval as many arguments once the shell expands it
    from eval.cli import build_parser
    from eval.cli.common import run_config

    parser = build_parser({"run"})

    def config(*args: str):
        return run_config(parser.parse_args(["run", *args, "--poses", "1"]))

    apart = config("--objects", "tube", "duct_tape#mass=0.2,scale=1.1", "--methods", "suzuki")
    joined = config("--objects", "tube,duct_tape#mass=0.2,scale=1.1", "--methods", "suzuki")
    assert apart == joined
    assert apart.objects == ("tube", "duct_tape#mass=0.2,scale=1.1")
    assert apart.methods == ("suzuki",) and apart.poses == 1
    assert config("--methods", "suzuki", "denoun").methods == ("suzuki", "denoun")
    assert config("--objects", "tube", "--objects", "gloves,duct_tape").objects == (
        "tube", "gloves", "duct_tape",
    )  # fmt: skip


def test_show_refuses_an_export_folder_it_cannot_write_in_one_line(tiny_run, tmp_path, capsys):
    out, _ = tiny_run
    under_a_file = out / "manifest.json" / "cell"
    assert main(["show", str(out), "--trial", "0", "--export", str(under_a_file)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--export {under_a_file}: {under_a_file.parent} is a file;" in err[0]


def test_show_exports_the_trials_cell_as_mjcf(tiny_run, tmp_path):
    import mujoco

    out, _ = tiny_run
    assert (
        main(["show", str(out), "--trial", "0", "--method", "suzuki", "--export", str(tmp_path)])
        == 0
    )
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "trial_0000_suzuki.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("initial").id)
    rows = pd.read_parquet(out / "trials.parquet")
    placed = rows[(rows["trial"] == 0) & (rows["method"] == "suzuki")].iloc[0]
    object_xy = data.joint("object_free").qpos[:2]
    np.testing.assert_allclose(object_xy, [placed["x"], placed["y"]], atol=1e-5)


def test_show_replays_and_exports_a_trial_with_its_own_drawn_mass_and_friction(tmp_path, capsys):
    """Under its object's nominal model each of these trials ends unstable; under the drawn
    one it was recorded, a failed attempt."""
    import mujoco

    from eval.reports.show import replay
    from mjcf import library, scene

    out = tmp_path / "jittered"
    drawn = ["--friction-scale", "0.25", "--mass-jitter", "0.5", "--tool-point", "palm"]
    one = ["--objects", "duct_tape", "--poses", "1", "--reps", "2", "--methods", "denoun"]
    assert main(["run", *one, *drawn, "--out", str(out)]) == 0
    rows = pd.read_parquet(out / "trials.parquet")
    for row in rows.itertuples():
        replayed = replay(out, row.trial, fps=1)
        assert replayed.replayed == replayed.outcome == row.outcome, row.trial
    capsys.readouterr()
    assert main(["show", str(out), "--trial", "0", "--export", str(tmp_path / "cell")]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "cell" / "trial_0000_denoun.xml"))
    asset, body = library.resolve("duct_tape"), model.body(scene.OBJECT).id
    assert model.body_mass[body] == pytest.approx(asset.mass * rows["mass_scale"][0], rel=1e-5)
    parts = (model.geom_bodyid == body) & (model.geom_contype > 0)
    np.testing.assert_allclose(model.geom_friction[parts, 0], asset.friction * 0.25, rtol=1e-5)
