"""Two runs of the same trials compared row by row: did the grasp (planning) or only the outcome
(physics) change, and do the success rates differ beyond chance. For a backend against the cpu
reference, or one machine against another (depth rendering can differ in the last bits between
GL stacks).

The runs must be of the same trials: their configs may differ only in where and how they ran
(the backend, its implementation and the machine fields), and rows are matched on what defines
a trial (object, resting pose, repetition, seed; and the sweep point, for two sweeps of one
grid, compared point by point), never on a trial counter. Being the same trials, the two runs'
outcomes are paired: McNemar's exact test weighs the trials whose outcome changed. Where both
folders have manifests, their speeds are set side by side (``eval.reports.speed``).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from eval.config import changed_fields, identity
from eval.errors import CompareError
from eval.reports.speed import compare_speed, run_speed, speed_markdown
from eval.results import percent_cell, rate_entry
from eval.results.files import SWEEP_INDEX, read_json, read_trials, unfinished
from eval.results.stats import fisher_p, mcnemar_p
from eval.studies.grid import grid_text

GRASP_COLUMNS = ("grasp_x", "grasp_y", "grasp_z", "theta_x", "theta_y", "theta_z", "width")
PLAN_TOLERANCE = 1e-6  # metres and radians: planners given the same view agree far closer
# What defines a trial's row; a sweep's rows add their point.
TRIAL_KEY = ("object", "pose", "rep", "seed", "method")
# Config fields two runs of the same trials may differ in (besides the machine fields).
HOW_IT_RAN = ("backend", "mjx_impl")


def _rows(folder: Path) -> pd.DataFrame:
    path = folder / "trials.parquet"
    if not path.is_file():
        raise CompareError(
            f"{folder}: no trials.parquet{unfinished(folder)}; give folders written by graspeval "
            "run or sweep"
        )
    return read_trials(path)


def _identity(folder: Path) -> dict | None:
    """What the folder's trials are (its config less how it ran, and a sweep's grid), or None
    for rows without a manifest."""
    sweep, manifest = folder / SWEEP_INDEX, folder / "manifest.json"
    if sweep.is_file():
        described = read_json(sweep)
        config, grid = described["config"], described["grid"]
    elif manifest.is_file():
        config, grid = identity(read_json(manifest)["config"]), None
    else:
        return None
    for field in HOW_IT_RAN:
        config.pop(field, None)
    return {"config": config, "grid": grid}


def check_same_trials(folder_a: Path, folder_b: Path) -> bool:
    """Whether the two folders are sweeps (of one grid); refuses folders of different trials.

    Raises:
        CompareError: a sweep against a run, two grids, or configs that differ in what they
            measure (the fields named).
    """
    a, b = _identity(folder_a), _identity(folder_b)
    if a is None or b is None:
        return False
    if (a["grid"] is None) != (b["grid"] is None):
        sweep = folder_a if a["grid"] is not None else folder_b
        raise CompareError(f"{sweep} is a sweep and the other a run; compare two runs, or two "
                           "sweeps of one grid (point by point)")  # fmt: skip
    if a["grid"] != b["grid"]:
        grids = " and ".join(grid_text(side["grid"]) for side in (a, b))
        raise CompareError(f"{folder_a} and {folder_b} sweep different grids: {grids}")
    differ = changed_fields(a["config"], b["config"])
    if differ:
        raise CompareError(
            f"{folder_a} and {folder_b} are not runs of the same trials: they differ in "
            f"{', '.join(differ)}"
        )
    return a["grid"] is not None


def _same_plan(joined: pd.DataFrame) -> np.ndarray:
    """Rows whose two runs chose the same grasp (or both none)."""
    same = (
        (joined["grasp_kind_a"].fillna("") == joined["grasp_kind_b"].fillna("")).to_numpy().copy()
    )
    for column in GRASP_COLUMNS:
        if f"{column}_a" not in joined:
            continue
        a = joined[f"{column}_a"].to_numpy(float)
        b = joined[f"{column}_b"].to_numpy(float)
        both_none = np.isnan(a) & np.isnan(b)
        same &= both_none | (np.abs(a - b) <= PLAN_TOLERANCE)
    return same


def _rates(part: pd.DataFrame) -> dict:
    """Success in A and in B over the same trials, McNemar's p (paired) and Fisher's (as if
    independent) that they are equal."""
    n = len(part)
    success_a, success_b = (part[f"outcome_{s}"] == "success" for s in "ab")
    a, b = rate_entry(int(success_a.sum()), n), rate_entry(int(success_b.sum()), n)
    only_a, only_b = int((success_a & ~success_b).sum()), int((success_b & ~success_a).sum())
    return {
        "n": n, "a": a, "b": b, "only_a": only_a, "only_b": only_b,
        "mcnemar_p": mcnemar_p(only_a, only_b),
        "fisher_p": fisher_p(a["count"], n, b["count"], n),
    }  # fmt: skip


def compare_runs(folder_a: Path, folder_b: Path) -> dict:
    """The comparison of run B against run A (the reference): rows, plans, outcomes, rates.

    Raises:
        CompareError: a folder without rows, folders of different trials (see
            ``check_same_trials``), or rows that share no trial.
    """
    a, b = _rows(folder_a), _rows(folder_b)
    key = [*(["point"] if check_same_trials(folder_a, folder_b) else []), *TRIAL_KEY]
    missing = [k for k in key if k not in a or k not in b]
    if missing:
        raise CompareError(f"rows without the trial columns {missing}; give graspeval run folders")
    for folder, rows in ((folder_a, a), (folder_b, b)):
        if rows.duplicated(key).any():
            raise CompareError(f"{folder} holds several rows of one trial ({', '.join(key)})")
    joined = a.merge(b, on=key, suffixes=("_a", "_b"))
    if joined.empty:
        raise CompareError(f"{folder_a} and {folder_b} share no trial (object, pose, rep, seed)")
    same_plan = _same_plan(joined)
    same_outcome = (joined["outcome_a"] == joined["outcome_b"]).to_numpy()
    changes = Counter(
        f"{x} -> {y}"
        for x, y in zip(joined["outcome_a"], joined["outcome_b"], strict=True)
        if x != y
    )
    return {
        "a": str(folder_a),
        "b": str(folder_b),
        "rows": len(joined),
        "only_in_a": len(a) - len(joined),
        "only_in_b": len(b) - len(joined),
        "same_plan": int(same_plan.sum()),
        "same_outcome": int(same_outcome.sum()),
        "same_outcome_of_same_plan": int((same_outcome & same_plan).sum()),
        "changes": dict(changes.most_common()),
        "per_method": {m: _rates(part) for m, part in joined.groupby("method", sort=False)},
        "per_object": {
            f"{o}/{m}": _rates(part)
            for (o, m), part in joined.groupby(["object", "method"], sort=False)
        },
        "speed": compare_speed(run_speed(folder_a, a), run_speed(folder_b, b)),
    }


def markdown(comparison: dict) -> str:
    """The comparison as Markdown: a summary and one success-rate table per method and object."""
    rows = comparison["rows"]
    lines = [
        f"# {comparison['b']} against {comparison['a']}",
        "",
        f"- rows in both: {rows} (only in A: {comparison['only_in_a']}, only in B: "
        f"{comparison['only_in_b']})",
        f"- same grasp: {comparison['same_plan']} of {rows}; same outcome: "
        f"{comparison['same_outcome']} of {rows}, {comparison['same_outcome_of_same_plan']} "
        f"of the {comparison['same_plan']} with the same grasp",
    ]
    lines += [f"- {change}: {count}" for change, count in comparison["changes"].items()]
    lines += [
        "",
        "| rows | n | success A | success B | McNemar p (A only / B only) | Fisher p |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for label, entry in (*comparison["per_method"].items(), *comparison["per_object"].items()):
        lines.append(
            f"| {label} | {entry['n']} | {percent_cell(entry['a'])} | {percent_cell(entry['b'])} | "
            f"{entry['mcnemar_p']:.3g} ({entry['only_a']} / {entry['only_b']}) | "
            f"{entry['fisher_p']:.3g} |"
        )
    lines += [
        "",
        "Success rates with Wilson 95 % intervals. The runs are of the same trials, so their "
        "outcomes are paired: McNemar's exact test weighs the trials that succeeded in one run "
        "only; Fisher's exact test, beside it, treats the runs as independent samples.",
    ]
    if comparison.get("speed"):
        lines += ["", "## Speed", "", *speed_markdown(comparison["speed"])]
    return "\n".join(lines) + "\n"
