"""Scene benchmark: object build time (cold and cached) and depth render time per view.

Prints JSON with the machine. Run: ``python scripts/bench_scene.py [--renders N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np

from eval.results.manifest import machine
from eval.trial.noise import KinectV2Noise
from eval.trial.offscreen import renderer
from eval.trial.render import DepthCamera, back_project, scene_camera
from mjcf import library, poses, scene


def _seconds(fn) -> tuple[float, object]:
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def _view_parts(camera: DepthCamera, data: mujoco.MjData, renders: int) -> dict[str, float]:
    """Median milliseconds of each part of a noisy view: the depth render, the object's mask
    (the segmentation render the noise's reflectivity needs), the noise, the back-projection."""
    noise, rng = KinectV2Noise(), np.random.default_rng(0)
    depth, mask = camera.depth(data), camera.object_mask(data)
    reflectivity = np.where(mask, *camera.reflectivity)
    pose = camera.pose(data)
    parts = {
        "depth_render": lambda: camera.depth(data),
        "object_mask": lambda: camera.object_mask(data),
        "noise": lambda: noise.apply(depth, rng, camera.intrinsics, reflectivity),
        "back_projection": lambda: back_project(depth, camera.intrinsics, pose),
    }
    return {
        name: round(1e3 * float(np.median([_seconds(part)[0] for _ in range(renders)])), 2)
        for name, part in parts.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--renders", type=int, default=50, help="timed depth views per object")
    args = parser.parse_args()
    report: dict = {"benchmark": "scene", "objects": {}}
    with tempfile.TemporaryDirectory() as cache:
        os.environ["GRASPEVAL_CACHE"] = cache
        for name in library.BUILTINS:
            cold, asset = _seconds(lambda n=name: library.resolve(n))
            warm, _ = _seconds(lambda n=name: library.resolve(n))
            compile_s, built = _seconds(lambda a=asset: scene.build_scene(a))
            data = built.home_data()
            built.place_object(data, poses.stable_poses(asset)[0], (0.6, 0.05), 0.3)
            with scene_camera(built, asset) as camera:
                camera.view(data)  # warm-up render
                depth_s = [_seconds(lambda d=data: camera.depth(d))[0] for _ in range(args.renders)]
                cloud_s = [
                    _seconds(lambda d=data: camera.view(d, KinectV2Noise(), 0).points)[0]
                    for _ in range(args.renders)
                ]
                parts = _view_parts(camera, data, args.renders)
            report["objects"][name] = {
                "hulls": len(asset.hulls),
                "build_cold_s": round(cold, 3),
                "build_cached_s": round(warm, 4),
                "scene_compile_s": round(compile_s, 4),
                "depth_render_ms_median": round(1e3 * float(np.median(depth_s)), 2),
                "noisy_cloud_ms_median": round(1e3 * float(np.median(cloud_s)), 2),
                "noisy_cloud_parts_ms_median": parts,
            }
    report["machine"] = machine() | {
        "mujoco": mujoco.__version__,
        "gl": os.environ.get("MUJOCO_GL"),
        "gl_renderer": renderer(),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
