"""Noise benchmark: the Kinect v2 model's milliseconds a view, alone and with every core busy.

Each worker of a run draws its trials' view noise, the largest part of a GPU host's work, so
what counts is its time with all the workers at it. The five built-ins' views are rendered
once; then, for each count P of ``--processes``, P processes apply the noise to them at once,
``--views`` times each, after one untimed view. Prints JSON: for each P, the median and
quartiles (ms) of a view's noise over all the processes' views and the views a second of all
of them together; and the machine.

Run: ``python scripts/bench_noise.py [--processes 1,15] [--views 40]``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from eval.results.manifest import machine
from eval.threads import one_thread_each
from eval.trial.noise import KinectV2Noise
from eval.trial.render import scene_camera
from graspgen.cloud import Intrinsics
from mjcf import library, poses, scene


def _render_views(path: Path) -> Intrinsics:
    """The built-ins' depth images and reflectivities, one view each, into ``path`` (.npz);
    returns the camera's intrinsics."""
    views = {}
    for index, name in enumerate(library.BUILTINS):
        asset = library.resolve(name)
        built = scene.build_scene(asset)
        data = built.home_data()
        built.place_object(data, poses.stable_poses(asset)[0], (0.6, 0.05), 0.3)
        with scene_camera(built, asset) as camera:
            views[f"depth{index}"] = camera.depth(data)
            views[f"reflectivity{index}"] = np.where(camera.object_mask(data), *camera.reflectivity)
            intrinsics = camera.intrinsics
    np.savez(path, **views)
    return intrinsics


def _time_views(
    path: Path, intrinsics: Intrinsics, views: int, start: multiprocessing.Barrier, out
) -> None:
    """One process: ``views`` noisy views after one untimed, timed from a common start."""
    saved = np.load(path)
    scenes = [(saved[f"depth{i}"], saved[f"reflectivity{i}"]) for i in range(len(library.BUILTINS))]
    noise, rng = KinectV2Noise(), np.random.default_rng(os.getpid())
    depth, reflectivity = scenes[0]
    noise.apply(depth, rng, intrinsics, reflectivity)
    start.wait()
    began, seconds = time.time(), []
    for view in range(views):
        depth, reflectivity = scenes[view % len(scenes)]
        tick = time.perf_counter()
        noise.apply(depth, rng, intrinsics, reflectivity)
        seconds.append(time.perf_counter() - tick)
    out.put((began, time.time(), seconds))


def _at_once(path: Path, intrinsics: Intrinsics, processes: int, views: int) -> dict:
    """``processes`` processes timing ``views`` views each at the same time."""
    context = multiprocessing.get_context("spawn")
    start, out = context.Barrier(processes), context.Queue()
    with one_thread_each():
        workers = [
            context.Process(target=_time_views, args=(path, intrinsics, views, start, out))
            for _ in range(processes)
        ]
        for worker in workers:
            worker.start()
    results = [out.get() for _ in workers]
    for worker in workers:
        worker.join()
    milliseconds = 1e3 * np.concatenate([seconds for _, _, seconds in results])
    wall = max(end for _, end, _ in results) - min(began for began, _, _ in results)
    quartiles = np.percentile(milliseconds, [25, 50, 75])
    return {
        "view_ms_median": round(float(quartiles[1]), 2),
        "view_ms_quartiles": [round(float(q), 2) for q in quartiles[[0, 2]]],
        "views_per_s": round(processes * views / wall, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    cores = os.cpu_count() or 1
    parser.add_argument(
        "--processes",
        default=f"1,{max(cores - 1, 1)}",
        help="comma-separated counts of processes at once (default: 1 and the cores less one)",
    )
    parser.add_argument("--views", type=int, default=40, help="timed views in each process")
    args = parser.parse_args()
    counts = [int(count) for count in args.processes.split(",")]
    report: dict = {"benchmark": "noise", "model": "kinect_v2", "views": args.views}
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "views.npz"
        intrinsics = _render_views(path)
        report["at_once"] = {
            str(count): _at_once(path, intrinsics, count, args.views) for count in counts
        }
    report["machine"] = machine()
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
