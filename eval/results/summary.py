"""summary.json: outcome counts, the paper's columns with Wilson intervals, breakdowns, tests,
and the fidelity cells (the paper's account of each method beside ours)."""

from __future__ import annotations

import pandas as pd

from eval.results.stats import fisher_p, mcnemar_p, wilson_interval
from eval.trial.verdict import OUTCOMES
from mjcf import BUILTIN_NAMES
from mjcf.features import FEATURES
from mjcf.objectsets import split_entry

# The paper's three failure columns; unreachable and no_grasp count as failed attempts there.
PAPER_COLUMNS = {
    "failed attempt": ("failed_attempt", "unreachable", "no_grasp"),
    "unstable": ("unstable",),
    "dropped": ("dropped",),
}


# Denoun et al.'s Table: of 75 real trials per method, how many fell in each paper column (their
# percentages, 22.7 / 6.7 / 10.7 and 4.0 / 0.0 / 1.3 %, are these counts over 75).
PAPER_TRIALS = 75
PAPER_TABLE = {"denoun": (3, 0, 1), "suzuki": (17, 5, 8)}


def paper_entry(method: str) -> dict | None:
    """The paper's row for ``method`` as our summary writes a method's: n and its columns with
    Wilson intervals (None for a method the paper did not run)."""
    if method not in PAPER_TABLE:
        return None
    columns = dict(zip(PAPER_COLUMNS, PAPER_TABLE[method], strict=True))
    columns["success"] = PAPER_TRIALS - sum(PAPER_TABLE[method])
    return {
        "n": PAPER_TRIALS,
        "paper_columns": {c: rate_entry(k, PAPER_TRIALS) for c, k in columns.items()},
    }


def outcome_counts(frame: pd.DataFrame) -> dict[str, int]:
    counts = frame["outcome"].value_counts()
    return {o: int(counts.get(o, 0)) for o in OUTCOMES}


def rate_entry(hits: int, n: int) -> dict:
    """A proportion as the results write it: count, rate and Wilson 95 % interval."""
    low, high = wilson_interval(hits, n)
    return {"count": hits, "n": n, "rate": hits / n if n else 0.0, "wilson95": [low, high]}


def paper_rates(counts: dict[str, int], n: int) -> dict[str, dict]:
    return {
        column: rate_entry(sum(counts[o] for o in outcomes), n)
        for column, outcomes in {**PAPER_COLUMNS, "success": ("success",)}.items()
    }


# What the tests compare: each paper column, and any failure at all.
TESTED = (*PAPER_COLUMNS, "any failure")


def _hit(outcomes: pd.Series, column: str) -> pd.Series:
    """Whether each outcome counts in ``column`` (a paper column, or "any failure")."""
    if column == "any failure":
        return outcomes != "success"
    return outcomes.isin(PAPER_COLUMNS[column])


def paired_tests(frame: pd.DataFrame, a: str, b: str) -> dict:
    """McNemar's exact test of methods ``a`` and ``b`` on the trials both ran (paired by trial,
    and by sweep point where there is one), for each tested column: the p-value and the
    discordant pairs."""
    keys = [k for k in ("point", "trial") if k in frame]
    pairs = frame[frame["method"] == a].merge(
        frame[frame["method"] == b], on=keys, suffixes=("_a", "_b")
    )
    tests = {}
    for column in TESTED:
        hit_a, hit_b = _hit(pairs["outcome_a"], column), _hit(pairs["outcome_b"], column)
        only_a, only_b = int((hit_a & ~hit_b).sum()), int((hit_b & ~hit_a).sum())
        tests[column] = {
            "p": mcnemar_p(only_a, only_b), "only_a": only_a, "only_b": only_b,
            "pairs": len(pairs),
        }  # fmt: skip
    return tests


# The shape features rows carry (``mjcf.features``), as their columns.
SHAPE_COLUMNS = tuple(f"object_{name}" for name in FEATURES)


def object_shapes(frame: pd.DataFrame) -> dict[str, dict]:
    """Per object: its shape features and each method's success with its Wilson interval
    (empty for rows without the features)."""
    if not set(SHAPE_COLUMNS) <= set(frame):
        return {}
    objects = {}
    for name, part in frame.groupby("object", sort=False):
        first = part.iloc[0]
        shape = {c.removeprefix("object_"): _plain(first[c]) for c in SHAPE_COLUMNS}
        success = {
            method: rate_entry(int((rows["outcome"] == "success").sum()), len(rows))
            for method, rows in part.groupby("method", sort=False)
        }
        objects[str(name)] = {"shape": shape, "success": success}
    return objects


def _plain(value):
    """A JSON value from a frame's cell (NaN, for a feature that has none, is None)."""
    if value is None or (isinstance(value, float) and value != value):
        return None
    return value.item() if hasattr(value, "item") else value


def against_paper(method: str, entry: dict) -> dict[str, float]:
    """Fisher's exact p, per paper column and success, that our rate of ``method`` equals the
    paper's (its 75 real trials and ours are independent samples)."""
    paper = paper_entry(method)
    if paper is None:
        return {}
    return {
        column: fisher_p(ours["count"], entry["n"], paper["paper_columns"][column]["count"],
                         paper["n"])
        for column, ours in entry["paper_columns"].items()
    }  # fmt: skip


def summarise(frame: pd.DataFrame) -> dict:
    """summary.json: counts of the seven outcomes per method, rates, tests, breakdowns."""
    methods = list(dict.fromkeys(frame["method"]))
    summary: dict = {
        "methods": {}, "per_object": {}, "per_pose": {}, "mcnemar": {}, "fisher": {},
    }  # fmt: skip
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
            pair = f"{a} vs {b}"
            summary["mcnemar"][pair] = paired_tests(frame, a, b)
            n = {m: summary["methods"][m]["n"] for m in (a, b)}
            outcomes = {m: frame.loc[frame["method"] == m, "outcome"] for m in (a, b)}
            hits = {m: {c: int(_hit(outcomes[m], c).sum()) for c in TESTED} for m in (a, b)}
            summary["fisher"][pair] = {
                c: fisher_p(hits[a][c], n[a], hits[b][c], n[b]) for c in TESTED
            }
    summary["vs_paper"] = {
        method: against_paper(method, entry)
        for method, entry in summary["methods"].items()
        if method in PAPER_TABLE
    }
    summary["objects"] = object_shapes(frame)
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
    """Per object, resting pose and method: the paper's account beside our counts, for the
    paper's five objects (the built-ins, with or without values of their own): of any other
    object the paper says nothing."""
    if "resting" not in frame:
        return []
    cells = []
    for (name, pose, resting, method), part in frame.groupby(
        ["object", "pose", "resting", "method"], sort=False
    ):
        if (method, resting) not in FIDELITY or split_entry(str(name))[0] not in BUILTIN_NAMES:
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
