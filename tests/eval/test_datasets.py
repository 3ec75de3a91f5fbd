"""Runs over datasets: a folder of real meshes with a broken file and a text file beside them,
and a seeded sample of the pybullet wheel's objects; the objects that cannot be built are left
out with their reasons and the run goes on."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
import trimesh

from eval.cli import main
from mjcf.objectsets import MODEL_SUFFIXES, expand


def test_a_folder_of_real_meshes_runs_every_buildable_object(shared_objects, tmp_path, capsys):
    folder = tmp_path / "dataset"
    shutil.copytree(shared_objects, folder)
    (folder / "broken.obj").write_text("v 0 0 0\nf 1 1 1\nnot a mesh\n")  # no triangle
    (folder / "notes.txt").write_text("a file a dataset carries: not an object")
    # 30 x 20 x 16 cm at the run's scale: wider than the EZGripper's 14.25 cm every way
    trimesh.creation.box([20, 40 / 3, 32 / 3]).export(folder / "crate.obj")
    out = tmp_path / "run"
    # The random objects are in mesh units of 1.5 cm (their URDFs' scale); the mug is not.
    run = ["run", "--objects", str(folder), "--scale", "0.015", "--poses", "1", "--reps", "1"]
    assert main([*run, "--methods", "denoun", "--workers", "2", "--out", str(out)]) == 0
    skipped = json.loads((out / "manifest.json").read_text())["skipped_objects"]
    assert skipped[str(folder / "broken.obj")] == "degenerate mesh (0 usable triangles)"
    assert "m across" in skipped[str(folder / "mug.obj")]  # 1.8 mm at this scale
    assert skipped[str(folder / "crate.obj")] == (
        "too big for the ezgripper gripper: 16.0 cm across where narrowest, and it opens 14.25 cm"
    )
    ran = set(pd.read_parquet(out / "trials.parquet")["object"])
    models = {str(p) for p in folder.iterdir() if p.suffix in MODEL_SUFFIXES}
    assert ran | set(skipped) == models and not ran & set(skipped)
    assert len(ran) >= 30  # every other object of the 32
    assert f"left out {folder / 'broken.obj'}: degenerate mesh" in capsys.readouterr().err
    summary = (out / "summary.md").read_text()
    assert "## Objects left out" in summary and "| " + str(folder / "mug.obj") in summary


def test_a_pybullet_sample_runs_on_the_objects_its_seed_draws(tmp_path):
    pytest.importorskip("pybullet_data")
    out = tmp_path / "run"
    flags = ["--objects", "pybullet:20", "--poses", "1", "--reps", "1", "--seed", "5"]
    assert main(["run", *flags, "--methods", "denoun", "--out", str(out)]) == 0
    ran = sorted(set(pd.read_parquet(out / "trials.parquet")["object"]))
    assert ran == expand(["pybullet:20"], seed=5) and len(ran) == 20
    recorded = json.loads((out / "manifest.json").read_text())["config"]["objects"]
    assert recorded == ran  # the manifest names the objects: a rerun from it needs no seed


def _mark_and_wait(item: str) -> str:
    """A slow build that leaves a file behind for each object it starts."""
    import time
    from pathlib import Path

    Path(item).write_text("started")
    time.sleep(0.3)
    return item


def test_workers_stopped_early_leave_the_objects_not_yet_started_unbuilt(tmp_path):
    from eval.execution.object_workers import in_workers

    items = [str(tmp_path / f"object_{i}") for i in range(40)]
    done = in_workers(_mark_and_wait, items, processes=2, died=pytest.fail)
    first, _ = next(done)
    done.close()  # the consumer stops, as on Ctrl-C
    started = [item for item in items if (tmp_path / item).exists()]
    assert first in started and len(started) < len(items) / 2


def _dies_building(item: str) -> str:
    """A build whose process is killed on ``*_dies`` (every time) and ``*_once`` (the first)."""
    import os
    import signal
    from pathlib import Path

    first = not Path(item).exists()
    Path(item).touch()
    if item.endswith("_dies") or (item.endswith("_once") and first):
        os.kill(os.getpid(), signal.SIGKILL)
    return item.upper()


def test_an_object_whose_worker_dies_is_built_alone_and_the_others_in_a_new_pool(tmp_path):
    from eval.execution.object_workers import in_workers

    names = ["a", "b_once", "c", "d_dies", "e", "f", "g"]
    items = [str(tmp_path / name) for name in names]
    built = dict(in_workers(_dies_building, items, 2, lambda item, cause: f"died: {cause}"))
    assert built == {
        item: "died: SIGKILL" if item.endswith("_dies") else item.upper() for item in items
    }


def test_an_object_named_twice_is_refused_however_its_path_is_written(tmp_path, monkeypatch):
    from eval.config import RunConfig
    from mjcf.errors import ObjectError

    (tmp_path / "meshes").mkdir()
    trimesh.creation.box([0.06, 0.03, 0.02]).export(tmp_path / "meshes" / "block.stl")
    monkeypatch.chdir(tmp_path)
    block = tmp_path / "meshes" / "block.stl"
    written_twice = [
        ("tube", "tube"),
        ("meshes", "./meshes/block.stl"),
        ("meshes/block.stl", block),
    ]
    for objects in written_twice:
        with pytest.raises(ObjectError, match=r"is named twice .* name each object once"):
            RunConfig(objects=tuple(map(str, objects)))
    twins = RunConfig(objects=("meshes/block.stl#mass=0.1", "meshes/block.stl#mass=0.2"))
    assert len(twins.objects) == 2  # one mesh at two masses: two objects
