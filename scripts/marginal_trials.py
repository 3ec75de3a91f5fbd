"""How many trials sit at a bifurcation of the physics (``eval/studies/marginal.py``): every
simulated row of a run re-simulated in C MuJoCo from ``--repeats`` starts perturbed by a
relative 1e-7 (float32's resolution). Prints JSON per method: the success rate, the share of rows
whose outcome changed under some perturbed start, the share of perturbed starts that changed it,
and the success rate over the perturbed starts, with the machine.

    python scripts/marginal_trials.py --reps 2 --repeats 8
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval.config import RunConfig
from eval.results.manifest import machine
from eval.studies.marginal import marginal_outcomes, summarise_marginal


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reps", type=int, default=2, help="repetitions per pose")
    parser.add_argument("--repeats", type=int, default=8, help="perturbed starts per row")
    parser.add_argument("--seed", type=int, default=0, help="seed of the trials")
    args = parser.parse_args()
    start = time.perf_counter()
    frame = marginal_outcomes(RunConfig(reps=args.reps, seed=args.seed), args.repeats)
    report = {
        "repeats": args.repeats,
        "methods": summarise_marginal(frame),
        "seconds": round(time.perf_counter() - start, 1),
        "machine": machine(),
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
