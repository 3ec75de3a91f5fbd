"""Planner latency per Kinect v2-sized view (512 x 424 depth, cropped), one core.

Prints median and p95 milliseconds of ``graspgen.plan`` per method on views of lying and
standing primitives, plus the machine. Run: ``python scripts/bench_planner.py [--repeats N]``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, before NumPy loads its BLAS

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import graspgen  # noqa: E402
from tests.graspgen.synthetic import lying, scene_points, standing  # noqa: E402

CROP = ((0.15, -0.3, -0.05), (0.75, 0.3, 0.5))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=200, help="timed plans per view")
    args = parser.parse_args()
    views = {
        "lying_cylinder": [lying("cylinder", (0.025, 0.1), (0.5, 0.05), 0.6)],
        "standing_cylinder": [standing("cylinder", (0.03, 0.1), (0.4, -0.1), 0.0)],
        "lying_box": [lying("box", (0.08, 0.03, 0.025), (0.45, 0.0), 1.0)],
        "standing_box": [standing("box", (0.04, 0.02, 0.1), (0.5, 0.1), 0.3)],
    }
    config = graspgen.GraspConfig(crop=CROP)
    results = {}
    for method in graspgen.METHODS:
        samples = []
        for shapes in views.values():
            points = scene_points(shapes, noise_seed=1).astype(np.float32)
            graspgen.plan(points, method, config)  # warm caches
            for _ in range(args.repeats):
                start = time.perf_counter()
                graspgen.plan(points, method, config)
                samples.append(time.perf_counter() - start)
        ms = np.array(samples) * 1e3
        results[method] = {
            "median_ms": float(np.median(ms)),
            "p95_ms": float(np.percentile(ms, 95)),
        }
    report = {
        "benchmark": "planner_latency",
        "points_per_view": len(points),
        "views": list(views),
        "repeats_per_view": args.repeats,
        "threads": 1,
        "machine": {
            "cpu": _cpu_name(),
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
        "results": results,
    }
    print(json.dumps(report, indent=2))


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


if __name__ == "__main__":
    main()
