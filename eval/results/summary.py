"""Run outputs: trials.parquet, summary.json, summary.md (the paper's table), a plot, a manifest."""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import platform
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path

import pandas as pd

from eval.protocol import OUTCOMES
from eval.stats import fisher_p, wilson_interval

# The paper's three failure columns; unreachable and no_grasp count as failed attempts there.
PAPER_COLUMNS = {
    "failed attempt": ("failed_attempt", "unreachable", "no_grasp"),
    "unstable": ("unstable",),
    "dropped": ("dropped",),
}
PAPER_TABLE = {"suzuki": (22.7, 6.7, 10.7), "denoun": (4.0, 0.0, 1.3)}  # % of 75 trials
COLUMNS = ("trial", "object", "pose", "rep", "method", "grasp_kind", "outcome", "seed")


def _umask() -> int:
    """The process's umask (read by setting it, so not from a thread racing a file's creation:
    once per process at first use, before the run's threads start writing)."""
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0)
        os.umask(_UMASK)
    return _UMASK


_UMASK: int | None = None


def write_atomic(path: Path, write) -> None:
    """Writes through a temporary file in the same folder, then renames: never a torn file.

    The file gets the mode a plain ``open`` would give it (0666 less the umask), not the
    temporary file's private 0600.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as tmp:
        temp = Path(tmp.name)
    try:
        write(temp)
        os.chmod(temp, 0o666 & ~_umask())
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)


def trials_frame(rows: list[dict]) -> pd.DataFrame:
    """The rows as a frame, contract columns first."""
    frame = pd.DataFrame(rows)
    rest = [c for c in frame.columns if c not in COLUMNS]
    return frame[[*COLUMNS, *rest]]


def _counts(frame: pd.DataFrame) -> dict[str, int]:
    counts = frame["outcome"].value_counts()
    return {o: int(counts.get(o, 0)) for o in OUTCOMES}


def rate_entry(hits: int, n: int) -> dict:
    """A proportion as the results write it: count, rate and Wilson 95 % interval."""
    low, high = wilson_interval(hits, n)
    return {"count": hits, "rate": hits / n if n else 0.0, "wilson95": [low, high]}


def _rates(counts: dict[str, int], n: int) -> dict[str, dict]:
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
        counts = _counts(mine)
        summary["methods"][method] = {
            "n": len(mine),
            "counts": counts,
            "paper_columns": _rates(counts, len(mine)),
        }
        for key, by in (("per_object", ["object"]), ("per_pose", ["object", "pose"])):
            for group, part in mine.groupby(by):
                label = "/".join(str(g) for g in (group if isinstance(group, tuple) else (group,)))
                summary[key].setdefault(label, {})[method] = {
                    "n": len(part),
                    "counts": _counts(part),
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


def fidelity_markdown(cells: list[dict]) -> list[str]:
    """The fidelity table's lines (none when the rows carry no resting pose)."""
    if not cells:
        return []
    lines = [
        "## Fidelity: the paper's account beside ours",
        "",
        "| object/pose | resting | method | the paper | ours: successes / n [95 %] | "
        "failures | agrees |",
        "| --- | --- | --- | --- | ---: | --- | --- |",
    ]
    for c in cells:
        failures = ", ".join(f"{k} {v}" for k, v in c["failures"].items()) or "none"
        entry = percent_cell(rate_entry(c["successes"], c["n"]))
        lines.append(
            f"| {c['object']}/{c['pose']} | {c['resting']} | {c['method']} | {c['paper']} | "
            f"{c['successes']}/{c['n']} ({entry}) | {failures} | "
            f"{'yes' if c['agrees'] else 'no'} ({c['rule']}) |"
        )
    agree = sum(c["agrees"] for c in cells)
    lines += ["", f"{agree} of {len(cells)} cells meet the paper's account.", ""]
    return lines


def percent_cell(entry: dict) -> str:
    """A rate entry as a table cell: the percentage and its interval."""
    low, high = entry["wilson95"]
    return f"{100 * entry['rate']:.1f}% [{100 * low:.0f}–{100 * high:.0f}]"


def markdown(summary: dict) -> str:
    """summary.md: the paper-style table beside the paper's, breakdowns and the tests."""
    lines = [
        "# Failure rates",
        "",
        "| method | n | failed attempt | unstable | dropped | success |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for method, entry in summary["methods"].items():
        cols = entry["paper_columns"]
        cells = " | ".join(percent_cell(cols[c]) for c in (*PAPER_COLUMNS, "success"))
        lines.append(f"| {method} | {entry['n']} | {cells} |")
    lines += [
        "",
        "Rates with Wilson 95 % intervals. As in the paper's table, *failed attempt* counts the "
        "trials whose gripper was empty at the check **and** those with no grasp (the planner "
        "refused the view) or no IK solution (unreachable); the counts of each are below.",
        "",
        "The paper (Denoun et al., 75 real trials per method):",
        "",
        "| method | failed attempt | unstable | dropped |",
        "| --- | ---: | ---: | ---: |",
    ]
    lines += [f"| {m} | {a}% | {b}% | {c}% |" for m, (a, b, c) in PAPER_TABLE.items()]
    lines += ["", "## Outcome counts", "", "| method | " + " | ".join(OUTCOMES) + " |"]
    lines.append("| --- |" + " ---: |" * len(OUTCOMES))
    for method, entry in summary["methods"].items():
        lines.append(
            f"| {method} | " + " | ".join(str(entry["counts"][o]) for o in OUTCOMES) + " |"
        )
    for key, title in (("per_object", "object"), ("per_pose", "object/pose")):
        lines += ["", f"## Per {title}: successes / n", ""]
        methods = list(summary["methods"])
        lines += [
            f"| {title} | " + " | ".join(methods) + " |",
            "| --- |" + " ---: |" * len(methods),
        ]
        for label, by_method in summary[key].items():
            cells = [
                f"{by_method[m]['counts']['success']}/{by_method[m]['n']}"
                if m in by_method
                else "–"
                for m in methods
            ]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", *fidelity_markdown(summary.get("fidelity", []))]
    if summary["fisher"]:
        lines += ["", "## Fisher's exact test (two-sided p)", ""]
        columns = list(next(iter(summary["fisher"].values())))
        lines += ["| pair | " + " | ".join(columns) + " |", "| --- |" + " ---: |" * len(columns)]
        for pair, tests in summary["fisher"].items():
            lines.append(f"| {pair} | " + " | ".join(f"{tests[c]:.3g}" for c in columns) + " |")
    return "\n".join(lines) + "\n"


def plot(summary: dict, path: Path) -> None:
    """failure_rates.png: the three paper columns per method, with Wilson intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    methods = list(summary["methods"])
    columns = list(PAPER_COLUMNS)
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for i, method in enumerate(methods):
        cols = summary["methods"][method]["paper_columns"]
        rates = np.array([cols[c]["rate"] for c in columns]) * 100
        bounds = np.array([cols[c]["wilson95"] for c in columns]).T * 100
        low, high = np.clip(rates - bounds[0], 0, None), np.clip(bounds[1] - rates, 0, None)
        x = np.arange(len(columns)) + (i - (len(methods) - 1) / 2) * width
        ax.bar(
            x,
            rates,
            width,
            yerr=[low, high],
            capsize=3,
            label=f"{method} (n={summary['methods'][method]['n']})",
        )
    ax.set_xticks(np.arange(len(columns)), columns)
    ax.set_ylabel("% of trials")
    ax.set_title("Failure rates, Wilson 95 % intervals")
    ax.legend()
    fig.tight_layout()
    write_atomic(path, lambda p: fig.savefig(p, format="png", dpi=100))
    plt.close(fig)


def manifest(config, timings: dict[str, float], extra: dict | None = None) -> dict:
    """Resolved config, seed, package versions, git commit, machine and stage timings."""
    versions = {}
    for package in (
        "graspeval",
        "mujoco",
        "mujoco-mjx",
        "jax",
        "numpy",
        "scipy",
        "trimesh",
        "coacd",
        "mink",
    ):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "config": dataclasses.asdict(config),
        "seed": config.seed,
        "versions": versions,
        "git_commit": _git_commit(),
        "machine": {
            "platform": platform.platform(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "seconds": {k: round(v, 3) for k, v in timings.items()},
        **(extra or {}),
    }


def _git_commit() -> str | None:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=5,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() or None


def write_run(
    out: Path, rows: list[dict], config, timings: dict[str, float], backend: dict | None = None
) -> dict:
    """Writes every output file of a run into ``out``; returns the summary."""
    frame = trials_frame(rows)
    write_atomic(out / "trials.parquet", lambda p: frame.to_parquet(p, index=False))
    summary = summarise(frame)
    write_atomic(out / "summary.json", lambda p: p.write_text(json.dumps(summary, indent=2)))
    write_atomic(out / "summary.md", lambda p: p.write_text(markdown(summary)))
    plot(summary, out / "failure_rates.png")
    record = manifest(config, timings, {"backend": backend or {}})
    write_atomic(out / "manifest.json", lambda p: p.write_text(json.dumps(record, indent=2)))
    return summary


def spread_markdown(frame: pd.DataFrame, swept: list[str]) -> str:
    """Each method's success rate over the sweep's points (its range, the points at either end)
    and whether the methods keep their order at every point."""
    rates = {}
    for (point, method), part in frame.groupby(["point", "method"], sort=True):
        rates.setdefault(method, {})[point] = rate_entry(int((part["outcome"] == "success").sum()),
                                                         len(part))  # fmt: skip
    label = {
        point: ", ".join(f"{name}={part[name].iloc[0]}" for name in swept)
        for point, part in frame.groupby("point")
    }
    lines = [
        "| method | lowest success [95 %] | at | highest success [95 %] | at |",
        "| --- | ---: | --- | ---: | --- |",
    ]
    for method, by_point in rates.items():
        low = min(by_point, key=lambda p: by_point[p]["rate"])
        high = max(by_point, key=lambda p: by_point[p]["rate"])
        lines.append(
            f"| {method} | {percent_cell(by_point[low])} | {label[low]} | "
            f"{percent_cell(by_point[high])} | {label[high]} |"
        )
    if len(rates) > 1:
        orders = {
            point: _ranking({m: r[point]["rate"] for m, r in rates.items()}) for point in label
        }
        common = max(set(orders.values()), key=list(orders.values()).count)
        others = [f"{order} at {label[p]}" for p, order in orders.items() if order != common]
        kept = len(orders) - len(others)
        lines += ["", f"Ranking {common} (by success) at {kept} of {len(orders)} points."]
        if others:
            lines.append("Elsewhere: " + "; ".join(others) + ".")
    return "\n".join(lines) + "\n"


def _ranking(rates: dict[str, float]) -> str:
    """The methods by rate, highest first: ``a > b``, or ``a = b`` where the rates tie."""
    ordered = sorted(rates, key=lambda m: -rates[m])
    text = ordered[0]
    for before, method in itertools.pairwise(ordered):
        text += f" {'=' if rates[method] == rates[before] else '>'} {method}"
    return text


def sweep_markdown(frame: pd.DataFrame, swept: list[str]) -> str:
    """One row per (point, method): n and the paper's failure columns with Wilson intervals."""
    columns = (*PAPER_COLUMNS, "success")
    lines = [
        "| " + " | ".join([*swept, "method", "n", *columns]) + " |",
        "| " + " | ".join(["---"] * (len(swept) + 2)) + " |" + " ---: |" * len(columns),
    ]
    for (_, method), part in frame.groupby(["point", "method"], sort=True):
        rates = _rates(_counts(part), len(part))
        values = [str(part[name].iloc[0]) for name in swept]
        cells = [percent_cell(rates[c]) for c in columns]
        lines.append("| " + " | ".join([*values, method, str(len(part)), *cells]) + " |")
    return "\n".join(lines) + "\n"
