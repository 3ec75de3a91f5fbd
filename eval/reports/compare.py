"""Two runs of the same trials compared row by row: did the grasp (planning) or only the outcome
(physics) change, and do the success rates differ beyond chance. For a backend against the cpu
reference, or one machine against another (depth rendering can differ in the last bits between
GL stacks)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from eval.errors import CompareError
from eval.results import percent_cell, rate_entry
from eval.results.stats import fisher_p

GRASP_COLUMNS = ("grasp_x", "grasp_y", "grasp_z", "theta_x", "theta_y", "theta_z", "width")
PLAN_TOLERANCE = 1e-6  # metres and radians: planners given the same view agree far closer
_KEY = ["trial", "method"]


def _rows(folder: Path) -> pd.DataFrame:
    path = folder / "trials.parquet"
    if not path.is_file():
        raise CompareError(f"{folder}: no trials.parquet; give folders written by graspeval run")
    return pd.read_parquet(path)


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
    """Success in A and in B over the same rows, and Fisher's p that they are equal."""
    n = len(part)
    a, b = (rate_entry(int((part[f"outcome_{s}"] == "success").sum()), n) for s in "ab")
    return {"n": n, "a": a, "b": b, "fisher_p": fisher_p(a["count"], n, b["count"], n)}


def compare_runs(folder_a: Path, folder_b: Path) -> dict:
    """The comparison of run B against run A (the reference): rows, plans, outcomes, rates."""
    a, b = _rows(folder_a), _rows(folder_b)
    joined = a.merge(b, on=_KEY, suffixes=("_a", "_b"))
    if joined.empty:
        raise CompareError(f"{folder_a} and {folder_b} share no (trial, method) rows")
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
            for (o, m), part in joined.groupby(["object_a", "method"], sort=False)
        },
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
        "| rows | n | success A | success B | Fisher p |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for label, entry in (*comparison["per_method"].items(), *comparison["per_object"].items()):
        lines.append(
            f"| {label} | {entry['n']} | {percent_cell(entry['a'])} | {percent_cell(entry['b'])} | "
            f"{entry['fisher_p']:.3g} |"
        )
    lines += ["", "Success rates with Wilson 95 % intervals; Fisher's exact test of A against B."]
    return "\n".join(lines) + "\n"
