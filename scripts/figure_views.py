"""Figure: depth view, object cloud and chosen grasp frame for every built-in, lying and standing.

Writes ``assets/figures/views.png``. Run: ``python scripts/figure_views.py [--out PATH]``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import graspgen  # noqa: E402
from eval.trial.noise import KinectV2Noise  # noqa: E402
from eval.trial.render import DepthCamera, scene_camera  # noqa: E402
from mjcf import library, poses, scene  # noqa: E402

AXIS_COLOURS = {"closing x": "tab:red", "y": "tab:green", "approach z": "tab:blue"}


def _project(points: np.ndarray, camera: DepthCamera, data) -> np.ndarray:
    pose = camera.pose(data)
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    k = camera.intrinsics
    return np.stack(
        [k.fx * local[:, 0] / local[:, 2] + k.cx, k.fy * local[:, 1] / local[:, 2] + k.cy], 1
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=ROOT / "assets" / "figures" / "views.png")
    args = parser.parse_args()
    cases = [(n, p) for n in library.BUILTINS for p in poses.stable_poses(library.resolve(n), 2)]
    fig, axes = plt.subplots(len(cases), 3, figsize=(12, 3.1 * len(cases)))
    for row, (name, pose) in zip(axes, cases, strict=True):
        asset = library.resolve(name)
        built = scene.build_scene(asset)
        data = built.home_data()
        built.place_object(data, pose, (0.64, 0.1), 0.6)
        with scene_camera(built, asset) as camera:
            depth = camera.depth(data, KinectV2Noise(), seed=pose.index)
            points = camera.view(data, KinectV2Noise(), seed=pose.index).points
            config = graspgen.GraspConfig(crop=built.cell.workspace)
            analysis = graspgen.analyse(points, config)
            grasp = graspgen.plan(points, "denoun", config)
            frame = [grasp.fingertip + 0.05 * grasp.rotation[:, i] for i in range(3)]
            pixels = _project(np.array([grasp.fingertip, *frame]), camera, data)
        label = f"{name}, pose {pose.index} (p={pose.probability:.2f})"
        row[0].imshow(depth, cmap="viridis", vmin=1.5, vmax=1.75)
        row[0].set_title(f"{label}: depth (m)", fontsize=9)
        for colour, end in zip(AXIS_COLOURS.values(), pixels[1:], strict=True):
            row[0].plot([pixels[0, 0], end[0]], [pixels[0, 1], end[1]], color=colour, lw=2)
        row[0].set_xlim(pixels[0, 0] - 60, pixels[0, 0] + 60)
        row[0].set_ylim(pixels[0, 1] + 60, pixels[0, 1] - 60)
        obj = analysis.segmentation.object_points
        for ax, (i, j), title in (
            (row[1], (0, 1), "top view x-y"),
            (row[2], (0, 2), "side view x-z"),
        ):
            ax.scatter(obj[:, i], obj[:, j], s=2, c=obj[:, 2], cmap="viridis")
            for (axis_name, colour), end in zip(AXIS_COLOURS.items(), frame, strict=True):
                ax.plot([grasp.fingertip[i], end[i]], [grasp.fingertip[j], end[j]], color=colour,
                        lw=2, label=axis_name)  # fmt: skip
            ax.plot(*grasp.pregrasp[[i, j]], "k^", label="pregrasp palm")
            ax.plot(*grasp.position[[i, j]], "ks", label="grasp palm")
            ax.plot(*grasp.fingertip[[i, j]], "ko", mfc="none", label="fingertip centre")
            ax.set_aspect("equal")
            ax.set_title(f"{grasp.kind} grasp, {title}", fontsize=9)
        row[2].axhline(0.0, color="grey", lw=0.8)
    axes[0, 2].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
