"""Sweeps: a real SIGKILL mid-way and a re-run give exactly the rows of an uninterrupted run."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from collections import defaultdict

import numpy as np
import pandas as pd
import pandas.testing
import pytest

from eval.backends import Batch
from eval.backends.cpu import CpuBackend
from eval.cli import main
from eval.config import RunConfig
from eval.errors import ConfigValueError
from eval.execution import dispatch, spawning
from eval.studies.grid import parse_grid, point_file, points, unwritten

SWEEP = ["sweep", "--objects", "tube", "--poses", "1", "--reps", "2", "--grid", "h=0.2,0.25,0.3"]


def _sorted(path) -> pd.DataFrame:
    frame = pd.read_parquet(path)
    return frame.sort_values(["point", "trial", "method"]).reset_index(drop=True)


def test_killed_sweep_resumes_to_the_uninterrupted_rows(tmp_path):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main([*SWEEP, "--out", str(whole)]) == 0
    process = subprocess.Popen(
        [shutil.which("graspeval"), *SWEEP, "--out", str(killed)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 300
    while not (killed / "points" / "0000.parquet").exists():
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (killed / "trials.parquet").exists()  # it died before the end
    before = sorted(int(p.stem) for p in (killed / "points").glob("*.parquet"))
    assert main([*SWEEP, "--out", str(killed)]) == 0
    manifest = json.loads((killed / "manifest.json").read_text())
    assert manifest["points_written_before"] == before  # this invocation ran the rest
    assert [entry["point"] for entry in manifest["points"]] == sorted({0, 1, 2} - set(before))
    pandas.testing.assert_frame_equal(
        _sorted(whole / "trials.parquet"), _sorted(killed / "trials.parquet")
    )
    frame = _sorted(killed / "trials.parquet")
    assert sorted(frame["h"].unique()) == [0.2, 0.25, 0.3]
    assert len(frame) == 3 * 2 * 2  # points x reps x methods
    # common random numbers: every point runs the same placements
    placements = frame.groupby("point")[["x", "y", "yaw"]].apply(
        lambda f: tuple(map(tuple, f.values))
    )
    assert placements.nunique() == 1


class _OnePool(CpuBackend):
    """The cpu backend taking its batches from a queue on padded structures, as MJX does; it
    notes each ``run_queue`` call, the points of its batches and the objects of the trials of
    each model structure."""

    pads_objects = takes_queue = True

    def __init__(self) -> None:
        super().__init__(workers=1)
        self.calls, self.points, self.structures = 0, set(), defaultdict(set)

    def run_queue(self, jobs, done) -> float:
        self.calls += 1
        while (job := jobs.get()) is not None:
            (point, group), batch = job
            self.points.add(point)
            self.structures[id(batch.shared.model)] |= {p.trial.object for p in group}
            done((point, group), self._each_model(batch))
        return 0.0

    def _each_model(self, batch: Batch) -> np.ndarray:
        """C MuJoCo's rollout takes one object's models at a time."""
        out = np.empty((len(batch.models), batch.checkpoints.shape[1], batch.models[0].nsensordata))
        for model in {id(m): m for m in batch.models}.values():
            rows = [i for i, m in enumerate(batch.models) if m is model]
            controls = [batch.controls[i] for i in rows]
            part = Batch(
                [model] * len(rows), batch.initial_states[rows], controls, batch.checkpoints[rows]
            )
            out[rows] = self.run(part)
        return out


def test_objects_are_padded_in_structures_of_at_most_the_size_asked(tmp_path, monkeypatch):
    objects = ["--objects", "tube,gloves,screwdriver", "--methods", "denoun"]
    run = ["run", *objects, "--poses", "1", "--reps", "3"]  # 9 trials: two workers
    alone, grouped = tmp_path / "alone", tmp_path / "grouped"
    assert main([*run, "--workers", "1", "--out", str(alone)]) == 0
    backend = _OnePool()
    monkeypatch.setattr(dispatch, "make_backend", lambda config: backend)
    flags = ["--mjx-objects-per-structure", "2", "--workers", "2", "--out", str(grouped)]
    assert main([*run, *flags]) == 0
    assert sorted(map(sorted, backend.structures.values())) == [
        ["gloves", "tube"], ["screwdriver"]
    ]  # fmt: skip
    manifest = json.loads((grouped / "manifest.json").read_text())
    assert manifest["backend"]["objects_per_structure"] == [2, 1]
    assert (
        "objects_per_structure" not in json.loads((alone / "manifest.json").read_text())["backend"]
    )
    pandas.testing.assert_frame_equal(
        pd.read_parquet(alone / "trials.parquet"), pd.read_parquet(grouped / "trials.parquet")
    )


def test_a_sweep_simulates_all_its_points_in_one_queue_of_one_structure(tmp_path, monkeypatch):
    alone, together, last = tmp_path / "alone", tmp_path / "together", tmp_path / "last"
    sweep = [*SWEEP, "--reps", "5"]  # 15 trials: shards for two workers
    assert main([*sweep, "--out", str(alone), "--workers", "1"]) == 0  # planned here
    # the last point as a run of its own: views drawn and analysed for it alone
    run = ["run", "--objects", "tube", "--poses", "1", "--reps", "5", "--h", "0.3"]
    assert main([*run, "--workers", "1", "--out", str(last)]) == 0
    own = _sorted(alone / "trials.parquet").query("point == 2").drop(columns=["point", "h"])
    pandas.testing.assert_frame_equal(
        own.reset_index(drop=True),
        pd.read_parquet(last / "trials.parquet").sort_values(["trial", "method"])
        .reset_index(drop=True),
    )  # fmt: skip
    backend = _OnePool()
    monkeypatch.setattr(dispatch, "make_backend", lambda config: backend)
    assert main([*sweep, "--out", str(together), "--workers", "2"]) == 0
    assert backend.calls == 1 and backend.points == {0, 1, 2} and len(backend.structures) == 1
    pandas.testing.assert_frame_equal(
        _sorted(alone / "trials.parquet"), _sorted(together / "trials.parquet")
    )
    assert sorted(p.name for p in (together / "points").iterdir()) == [
        f"000{n}.parquet" for n in range(3)
    ]
    manifest = json.loads((together / "manifest.json").read_text())
    assert [entry["values"] for entry in manifest["points"]] == [
        {"h": 0.2}, {"h": 0.25}, {"h": 0.3}
    ]  # fmt: skip
    assert manifest["points_written_before"] == [] and manifest["grid"] == {"h": [0.2, 0.25, 0.3]}
    assert manifest["backend"] == backend.record() | {"objects_per_structure": [1]}
    assert "physics done" in manifest["milestones"]
    # the pool's wall is every point's: all three simulated in its one run_queue call
    assert len({entry["seconds"]["physics"] for entry in manifest["points"]}) == 1
    # the points differ in h alone: each view rendered once, for point 0, and planned for all
    # (in workers as here or in this process; their rows are the last point's run alone)
    for planned in (manifest, json.loads((alone / "manifest.json").read_text())):
        assert [entry["seconds"].get("render", 0) > 0 for entry in planned["points"]] == [
            True, False, False
        ]  # fmt: skip
        assert all(entry["seconds"]["plan"] > 0 for entry in planned["points"])


def test_a_different_grid_for_the_same_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    small = ["sweep", "--objects", "tube", "--poses", "1", "--reps", "1", "--methods", "denoun"]
    assert main([*small, "--grid", "h=0.25", "--out", str(out)]) == 0
    assert main([*small, "--grid", "h=0.3", "--out", str(out)]) == 2
    assert f"{out} holds another sweep (its grid h=0.25, not h=0.3); use a new --out" in (
        capsys.readouterr().err
    )
    assert main([*small, "--grid", "h=0.25", "--seed", "4", "--out", str(out)]) == 2
    assert "(its run fields differ in seed)" in capsys.readouterr().err


def test_a_sweep_refused_before_any_row_leaves_its_folder_free(tmp_path, capsys):
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\n")  # a vertex, no triangle: no object to build
    small = ["sweep", "--poses", "1", "--reps", "1", "--methods", "denoun", "--grid", "h=0.25"]
    fresh, given = tmp_path / "new" / "sweep", tmp_path / "given"
    given.mkdir()
    for out in (fresh, given):
        assert main([*small, "--objects", str(broken), "--out", str(out)]) == 2
        assert "no object of the run could be built" in capsys.readouterr().err
    assert not (tmp_path / "new").exists() and list(given.iterdir()) == []
    assert main([*small, "--objects", "tube", "--out", str(given)]) == 0  # not "another sweep"


def test_a_run_and_a_sweep_do_not_write_into_each_others_folders(tmp_path, capsys):
    small = ["--objects", "tube", "--poses", "1", "--reps", "1", "--methods", "denoun"]
    run, sweep = tmp_path / "run", tmp_path / "sweep"
    assert main(["run", *small, "--out", str(run)]) == 0
    rows = (run / "trials.parquet").read_bytes()
    capsys.readouterr()
    assert main(["sweep", *small, "--grid", "h=0.25", "--out", str(run)]) == 2
    assert "holds a run (manifest.json), not a sweep" in capsys.readouterr().err
    assert (run / "trials.parquet").read_bytes() == rows and not (run / "sweep.json").exists()
    assert main(["sweep", *small, "--grid", "h=0.25", "--out", str(sweep)]) == 0
    capsys.readouterr()
    assert main(["run", *small, "--overwrite", "--out", str(sweep)]) == 2  # its points would stay
    assert "holds a sweep (sweep.json)" in capsys.readouterr().err
    assert (sweep / "points" / "0000.parquet").exists()


def test_a_grid_of_objects_keeps_each_entrys_own_values_whole():
    grid = parse_grid(["objects=tube#scale=1.5,mass=0.3,duct_tape", "hold_force=,0.5"])
    assert grid == {
        "objects": [("tube#scale=1.5,mass=0.3",), ("duct_tape",)],
        "hold_force": [None, 0.5],  # an empty value is none, as on the command line
    }


def test_a_grid_value_of_several_is_written_with_semicolons_between_values():
    grid = parse_grid(["camera_jitter=0,0;4,3", "objects=tube#scale=1.5,mass=0.3;tube,gloves"])
    assert grid == {
        "camera_jitter": [(0.0, 0.0), (4.0, 3.0)],
        "objects": [("tube#scale=1.5,mass=0.3",), ("tube", "gloves")],
    }
    with pytest.raises(ConfigValueError, match=r"got 1 in '4'; a value of several .* ';'"):
        parse_grid(["camera_jitter=4,3"])  # read as two values of one number each


@pytest.mark.parametrize(
    ("grid", "message"),
    [
        ("h", "NAME=V1"),
        ("colour=red", "not a sweepable run field; one of objects, scale,"),
        ("fricton=0.5,1", "not a sweepable run field (did you mean 'friction'?)"),
        ("h=abc", "must be a number"),
        ("workers=1,2", "not a sweepable"),
        ("h=0.2,0.3,0.2", "h: a value given twice"),
        ("axis_rule=literal,literal", "axis_rule: a value given twice"),
    ],
)
def test_bad_grid_is_refused_in_one_line(tmp_path, capsys, grid, message):
    assert main(["sweep", "--grid", grid, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_report_renders_from_a_small_two_field_sweep(tmp_path):
    out = tmp_path / "s"
    args = ["sweep", "--objects", "tube", "--poses", "1", "--reps", "1", "--out", str(out)]
    assert main([*args, "--grid", "h=0.2,0.3", "--grid", "crop_z_max=0.3,0.5"]) == 0
    summary = (out / "summary.md").read_text()  # the points' table and their spread
    assert "| h | crop_z_max | method |" in summary and "## Spread over the sweep" in summary
    spread = summary.split("## Spread over the sweep")[1]
    assert all(f"| {method} | " in spread for method in ("denoun", "suzuki"))
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "| h | crop_z_max | method |" in text and "Overall" not in text
    # each point's own summary, its n that of one point (1 trial), never the points pooled
    for point, label in enumerate(["h=0.2, crop_z_max=0.3", "h=0.2, crop_z_max=0.5",
                                   "h=0.3, crop_z_max=0.3", "h=0.3, crop_z_max=0.5"]):  # fmt: skip
        assert f"### Point {point}: {label}" in text
    assert text.count("| denoun | ours | 1 |") == 4 and "| denoun | ours | 4 |" not in text
    for name in ("failure_vs_h", "failure_vs_crop_z_max", "heatmap_denoun", "heatmap_suzuki"):
        assert (out / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert (out / f"{name}.svg").read_text().lstrip().startswith("<?xml")
    page = (out / "report.html").read_text()
    assert (
        page.count("data:image/png;base64,") == 4
        and "<table>" in page
        and 'src="heatmap' not in page
    )


def test_a_grid_point_out_of_range_is_refused_before_the_sweep_starts(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["sweep", "--objects", "tube", "--poses", "1", "--reps", "1", "--out", str(out)]
    assert main([*args, "--grid", "h=0.05,0.3"]) == 2  # 0.05 m is inside the fingers
    assert "pregrasp_distance (0.05) must be at least finger_length" in capsys.readouterr().err
    assert not (out / "sweep.json").exists()  # the corrected grid may use the same folder


def test_show_replays_a_sweeps_trial_under_its_points_config(tmp_path, capsys):
    """Replayed under the other point's tool point, the screwdriver's trial (1) ends the other
    way round: a success where it failed, a failed attempt where it succeeded."""
    from eval.reports.show import replay
    from eval.studies.sweep import sweep_points

    out = tmp_path / "s"
    one = ["--objects", "tube,screwdriver", "--poses", "1", "--reps", "1", "--methods", "denoun"]
    grid = ["--grid", "tool_point=eg_manipulator,palm", "--hold-force", "1"]
    assert main(["sweep", *one, *grid, "--out", str(out)]) == 0
    assert [config.tool_point for config in sweep_points(out)] == ["eg_manipulator", "palm"]
    rows = pd.read_parquet(out / "trials.parquet")
    for row in rows[rows["trial"] == 1].itertuples():
        replayed = replay(out, row.trial, fps=1, point=row.point)
        assert replayed.replayed == row.outcome, (row.point, row.trial)
        assert replayed.label.endswith(f"trial 1 of point {row.point}")
    capsys.readouterr()
    assert main(["show", str(out), "--trial", "0"]) == 2
    assert "holds a sweep; name a point with --point 0 to 1" in capsys.readouterr().err
    assert main(["show", str(out), "--trial", "0", "--point", "2"]) == 2
    assert "it has no point 2" in capsys.readouterr().err
    assert main(["show", str(out), "--trial", "0", "--point", "1", "--method", "suzuki"]) == 2
    assert (
        f"{out} point 1: no rows of method 'suzuki'; its methods: denoun" in capsys.readouterr().err
    )
    assert main(["show", str(out), "--trial", "0", "--point", "1", "--export", str(tmp_path)]) == 0
    assert (tmp_path / "point_0001_trial_0000_denoun.xml").stat().st_size > 0


@pytest.mark.parametrize("index", ['{"grid": {"h": [0.2]}}', '{"config": {}, "grid": [1]}'])
def test_show_refuses_a_damaged_sweep_index_in_one_line(tmp_path, capsys, index):
    (tmp_path / "sweep.json").write_text(index)
    assert main(["show", str(tmp_path), "--trial", "0", "--point", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep.json: not what graspeval sweep writes" in err[0]


def test_the_points_yet_to_run_are_those_without_rows_written(tmp_path):
    configs = points(RunConfig(objects=("tube",)), {"h": [0.2, 0.25, 0.3, 0.35]})
    (tmp_path / "points").mkdir()
    for number in (0, 2):
        point_file(tmp_path, number).write_bytes(b"")
    (tmp_path / "points" / "0001").mkdir()  # a point's journal: it has not finished
    assert unwritten(configs, tmp_path) == [1, 3]


def test_a_sweep_plans_in_the_workers_it_spawned_before_its_imports(tmp_path, monkeypatch):
    # the sweep's points run in workers spawned as the command began (before the 2.5 s of
    # importing eval.studies.sweep), the run taking those rather than spawning its own
    ahead, taken = [], []
    spawn = spawning.start_workers

    def spawned_ahead(configs, protocol=None):
        ahead.append(spawn(configs, protocol))
        return ahead[-1]

    def spawned_for_the_run(configs, protocol=None):
        taken.append(spawn(configs, protocol))
        return taken[-1]

    def make_backend(config):  # the sweep ends here, its workers with it
        raise RuntimeError("no backend here")

    monkeypatch.setattr(spawning, "start_workers", spawned_ahead)
    monkeypatch.setattr(dispatch, "start_workers", spawned_for_the_run)
    monkeypatch.setattr(dispatch, "make_backend", make_backend)
    with pytest.raises(RuntimeError, match="no backend here"):
        main([*SWEEP, "--reps", "6", "--workers", "2", "--out", str(tmp_path / "s")])
    assert len(ahead) == 1 and ahead[0] is not None and taken == ahead
