"""Ray shards on a local two-worker cluster give the single-process rows, and resume."""

from __future__ import annotations

import json

import pandas as pd
import pandas.testing
import pytest

from eval.cli import main

ray = pytest.importorskip("ray")
RUN = [
    "run", "--objects", "tube,duct_tape", "--poses", "1", "--reps", "2", "--seed", "5",
    "--methods", "denoun,suzuki,examples.antipodal:plan",
]  # fmt: skip


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_shards_match_the_single_process_rows_and_resume(cluster, tmp_path):
    single, sharded = tmp_path / "single", tmp_path / "ray"
    assert main([*RUN, "--out", str(single)]) == 0
    assert main([*RUN, "--ray", "local", "--out", str(sharded)]) == 0
    expected = pd.read_parquet(single / "trials.parquet")
    pandas.testing.assert_frame_equal(expected, pd.read_parquet(sharded / "trials.parquet"))
    shards = sorted((sharded / "shards").glob("*.parquet"))
    assert len(shards) == 2  # 2 trials of each object: one shard each
    kept = shards[0].stat().st_mtime_ns
    for died in (shards[1], sharded / "manifest.json", sharded / "trials.parquet"):
        died.unlink()  # as if the run had died before this shard came back
    assert main([*RUN, "--ray", "local", "--out", str(sharded)]) == 0
    assert shards[0].stat().st_mtime_ns == kept  # the finished shard was not run again
    pandas.testing.assert_frame_equal(expected, pd.read_parquet(sharded / "trials.parquet"))


def test_shards_of_another_config_are_not_resumed(cluster, tmp_path):
    out = tmp_path / "ray"
    (out / "shards").mkdir(parents=True)
    (out / "shards" / "config.json").write_text('{"seed": 1}')
    assert main([*RUN, "--ray", "local", "--out", str(out)]) == 2


def _ray_error(out, capsys, *methods: str) -> str:
    """The one error line of a Ray run of two tube trials by ``methods`` (flags)."""
    run = ["run", "--objects", "tube", "--poses", "1", "--reps", "2", "--seed", "5"]
    assert main([*run, *methods, "--ray", "local", "--out", str(out)]) == 2
    (error,) = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    return error


DIED = (
    "graspeval run: error: a Ray worker process died running shard 0 (object tube's trials 0-1), "
    "also on each of Ray's retries"
)


@pytest.mark.parametrize(
    ("methods", "message"),
    [
        (["--methods", "denoun,tests.eval.plugins:always_segfaults"], DIED),
        # stuck where no signal reaches it: the watchdog ends the Ray worker, or it hung for ever
        (
            ["--methods", "tests.eval.plugins:always_hangs_deaf", "--plan-timeout", "0.2"],
            f"{DIED} (a planner's segfault, a planner stuck past --plan-timeout",
        ),
    ],
)
def test_a_shard_whose_worker_dies_on_every_retry_is_a_one_line_error(
    cluster, tmp_path, capsys, monkeypatch, methods, message
):
    from eval.execution import cluster as sharding

    monkeypatch.setattr(sharding, "RAY_RETRIES", 1)  # each try starts a Ray worker (~10 s)
    assert _ray_error(tmp_path / "ray", capsys, *methods).startswith(message)


def test_a_planner_past_its_limit_on_too_many_trials_stops_a_ray_run_in_one_line(
    cluster, tmp_path, capsys, monkeypatch
):
    from eval.trial import time_limit

    monkeypatch.setattr(time_limit, "TIMEOUTS_BEFORE_STOP", 2)  # counted here, as shards return
    methods = ["--methods", "tests.eval.plugins:always_hangs", "--plan-timeout", "0.2"]
    assert _ray_error(tmp_path / "ray", capsys, *methods).startswith(
        "graspeval run: error: planner tests.eval.plugins:always_hangs took longer than 0.2 s on "
        "2 trials"
    )
    assert len(pd.read_parquet(tmp_path / "ray" / "shards" / "0000.parquet")) == 2  # kept


def test_a_sweep_on_ray_runs_each_point_in_its_own_shards(cluster, tmp_path, monkeypatch):
    """Its points once shared one shard folder, so the second was refused as another run's."""
    monkeypatch.chdir(tmp_path)  # where a shared default folder would appear
    sweep = ["sweep", "--objects", "tube", "--poses", "1", "--reps", "1", "--methods", "denoun"]
    grid = ["--grid", "h=0.15,0.2"]
    assert main([*sweep, *grid, "--out", "local"]) == 0
    assert main([*sweep, *grid, "--ray", "local", "--out", "ray"]) == 0
    pandas.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "local" / "trials.parquet"),
        pd.read_parquet(tmp_path / "ray" / "trials.parquet"),
    )
    assert sorted(p.name for p in (tmp_path / "ray").iterdir()) == [
        "manifest.json", "points", "summary.md", "sweep.json", "trials.parquet"
    ]  # fmt: skip
    # one point after another on the cluster: no backend here, each point's own wall
    manifest = json.loads((tmp_path / "ray" / "manifest.json").read_text())
    assert "backend" not in manifest and "backend" in json.loads(
        (tmp_path / "local" / "manifest.json").read_text()
    )
    assert all(entry["seconds"]["ray"] > 0 for entry in manifest["points"])
    assert sorted(p.name for p in (tmp_path / "ray" / "points").iterdir()) == [
        "0000.parquet", "0001.parquet"
    ]  # fmt: skip
    assert sorted(p.name for p in tmp_path.iterdir()) == ["local", "ray"]


@pytest.mark.parametrize("address", ["garbage", "auto"])
def test_a_cluster_that_cannot_be_reached_is_a_one_line_error(tmp_path, capsys, address):
    if ray.is_initialized():  # another test's cluster would be used, not the address
        ray.shutdown()
    assert main([*RUN, "--ray", address, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--ray {address}: cannot reach a Ray cluster there" in err[0]
