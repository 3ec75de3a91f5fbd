"""summary.json: outcome counts, the paper's columns with Wilson intervals, breakdowns, tests,
and the fidelity cells (the paper's account of each method beside ours)."""

from __future__ import annotations

import pandas as pd

from eval.results.stats import fisher_p, wilson_interval
from eval.trial.protocol import OUTCOMES

# The paper's three failure columns; unreachable and no_grasp count as failed attempts there.
PAPER_COLUMNS = {
    "failed attempt": ("failed_attempt", "unreachable", "no_grasp"),
    "unstable": ("unstable",),
    "dropped": ("dropped",),
}


PAPER_TABLE = {"suzuki": (22.7, 6.7, 10.7), "denoun": (4.0, 0.0, 1.3)}  # % of 75 trials


def outcome_counts(frame: pd.DataFrame) -> dict[str, int]:
    counts = frame["outcome"].value_counts()
    return {o: int(counts.get(o, 0)) for o in OUTCOMES}


def rate_entry(hits: int, n: int) -> dict:
    """A proportion as the results write it: count, rate and Wilson 95 % interval."""
    low, high = wilson_interval(hits, n)
    return {"count": hits, "rate": hits / n if n else 0.0, "wilson95": [low, high]}


def paper_rates(counts: dict[str, int], n: int) -> dict[str, dict]:
    return {
        column: rate_entry(sum(counts[o] for o in outcomes), n)
        for column, outcomes in {**PAPER_COLUMNS, "success": ("success",)}.items()
    }


def summarise(frame: pd.DataFrame) -> dict:
    """summary.json: counts of the seven outcomes per method, rates, tests, breakdowns."""
    methods = list(dict.fromkeys(frame["method"]))
    summary: dict = {"methods": {}, "per_object": {}, "per_pose": {}, "fisher": {}}
    for method in methods:
        mine = frame[frame["method"] == method]
        counts = outcome_counts(mine)
        summary["methods"][method] = {
            "n": len(mine),
            "counts": counts,
            "paper_columns": paper_rates(counts, len(mine)),
        }
        for key, by in (("per_object", ["object"]), ("per_pose", ["object", "pose"])):
            for group, part in mine.groupby(by):
                label = "/".join(str(g) for g in (group if isinstance(group, tuple) else (group,)))
                summary[key].setdefault(label, {})[method] = {
                    "n": len(part),
                    "counts": outcome_counts(part),
                }
    for i, a in enumerate(methods):
        for b in methods[i + 1 :]:
            tests = {}
            for column in (*PAPER_COLUMNS, "any failure"):
                ra, rb = summary["methods"][a], summary["methods"][b]
                if column == "any failure":
                    hits = [r["n"] - r["counts"]["success"] for r in (ra, rb)]
                else:
                    hits = [r["paper_columns"][column]["count"] for r in (ra, rb)]
                tests[column] = fisher_p(hits[0], ra["n"], hits[1], rb["n"])
            summary["fisher"][f"{a} vs {b}"] = tests
    summary["fidelity"] = fidelity(frame)
    summary["resting_poses"] = {
        str(name): int(count) for name, count in frame.groupby("object")["pose"].nunique().items()
    }
    return summary


# The paper's account of where each method fails (its Results), as expectations for one
# (object, resting pose, method) cell of ours: (what the paper says, rule our cell must meet).
FIDELITY = {
    ("suzuki", "standing"): ("fails: no side grasp for a standing object", "success < 50 %"),
    ("suzuki", "lying"): ("mostly holds (its unstable 6.7 %, dropped 10.7 % overall)", ">= 50 %"),
    ("suzuki", "flat"): ("mostly holds", ">= 50 %"),
    ("denoun", "standing"): (
        "holds: side grasp (4.0 % failed attempts, all on the gloves)",
        ">= 80 %",
    ),
    ("denoun", "lying"): ("holds (dropped 1.3 % overall)", ">= 80 %"),
    ("denoun", "flat"): ("its only failures: flat gloves taken for the table", "some failure"),
}


def _meets(rule: str, successes: int, n: int) -> bool:
    rate = successes / n if n else 0.0
    return {
        "success < 50 %": rate < 0.5,
        ">= 50 %": rate >= 0.5,
        ">= 80 %": rate >= 0.8,
        "some failure": successes < n,
    }[rule]


def fidelity(frame: pd.DataFrame) -> list[dict]:
    """Per object, resting pose and method: the paper's account beside our counts."""
    if "resting" not in frame:
        return []
    cells = []
    for (name, pose, resting, method), part in frame.groupby(
        ["object", "pose", "resting", "method"], sort=False
    ):
        if (method, resting) not in FIDELITY:
            continue
        account, rule = FIDELITY[(method, resting)]
        successes = int((part["outcome"] == "success").sum())
        failures = part.loc[part["outcome"] != "success", "outcome"].value_counts()
        cells.append({
            "object": name, "pose": int(pose), "resting": resting, "method": method,
            "paper": account, "rule": rule, "successes": successes, "n": len(part),
            "failures": {str(k): int(v) for k, v in failures.items()},
            "agrees": _meets(rule, successes, len(part)),
        })  # fmt: skip
    return cells
