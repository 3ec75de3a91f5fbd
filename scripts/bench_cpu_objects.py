"""Whether the cpu backend's cost per trial grows with the number of objects: a dataset run has
few trials an object, and a batch holds one object's trials.

Times ``--trials`` trials of ``--steps`` steps each (every object at rest on the table, the arm
at home, the gripper closing) on ``--threads`` threads, three ways:

- ``one_object``: all the trials of the first object, one batch;
- ``objects_queued``: one trial of each of ``--trials`` objects, one batch each, handed to the
  backend's queue together (what a run does);
- ``objects_one_by_one``: the same batches one after another (what the backend did before it
  cut batches into pieces: a batch of one trial keeps one thread busy).

Prints one JSON line with the seconds per trial of each and their ratios to ``one_object``.

    python scripts/bench_cpu_objects.py --trials 40 --threads 2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import queue
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40, help="trials (and objects) timed")
    parser.add_argument("--steps", type=int, default=2000, help="steps of each trial")
    parser.add_argument("--threads", type=int, default=0, help="cpu backend threads (0: all)")
    parser.add_argument("--objects", default="pybullet:all", help="the objects drawn from")
    args = parser.parse_args()

    from eval.backends import Batch, initial_state
    from eval.backends.cpu import CpuBackend
    from eval.config import RunConfig
    from eval.timer import Timer
    from eval.trial.objects import prepare_objects
    from mjcf.objectsets import expand

    names = tuple(expand([args.objects])[: args.trials])
    skipped: dict[str, str] = {}
    prepared = prepare_objects(RunConfig(objects=names), Timer(), skipped=skipped)

    def batch_of(item, trials: int) -> Batch:
        built = item.built
        data = built.home_data()
        built.place_object(data, item.resting[0], built.cell.table_centre[:2], 0.0)
        mujoco.mj_forward(built.model, data)
        closing = data.ctrl.copy()
        closing[built.model.actuator(built.gripper.actuator).id] = 1.0
        return Batch(
            models=[built.model] * trials,
            initial_states=np.tile(initial_state(built.model, data), (trials, 1)),
            controls=[np.tile(closing, (args.steps, 1))] * trials,
            checkpoints=np.full((trials, 1), args.steps - 1),
        )

    backend = CpuBackend(workers=args.threads)
    items = list(prepared.values())
    singles = [batch_of(item, 1) for item in items]

    def timed(work) -> float:
        began = time.perf_counter()
        work()
        return (time.perf_counter() - began) / len(items)

    def queued() -> None:
        jobs: queue.Queue = queue.Queue()
        for number, batch in enumerate(singles):
            jobs.put((number, batch))
        jobs.put(None)
        backend.run_queue(jobs, lambda key, sensors: None)

    one_object = timed(lambda: backend.run(batch_of(items[0], len(items))))
    together = timed(queued)
    one_by_one = timed(lambda: [backend.run(batch) for batch in singles])
    print(
        json.dumps(
            {
                "trials": len(items),
                "steps": args.steps,
                "threads": backend.workers,
                "s_per_trial": {
                    "one_object": round(one_object, 4),
                    "objects_queued": round(together, 4),
                    "objects_one_by_one": round(one_by_one, 4),
                },
                "vs_one_object": {
                    "objects_queued": round(together / one_object, 3),
                    "objects_one_by_one": round(one_by_one / one_object, 3),
                },
                "left_out": len(skipped),
                "machine": f"{platform.node()}, {os.cpu_count()} cores",
            }
        )
    )


if __name__ == "__main__":
    main()
