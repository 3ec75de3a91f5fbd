"""Where a worker's host time goes: the views, plans and IK of a run's first trials, made in this
one process under cProfile (no physics), as a worker makes them.

Prints JSON: the stages' seconds a trial, the functions that took most of the time themselves
(their own seconds, not their callees'), and the machine; ``--stats FILE`` keeps the profile for
``python -m pstats``. cProfile's own cost inflates functions of many small calls (the IK's NumPy
steps more than a view's compiled loops): compare the stages' seconds with ``bench_host.py``.

Run: ``python scripts/profile_host.py [--trials N] [--top K] [--stats FILE]``.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval.config import RunConfig
from eval.execution.dispatch import plan_here
from eval.execution.points import prepare_points
from eval.results.manifest import machine
from eval.trial.offscreen import renderer
from eval.trial.protocol import ProtocolConfig
from scripts.bench_host import InstantBackend


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=120, help="views profiled (all methods)")
    parser.add_argument("--top", type=int, default=25, help="functions listed")
    parser.add_argument("--stats", type=Path, help="where to keep the profile (pstats)")
    args = parser.parse_args()

    config = RunConfig(reps=max(1, -(-args.trials // 15)))  # 5 objects, 3 poses
    protocol = ProtocolConfig()
    (point,) = prepare_points([config], protocol, InstantBackend(chunk=4096))
    # every object's share of the views, in the order a run's shards take them
    per_object = -(-args.trials // len(point.simulation.prepared))
    mine = [t for t in point.trials if t.rep * config.poses + t.pose_slot < per_object]
    point.left = mine
    profile = cProfile.Profile()
    profile.enable()
    for _ in plan_here([point]):
        pass
    profile.disable()
    if args.stats:
        profile.dump_stats(args.stats)
    stats = pstats.Stats(profile)
    ranked = sorted(stats.stats.items(), key=lambda item: -item[1][2])[: args.top]
    trials = len(mine) * len(config.methods)
    seconds = point.timer.seconds
    print(
        json.dumps(
            {
                "views": len(mine),
                "trials": trials,
                "ms_a_view": round(1e3 * seconds["render"] / len(mine), 2),
                "ms_a_trial": {k: round(1e3 * seconds[k] / trials, 2) for k in ("plan", "ik")},
                "own_seconds": {
                    f"{Path(file).name}:{line}({function})": f"{own:.3f} s, {calls} calls"
                    for (file, line, function), (_, calls, own, _, _) in ranked
                },
                "machine": machine() | {"gl_renderer": renderer()},
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
