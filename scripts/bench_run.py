"""cpu backend benchmark: its physics steps/s against raw ``mujoco.rollout`` on the same trials,
and the time split of a whole run (render, plan, IK, physics).

Prints JSON with the machine. Run: ``python scripts/bench_run.py [--trials N] [--workers W]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np
from mujoco import rollout

from eval.backends import Batch
from eval.backends.cpu import CpuBackend
from eval.config import RunConfig
from eval.execution.dispatch import run_trials
from eval.results.manifest import machine
from eval.timer import Timer
from eval.trial.objects import prepare_objects
from eval.trial.prepare import prepare_trials
from eval.trial.protocol import ProtocolConfig
from eval.trial.sampling import sample_trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=24, help="trials of the physics comparison")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="threads for both")
    args = parser.parse_args()

    config = RunConfig(objects=("tube",), poses=2, reps=args.trials // 2, methods=("denoun",))
    timer = Timer()
    item = prepare_objects(config, timer)["tube"]
    trials = sample_trials({"tube": len(item.resting)}, 2, args.trials // 2, 0, item.built.cell)
    _, pending = prepare_trials(item, trials, config, ProtocolConfig(), timer)
    batch = Batch(
        models=[item.built.model] * len(pending),
        initial_states=np.array([p.state for p in pending]),
        controls=[p.controls for p in pending],
        checkpoints=np.array([p.checkpoints for p in pending]),
    )
    controls = batch.padded_controls()
    steps = controls.shape[0] * controls.shape[1]
    datas = [mujoco.MjData(batch.models[0]) for _ in range(args.workers)]
    rollout.rollout(batch.models[:2], datas, batch.initial_states[:2], controls[:2])  # warm up

    start = time.perf_counter()
    rollout.rollout(batch.models, datas, batch.initial_states, controls)
    raw = time.perf_counter() - start
    backend = CpuBackend(workers=args.workers)
    start = time.perf_counter()
    backend.run(batch)
    ours = time.perf_counter() - start

    whole = RunConfig(objects=("tube", "screwdriver"), poses=2, reps=3, workers=args.workers)
    start = time.perf_counter()
    run_rows, run_timer = run_trials(whole)
    elapsed = time.perf_counter() - start
    report = {
        "benchmark": "cpu_backend",
        "physics": {
            "trials": len(pending),
            "steps_per_trial": controls.shape[1],
            "raw_rollout_steps_per_s": round(steps / raw),
            "cpu_backend_steps_per_s": round(steps / ours),
            "ratio_backend_over_raw": round(raw / ours, 3),
        },
        "run": {
            "rows": len(run_rows),
            "seconds": round(elapsed, 2),
            "rows_per_s": round(len(run_rows) / elapsed, 2),
            "split_s": {k: round(v, 2) for k, v in run_timer.seconds.items()},
        },
        "machine": machine() | {"threads": args.workers, "mujoco": mujoco.__version__},
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
