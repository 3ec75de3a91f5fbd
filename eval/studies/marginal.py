"""Trials at a bifurcation of the physics: each simulated trial run again in C MuJoCo from its
initial state perturbed by float32-sized noise.

Two simulators that differ only in rounding (MuJoCo Warp on a GPU is float32, C MuJoCo float64)
start a trial from states a relative 1e-7 apart. A trial whose outcome changes under such a
perturbation in C MuJoCo itself can come out either way on the two backends with no difference
in their models; the share of outcomes that change bounds how often two such backends must
disagree, and how far their success rates may drift apart, by rounding alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from eval.backends.cpu import CpuBackend
from eval.config import RunConfig
from eval.execution.batches import Simulation
from eval.timer import Timer
from eval.trial.objects import prepare_objects
from eval.trial.prepare import Pending, prepare_trials, trial_specs
from eval.trial.protocol import ProtocolConfig

RELATIVE_NOISE = 1e-7  # float32's relative resolution is 2^-23 = 1.2e-7


def perturbed(pending: Pending, repeats: int, rng: np.random.Generator) -> list[Pending]:
    """``repeats`` copies of the trial, each state scaled by 1 + N(0, ``RELATIVE_NOISE``)."""
    shape = pending.state.shape
    return [
        dataclasses.replace(
            pending, state=pending.state * (1 + RELATIVE_NOISE * rng.standard_normal(shape))
        )
        for _ in range(repeats)
    ]


def marginal_outcomes(
    config: RunConfig,
    repeats: int,
    protocol: ProtocolConfig | None = None,
    trials: set[int] | None = None,
) -> pd.DataFrame:
    """Each simulated row of ``config`` (or of its ``trials``): its outcome on the cpu backend
    and, in ``perturbed``, the outcomes from ``repeats`` perturbed starts (seeded by the trial's
    seed)."""
    protocol, timer = protocol or ProtocolConfig(), Timer()
    prepared = prepare_objects(config, timer)
    specs = [s for s in trial_specs(config, prepared) if trials is None or s.trial in trials]
    simulation = Simulation(prepared, protocol, CpuBackend(config.workers), None, timer)
    on_cpu = dataclasses.replace(config, backend="cpu")  # its controls in the cpu's precision
    rows = []
    for name, item in prepared.items():
        mine = [s for s in specs if s.object == name]
        _, pending = prepare_trials(item, mine, on_cpu, protocol, timer)
        for trial in pending:
            rng = np.random.default_rng(trial.trial.seed)
            outcomes = [
                r["outcome"] for r in simulation.run([trial, *perturbed(trial, repeats, rng)])
            ]
            rows.append({**trial.row, "outcome": outcomes[0], "perturbed": outcomes[1:]})
    return pd.DataFrame(rows)


def summarise_marginal(frame: pd.DataFrame) -> dict:
    """Per method: rows, success rate, the share of rows whose outcome changed in any perturbed
    start, and the share of perturbed starts that changed it (the expected rate at which a
    rounding-different simulator disagrees), with the success rate over the perturbed starts."""
    summary = {}
    for method, part in frame.groupby("method", sort=False):
        changed = [
            sum(o != ref for o in runs)
            for ref, runs in zip(part["outcome"], part["perturbed"], strict=True)
        ]
        starts = sum(len(runs) for runs in part["perturbed"])
        perturbed_success = sum(runs.count("success") for runs in map(list, part["perturbed"]))
        summary[str(method)] = {
            "rows": len(part),
            "success": round(float((part["outcome"] == "success").mean()), 4),
            "rows_changed_by_any_start": round(float(np.mean([c > 0 for c in changed])), 4),
            "starts_that_changed_the_outcome": round(sum(changed) / max(starts, 1), 4),
            "success_over_perturbed_starts": round(perturbed_success / max(starts, 1), 4),
        }
    return summary
