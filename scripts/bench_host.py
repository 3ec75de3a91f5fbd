"""Host pipeline benchmark: the trials per second that rendering, planning and IK in worker
processes hand to a backend, with physics taken out.

The backend here takes each batch as it comes and answers at once (its sensors NaN, so every
row is a ``sim_error``): what is left is the run's host side as ``graspeval run --backend mjx``
drives it (worker processes, padded batches made in the main process), so its trials/s is the
ceiling that no physics backend can raise. Prints JSON: wall and ``host_wall`` seconds, trials/s,
the workers' core-seconds per stage, the main process's CPU seconds, and the machine.

With ``--points P`` (P > 1), P points of a sweep over h (0.2 m, then 5 cm more each) on the same
trials, as ``graspeval sweep --grid h=...`` plans them (their views rendered once for all).

Run: ``python scripts/bench_host.py [--reps N] [--workers W] [--chunk C] [--objects SET]
[--points P]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import queue
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from tqdm import tqdm

from eval.config import RunConfig
from eval.execution.local import run_in_processes
from eval.execution.points import prepare_points
from eval.execution.spawning import process_count
from eval.results.manifest import machine
from eval.trial.offscreen import renderer
from eval.trial.protocol import ProtocolConfig


class InstantBackend:
    """Takes batches from a queue as the mjx backend does and returns NaN sensors at once."""

    name = "instant"
    pads_objects = mesh_slots = True
    takes_queue = True

    def __init__(self, chunk: int) -> None:
        self.chunk = chunk
        self.trials = 0

    def run_queue(self, jobs: queue.Queue, done: Callable[[object, np.ndarray], None]) -> float:
        while (job := jobs.get()) is not None:
            key, batch = job
            model = batch.shared.model if batch.shared else batch.models[0]
            shape = (len(batch.controls), batch.checkpoints.shape[1], model.nsensordata)
            done(key, np.full(shape, np.nan))
            self.trials += len(batch.controls)
        return 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reps", type=int, default=4, help="repetitions of each object pose")
    parser.add_argument("--poses", type=int, default=3, help="resting poses of each object")
    parser.add_argument("--workers", type=int, default=0, help="processes (0: every core)")
    parser.add_argument("--points", type=int, default=1, help="points of a sweep over h")
    parser.add_argument("--chunk", type=int, default=4096, help="trials a batch")
    parser.add_argument(
        "--objects", default=None, help="an object set, as run takes it (default: the built-ins)"
    )
    args = parser.parse_args()

    objects = {} if args.objects is None else {"objects": (args.objects,)}
    config = RunConfig(
        poses=args.poses, reps=args.reps, workers=args.workers, backend="mjx", **objects
    )  # the workers make the trials as for the mjx backend (float32 controls)
    backend = InstantBackend(args.chunk)
    configs = [config]  # the run's own h, or the sweep's points
    if args.points > 1:
        configs = [dataclasses.replace(config, h=0.2 + 0.05 * n) for n in range(args.points)]
    points = prepare_points(configs, ProtocolConfig(), backend)
    processes = process_count(config, sum(len(point.trials) for point in points))
    start, cpu_start = time.perf_counter(), time.process_time()
    with tqdm(total=sum(point.expected for point in points), desc="trials", unit="trial") as bar:
        run_in_processes(points, bar, processes)
    wall = time.perf_counter() - start
    rows = [row for point in points for row in point.rows]
    expected = sum(point.expected for point in points)
    assert len(rows) == expected, (len(rows), expected)
    seconds = points[0].timer.seconds  # host_wall: every point's
    stages = {
        k: round(sum(p.timer.seconds[k] for p in points), 2) for k in ("render", "plan", "ik")
    }
    print(
        json.dumps(
            {
                "rows": len(rows),
                "simulated": backend.trials,
                "processes": processes,
                "wall_s": round(wall, 2),
                "points": len(points),
                "host_wall_s": round(seconds["host_wall"], 2),
                "rows_per_s": round(len(rows) / wall, 1),
                "core_s": stages,
                "main_process_cpu_s": round(time.process_time() - cpu_start, 2),
                "machine": machine() | {"gl_renderer": renderer()},
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
