"""How long a run takes to prepare a dataset's objects, cold and warm: the objects built in worker
processes (CoACD, resting poses, shape features; ``eval.execution.object_workers``), then each
object's scene compiled in the main process, as ``graspeval run`` does before its first trial.

Prints one JSON line: the wall seconds of each phase, the CPU seconds the whole machine was busy
while the workers ran (``/proc/stat``: CoACD runs in children of a fork server, whose times no
parent of ours collects, so run it alone; on a busy machine the figure includes the other work),
the objects built and those left out with their reasons counted. Run it twice for the warm
figure; ``--cache`` points both runs at a fresh cache for the cold one.

    python scripts/bench_objects.py --objects pybullet:all --workers 2 --cache /tmp/cold
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def machine_busy_seconds() -> float:
    """CPU seconds all cores have spent busy since boot (``/proc/stat``; Linux)."""
    fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    user, nice, system, _idle, _iowait, irq, softirq = (int(v) for v in fields[:7])
    return (user + nice + system + irq + softirq) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="pybullet:all", help="an object set, as run takes")
    parser.add_argument("--workers", type=int, default=0, help="worker processes (0: every core)")
    parser.add_argument("--cache", help="the cache folder ($GRASPEVAL_CACHE) for this run")
    args = parser.parse_args()
    if args.cache:
        os.environ["GRASPEVAL_CACHE"] = args.cache

    from eval.config import RunConfig
    from eval.execution.object_workers import build_in_workers
    from eval.timer import Timer
    from eval.trial.objects import prepare_objects
    from mjcf.objectsets import expand

    config = RunConfig(objects=tuple(expand([args.objects])), workers=args.workers)
    began, busy = time.perf_counter(), machine_busy_seconds()
    parts, skipped = build_in_workers(config)
    built, busy = time.perf_counter(), machine_busy_seconds() - busy
    prepared = prepare_objects(config, Timer(), skipped=skipped, parts=parts)
    compiled = time.perf_counter()
    reasons = Counter(reason.split("(")[0].split(";")[0].strip() for reason in skipped.values())
    print(
        json.dumps(
            {
                "objects": len(config.objects),
                "prepared": len(prepared),
                "skipped": len(skipped),
                "skip_reasons": dict(reasons.most_common()),
                "workers_wall_s": round(built - began, 1),
                "machine_busy_cpu_s": round(busy, 1),
                "scenes_wall_s": round(compiled - built, 1),
                "total_wall_s": round(compiled - began, 1),
                "machine": f"{platform.node()}, {os.cpu_count()} cores",
            }
        )
    )


if __name__ == "__main__":
    main()
