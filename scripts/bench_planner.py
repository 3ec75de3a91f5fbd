"""Planner latency per Kinect v2-sized view (512 x 424 depth, cropped), one core.

Prints median and p95 milliseconds of ``graspgen.plan`` per method on noisy rendered views of
every built-in object, lying and standing (the full 217,088-point cloud goes in; the planner
crops it), plus the machine. Run: ``python scripts/bench_planner.py [--repeats N]``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, before NumPy loads its BLAS
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import graspgen  # noqa: E402
from eval.results.manifest import machine  # noqa: E402
from eval.trial.noise import KinectV2Noise  # noqa: E402
from eval.trial.render import scene_camera  # noqa: E402
from mjcf import library, poses, scene  # noqa: E402


def rendered_views() -> tuple[dict[str, np.ndarray], tuple]:
    """Noisy full-frame clouds of every built-in in its two likeliest poses, and the crop box."""
    views = {}
    for name in library.BUILTINS:
        asset = library.resolve(name)
        built = scene.build_scene(asset)
        with scene_camera(built, asset) as camera:
            for pose in poses.stable_poses(asset, 2):
                data = built.home_data()
                built.place_object(data, pose, (0.64, 0.08), 0.5)
                views[f"{name}_{pose.index}"] = camera.view(
                    data, KinectV2Noise(), seed=pose.index
                ).points
    return views, built.cell.workspace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=200, help="timed plans per view")
    args = parser.parse_args()
    views, workspace = rendered_views()
    config = graspgen.GraspConfig(crop=workspace)
    results = {}
    for method in graspgen.METHODS:
        samples = []
        for points in views.values():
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
        "points_per_view": len(next(iter(views.values()))),
        "views": list(views),
        "repeats_per_view": args.repeats,
        "threads": 1,
        "machine": machine() | {"numpy": np.__version__},
        "results": results,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
