"""Figure: the EZGripper Gen2 closing on a lying and a standing tube, frame by frame, under a
tool-point reading (default the paper's, ``eg_manipulator``), from the trial's first planned
grasp. It shows why the simulated grasps fail where they do (see the README's "What the
simulation says against the paper").

    python scripts/figure_closing.py [--tool-point palm] [--out assets/figures/closing.png]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from eval.config import RunConfig  # noqa: E402
from eval.timer import Timer  # noqa: E402
from eval.trial.objects import prepare_objects  # noqa: E402
from eval.trial.prepare import prepare_trials, trial_specs  # noqa: E402
from eval.trial.protocol import ProtocolConfig  # noqa: E402

# Seconds after the gripper starts closing at which a frame is drawn.
MOMENTS = (0.2, 0.4, 0.6, 1.0, 2.0)


def closing_frames(pose: int, tool_point: str, size=(320, 240)) -> tuple[list, str]:
    """Close-up frames of the first denoun trial of the tube in resting pose ``pose``, and the
    kind of grasp it planned."""
    config = RunConfig(objects=("tube",), poses=2, reps=1, methods=("denoun",),
                       tool_point=tool_point)  # fmt: skip
    item = prepare_objects(config, Timer())["tube"]
    trial = next(t for t in trial_specs(config, {"tube": item}) if t.pose == pose)
    rows, pending = prepare_trials(item, [trial], config, ProtocolConfig(), Timer())
    if not pending:
        raise SystemExit(f"pose {pose}: the trial ended before simulation: {rows}")
    planned = pending[0]
    model = item.built.model
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, planned.state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    grip = planned.controls[:, model.actuator("gripper").id]
    start = int(np.argmax(grip > 0))
    wanted = {start + round(t / model.opt.timestep): t for t in MOMENTS}
    renderer = mujoco.Renderer(model, height=size[1], width=size[0])
    view = mujoco.MjvCamera()
    view.distance, view.azimuth, view.elevation = 0.45, 90.0, -12.0
    frames = []
    for step, ctrl in enumerate(planned.controls[: max(wanted) + 1]):
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
        if step in wanted:
            view.lookat[:] = data.site("tcp").xpos
            renderer.update_scene(data, view)
            frames.append((wanted[step], renderer.render()))
    renderer.close()
    return frames, planned.row["grasp_kind"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tool-point", default="eg_manipulator")
    parser.add_argument("--out", type=Path, default=ROOT / "assets" / "figures" / "closing.png")
    args = parser.parse_args()
    rows = [(pose, *closing_frames(pose, args.tool_point)) for pose in (0, 1)]
    fig, axes = plt.subplots(len(rows), len(MOMENTS), figsize=(3 * len(MOMENTS), 2.6 * len(rows)))
    for line, (pose, frames, kind) in zip(axes, rows, strict=True):
        for ax, (seconds, image) in zip(line, frames, strict=True):
            ax.imshow(image)
            ax.set_axis_off()
            ax.set_title(f"tube pose {pose} ({kind} grasp): +{seconds:.1f} s", fontsize=8)
    fig.suptitle(f"EZGripper Gen2 closing, tool point {args.tool_point}", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
