"""Trial shards on a Ray cluster (optional extra ``distributed``).

The driver samples every trial, cuts each object's trials into shards, and sends each shard to
a Ray task that builds the object's scene on its node and runs render, plan, IK and physics
there. Every trial's row depends only on its own spec, so the gathered rows equal a
single-process run's. Each shard's rows are written atomically to ``OUT/shards/`` as they come
back; a re-run with the same folder only sends the shards that are missing.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from eval.config import RunConfig
from eval.errors import RunConfigError, WorkerDiedError
from eval.execution.batches import Simulation, shards
from eval.execution.journal import claim
from eval.progress import progress
from eval.results.files import SHARDS, trials_frame, write_atomic
from eval.trial.objects import prepare_objects
from eval.trial.prepare import prepare_trials
from eval.trial.protocol import ProtocolConfig
from eval.trial.sampling import TrialSpec
from eval.trial.time_limit import WatchdogTimer, count_timeouts
from graspgen.planners import failure_line

RAY_RETRIES = 3  # Ray's default for a task whose worker died: a node's OOM killer may spare it


def run_shard(config: RunConfig, trials: list[TrialSpec], protocol: ProtocolConfig) -> list[dict]:
    """Rows of one shard (all trials of one object), computed wherever it is called (its
    process ended by a watchdog if a planner stays stuck past the time limit)."""
    timer = WatchdogTimer(plan_timeout=config.plan_timeout)
    config = dataclasses.replace(config, objects=(trials[0].object,), ray=None)
    prepared = prepare_objects(config, timer, show_progress=False)
    done, pending = prepare_trials(prepared[trials[0].object], trials, config, protocol, timer)
    return done + Simulation.for_run(prepared, config, protocol, timer).run(pending)


def connect(address: str):
    """Ray, connected to the cluster at ``address`` ('local' starts one here); a no-op once
    connected.

    Raises:
        RunConfigError: Ray is not installed, or no cluster answers there.
    """
    try:
        import ray
    except ImportError as exc:
        raise RunConfigError("--ray needs Ray: pip install 'graspeval[distributed]'") from exc
    if not ray.is_initialized():
        try:
            ray.init(address=None if address == "local" else address, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise RunConfigError(
                f"--ray {address}: cannot reach a Ray cluster there ({failure_line(exc)}); "
                "'local' starts one on this machine"
            ) from None
    return ray


def run_on_ray(
    config: RunConfig, trials: list[TrialSpec], out: Path, protocol: ProtocolConfig
) -> list[dict]:
    """Runs the trials as Ray tasks, resuming from the shards already in ``out/shards``.

    Raises:
        WorkerDiedError: a shard's worker process died on each of Ray's retries.
        PlannerTimeoutError: a planner ran past its time limit on too many trials.
    """
    ray = connect(config.ray)
    cut = [shard for _, shard in shards(config.objects, trials)]
    folder = out / SHARDS
    claim(folder, config, "shards")
    task = ray.remote(max_retries=RAY_RETRIES)(run_shard)
    futures = {}
    for number, shard in enumerate(cut):
        if not (folder / f"{number:04d}.parquet").exists():
            futures[task.remote(config, shard, protocol)] = number
    timeouts: dict[str, int] = {}
    with progress(total=len(futures), desc="shards", unit="shard") as bar:
        remaining = list(futures)
        while remaining:
            ready, remaining = ray.wait(remaining, num_returns=1)
            try:
                rows = ray.get(ready[0])
            except ray.exceptions.WorkerCrashedError:
                raise _crashed(cut[futures[ready[0]]], futures[ready[0]], folder) from None
            frame = trials_frame(rows)
            path = folder / f"{futures[ready[0]]:04d}.parquet"
            write_atomic(path, lambda p, f=frame: f.to_parquet(p, index=False))
            bar.update()
            count_timeouts(rows, timeouts, config.plan_timeout)  # the shard kept, then the stop
    frames = [pd.read_parquet(folder / f"{n:04d}.parquet") for n in range(len(cut))]
    return pd.concat(frames, ignore_index=True).to_dict("records")


def _crashed(shard: list[TrialSpec], number: int, folder: Path) -> WorkerDiedError:
    """The error of a shard whose Ray worker process died, also on each of Ray's retries."""
    return WorkerDiedError(
        f"a Ray worker process died running shard {number} (object {shard[0].object}'s trials "
        f"{shard[0].trial}-{shard[-1].trial}), also on each of Ray's retries (a planner's "
        "segfault, a planner stuck past --plan-timeout where no signal reaches it, the node's "
        f"out-of-memory killer); the finished shards are kept in {folder}. "
        "Without --ray, a planner that kills its process loses only its own trials"
    )
