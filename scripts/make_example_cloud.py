"""Writes ``assets/clouds/example_standing_tube.ply``, the cloud of the README's first command.

A standing cardboard-tube-sized cylinder (radius 3 cm, 20 cm tall) on the 60 x 60 cm table, seen
by the Kinect v2 model 1.72 m above it (analytic ray cast, with depth noise), cropped to the table.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import graspgen  # noqa: E402
from graspgen.cloud import crop  # noqa: E402
from tests.graspgen.synthetic import scene_points, standing  # noqa: E402


def main() -> None:
    points = scene_points([standing("cylinder", (0.03, 0.10), (0.48, 0.06), 0.0)], noise_seed=0)
    points = crop(points, np.array([0.15, -0.3, -0.05]), np.array([0.75, 0.3, 0.5]))
    out = ROOT / "assets" / "clouds" / "example_standing_tube.ply"
    graspgen.save_ply(out, points)
    print(f"wrote {out} ({len(points)} points)")


if __name__ == "__main__":
    main()
