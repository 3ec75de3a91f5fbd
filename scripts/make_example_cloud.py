"""Writes ``assets/clouds/example_standing_tube.ply``, the cloud of the README's first command.

The built-in cardboard tube standing on the table, seen by the simulated Kinect v2 1.72 m above
it (with its depth noise), cropped to the table: what a user would record on the real cell.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import graspgen  # noqa: E402
from eval.trial.noise import KinectV2Noise  # noqa: E402
from eval.trial.render import scene_camera  # noqa: E402
from graspgen.cloud import crop  # noqa: E402
from mjcf import library, poses, scene  # noqa: E402


def main() -> None:
    tube = library.resolve("tube")
    built = scene.build_scene(tube)
    data = built.home_data()
    standing = next(p for p in poses.stable_poses(tube) if p.height > 0.05)
    built.place_object(data, standing, (0.66, 0.1), 0.0)
    with scene_camera(built, tube) as camera:
        points = camera.view(data, KinectV2Noise(), seed=0).points
    lower, upper = (np.array(c) for c in built.cell.workspace)
    points = crop(points, lower, upper)
    out = ROOT / "assets" / "clouds" / "example_standing_tube.ply"
    graspgen.save_ply(out, points)
    print(f"wrote {out} ({len(points)} points)")


if __name__ == "__main__":
    main()
