"""A replayed trial's media: its video, and its sheet (the depth view, the object's cloud with the
recorded grasp frame, object and gripper close up at every checkpoint)."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from eval.reports.show import Replay


def write_video(frames: list[np.ndarray], path: Path, fps: int = 25) -> Path:
    """MP4 (H.264 through imageio-ffmpeg), or GIF where the path says so."""
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        imageio.mimsave(path, frames, duration=1000 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps, macro_block_size=8)
    return path


def write_sheet(result: Replay, path: Path) -> Path:
    """PNG: depth (with its scale), the object's cloud seen from above with the recorded grasp
    frame (metres), and object and gripper close up at every checkpoint."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(result.keyframes)
    fig, axes = plt.subplots(1, 2 + len(keys), figsize=(3.3 * (2 + len(keys)), 3.6))
    image = axes[0].imshow(result.depth, cmap="viridis")
    fig.colorbar(image, ax=axes[0], fraction=0.046, pad=0.04, label="depth (m)")
    axes[0].set_title("the camera's depth view", fontsize=9)
    cloud = axes[1]
    if result.object_points is not None:
        pts = result.object_points
        dots = cloud.scatter(pts[:, 0], pts[:, 1], s=2, c=pts[:, 2], cmap="viridis")
        fig.colorbar(dots, ax=cloud, fraction=0.046, pad=0.04, label="height z (m)")
    if result.grasp is not None:
        grasp = result.grasp
        for column, colour in zip(range(3), ("tab:red", "tab:green", "tab:blue"), strict=True):
            end = grasp.fingertip + 0.05 * grasp.rotation[:, column]
            cloud.plot([grasp.fingertip[0], end[0]], [grasp.fingertip[1], end[1]], color=colour)
        cloud.set_title(f"{grasp.kind} grasp as recorded (x red, z blue)", fontsize=9)
    else:
        cloud.set_title("no grasp", fontsize=9)
        why = textwrap.fill(result.detail, width=38) if result.detail else ""
        cloud.text(0.5, 0.5, why, ha="center", va="center", fontsize=7, transform=cloud.transAxes)
    cloud.set_aspect("equal")
    cloud.set_xlabel("x (m)", fontsize=8)
    cloud.set_ylabel("y (m)", fontsize=8)
    cloud.tick_params(labelsize=7)
    for ax, key in zip(axes[2:], keys, strict=True):
        ax.imshow(result.keyframes[key])
        ax.set_title(key, fontsize=9)
    for ax in (axes[0], *axes[2:]):
        ax.set_xticks([])
        ax.set_yticks([])
    differs = "" if result.replayed == result.outcome else f" (replayed: {result.replayed})"
    fig.suptitle(f"{result.label}: {result.outcome}{differs}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
