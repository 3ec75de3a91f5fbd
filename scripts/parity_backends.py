"""Full-protocol parity: the same trials through the cpu backend (C MuJoCo, the reference) and the
mjx backend, row by row. Prints JSON: how many outcome classes agree, which differ, and how far
the object ends up from the reference at each checkpoint, with the machine.

Run: ``python scripts/parity_backends.py [--impl warp|jax] [--objects tube,duct_tape] [--reps 1]``
(on a CPU, MJX steps a batch in tens of milliseconds: keep it to a handful of trials there).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from eval.config import RunConfig
from eval.execution.dispatch import run_trials
from eval.results.manifest import machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--impl", default="warp", help="mjx implementation: warp or jax")
    parser.add_argument("--objects", default="tube,duct_tape", help="objects (comma-separated)")
    parser.add_argument("--poses", type=int, default=2, help="resting poses per object")
    parser.add_argument("--reps", type=int, default=1, help="repetitions per pose")
    parser.add_argument("--seed", type=int, default=0, help="seed of the trials")
    parser.add_argument(
        "--graph-mode", default="auto", help="mjx graph mode (native: MuJoCo Warp without JAX)"
    )
    args = parser.parse_args()
    config = RunConfig(
        objects=tuple(args.objects.split(",")), poses=args.poses, reps=args.reps, seed=args.seed
    )
    results, seconds = {}, {}
    for backend in ("cpu", "mjx"):
        start = time.perf_counter()
        rows, timer = run_trials(
            dataclasses.replace(
                config, backend=backend, mjx_impl=args.impl, mjx_graph_mode=args.graph_mode
            )
        )
        seconds[backend] = round(time.perf_counter() - start, 1)
        results[backend] = (rows, timer.backend)
    reference, ours = results["cpu"][0], results["mjx"][0]
    differ = [
        {k: a[k] for k in ("trial", "object", "pose", "method")}
        | {"cpu": a["outcome"], "mjx": b["outcome"]}
        for a, b in zip(reference, ours, strict=True)
        if a["outcome"] != b["outcome"]
    ]
    heights = [
        abs(a["object_z_moved"] - b["object_z_moved"])
        for a, b in zip(reference, ours, strict=True)
        if "object_z_moved" in a and "object_z_moved" in b
    ]
    report = {
        "rows": len(reference),
        "same_outcome": len(reference) - len(differ),
        "differ": differ,
        "object_z_at_moved_abs_diff_m": {
            "median": float(np.median(heights)) if heights else None,
            "max": float(np.max(heights)) if heights else None,
        },
        "seconds": seconds,
        "mjx": results["mjx"][1],
        "machine": machine(),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
