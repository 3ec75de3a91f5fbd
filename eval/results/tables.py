"""Markdown tables of a run's summary and of a sweep's points."""

from __future__ import annotations

import itertools

import pandas as pd

from eval.config import TRIAL_FIELDS
from eval.results.stats import fisher_p, mcnemar_p
from eval.results.summary import (
    PAPER_COLUMNS,
    TESTED,
    outcome_counts,
    paper_entry,
    paper_rates,
    rate_entry,
)
from eval.trial.verdict import OUTCOMES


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


def objects_markdown(objects: dict[str, dict], methods: list[str]) -> list[str]:
    """Per object: its shape and each method's success, the worst for the first method first."""
    if not objects:
        return []
    lines = [
        "",
        "## Per object: shape and success [95 %]",
        "",
        "Size (m), elongation, flatness and convexity as `mjcf/features.py` defines them.",
        "",
        "| object | size | elongation | flatness | convexity | hulls | mass kg | "
        + " | ".join(methods) + " |",
        "| --- |" + " ---: |" * (6 + len(methods)),
    ]  # fmt: skip
    first = methods[0]
    for name in sorted(objects, key=lambda o: objects[o]["success"].get(first, {}).get("rate", 0)):
        shape, success = objects[name]["shape"], objects[name]["success"]
        cells = [
            f"{shape['size']:.3f}", f"{shape['elongation']:.2f}", f"{shape['flatness']:.2f}",
            "–" if shape["convexity"] is None else f"{shape['convexity']:.2f}",
            str(shape["hulls"]), f"{shape['mass']:.3f}",
            *(percent_cell(success[m]) if m in success else "–" for m in methods),
        ]  # fmt: skip
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines + _disagreement(objects, methods)


def _disagreement(objects: dict[str, dict], methods: list[str], most: int = 5) -> list[str]:
    """The objects on which the first two methods' success differs most."""
    if len(methods) < 2:
        return []
    a, b = methods[:2]

    def gap(name: str) -> float:
        success = objects[name]["success"]
        return abs(success[a]["rate"] - success[b]["rate"]) if a in success and b in success else 0

    ranked = [name for name in sorted(objects, key=gap, reverse=True)[:most] if gap(name) > 0]
    if not ranked:
        return ["", f"{a} and {b} succeed equally often on every object."]
    lines = ["", f"Where {a} and {b} differ most:", "", f"| object | {a} | {b} |",
             "| --- | ---: | ---: |"]  # fmt: skip
    for name in ranked:
        success = objects[name]["success"]
        lines.append(f"| {name} | {percent_cell(success[a])} | {percent_cell(success[b])} |")
    return lines


def percent_cell(entry: dict) -> str:
    """A rate entry as a table cell: the percentage and its interval."""
    low, high = entry["wilson95"]
    return f"{100 * entry['rate']:.1f}% [{100 * low:.0f}–{100 * high:.0f}]"


def counted_cell(entry: dict | None, rate: float | None = None) -> str:
    """A rate entry with its count, ``25.0% [5–70] (1/4)``; the bare ``rate`` where no counts
    were kept (``entry`` None: a study trial stored before they were)."""
    if entry is None:
        return f"{100 * rate:.1f}%"
    return f"{percent_cell(entry)} ({entry['count']}/{entry['n']})"


def value_text(value: object) -> str:
    """A run field's value as tables and lines write it (floats to four significant digits)."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def params_text(params: dict) -> str:
    """Tuned fields and their values, ``h=0.2598, friction_scale=0.5``."""
    return ", ".join(f"{name}={value_text(value)}" for name, value in params.items())


def markdown(summary: dict) -> str:
    """summary.md: the paper-style table beside the paper's, breakdowns and the tests."""
    lines = [
        "# Failure rates",
        "",
        "| method | trials | n | failed attempt | unstable | dropped | success |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for method, entry in summary["methods"].items():
        for source, row in (("the paper", paper_entry(method)), ("ours", entry)):
            if row is not None:
                cols = row["paper_columns"]
                cells = " | ".join(percent_cell(cols[c]) for c in (*PAPER_COLUMNS, "success"))
                lines.append(f"| {method} | {source} | {row['n']} | {cells} |")
    lines += [
        "",
        "Rates with Wilson 95 % intervals; the paper's rows are Denoun et al.'s table (real "
        "trials), ours simulated. As in the paper's table, *failed attempt* counts the trials "
        "whose gripper was empty at the check **and** those with no grasp (the planner refused "
        "the view) or no IK solution (unreachable); the counts of each are below.",
    ]
    if summary.get("vs_paper"):
        lines += [
            "",
            "Ours against the paper: Fisher's exact test (two-sided p) that the simulated rate "
            "equals the paper's (independent samples: its real trials, our simulated ones).",
            "",
            *_p_table("method", summary["vs_paper"], [*PAPER_COLUMNS, "success"]),
        ]
    if summary.get("skipped_objects"):
        lines += ["", "## Objects left out (they could not be built)", ""]
        lines += ["| object | reason |", "| --- | --- |"]
        lines += [f"| {name} | {why} |" for name, why in summary["skipped_objects"].items()]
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
    lines += objects_markdown(summary.get("objects", {}), list(summary["methods"]))
    lines += ["", *fidelity_markdown(summary.get("fidelity", []))]
    return "\n".join(lines + tests_markdown(summary)) + "\n"


def tests_markdown(summary: dict) -> list[str]:
    """The paired test of each pair of methods (McNemar's, exact) and Fisher's beside it."""
    if not summary.get("mcnemar"):
        return []
    lines = [
        "",
        "## Paired tests: McNemar's exact test (two-sided p)",
        "",
        "The methods ran on the same trials, so their outcomes are paired: the test weighs the "
        "trials where exactly one of the two failed in the column (A only / B only).",
        "",
        "| pair | " + " | ".join(TESTED) + " |",
        "| --- |" + " ---: |" * len(TESTED),
    ]
    for pair, tests in summary["mcnemar"].items():
        cells = [f"{t['p']:.3g} ({t['only_a']} / {t['only_b']})" for t in tests.values()]
        lines.append(f"| {pair} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Fisher's exact test (two-sided p), for comparison: it treats the two methods' trials "
        "as independent samples, which they are not.",
        "",
        *_p_table("pair", summary["fisher"], list(TESTED)),
    ]
    return lines


def _p_table(label: str, rows: dict[str, dict[str, float]], columns: list[str]) -> list[str]:
    """A table of p-values: one row per entry of ``rows``, one column per tested column."""
    lines = [f"| {label} | " + " | ".join(columns) + " |", "| --- |" + " ---: |" * len(columns)]
    for name, tests in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{tests[c]:.3g}" for c in columns) + " |")
    return lines


def point_label(rows: pd.DataFrame, swept: list[str]) -> str:
    """A sweep point named by its swept values as they were given (``h=0.2, noise=none``):
    unrounded, so no two points read alike."""
    return ", ".join(f"{name}={rows[name].iloc[0]}" for name in swept)


def spread_markdown(frame: pd.DataFrame, swept: list[str]) -> str:
    """Each method's success rate over the sweep's points (its range, the points at either end)
    and whether the methods keep their order at every point."""
    rates = {}
    for (point, method), part in frame.groupby(["point", "method"], sort=True):
        rates.setdefault(method, {})[point] = rate_entry(int((part["outcome"] == "success").sum()),
                                                         len(part))  # fmt: skip
    label = {point: point_label(part, swept) for point, part in frame.groupby("point")}
    pairs = len(label) * (len(label) - 1) // 2
    paired = not set(swept) & set(TRIAL_FIELDS)
    lines = [
        f"| method | lowest success [95 %] | at | highest success [95 %] | at | "
        f"{'paired p' if paired else 'p'} |",
        "| --- | ---: | --- | ---: | --- | ---: |",
    ]
    for method, by_point in rates.items():
        low = min(by_point, key=lambda p: by_point[p]["rate"])
        high = max(by_point, key=lambda p: by_point[p]["rate"])
        if by_point[low]["rate"] == by_point[high]["rate"]:  # no spread to test
            rate = percent_cell(by_point[low])
            at = (
                f"every point ({len(by_point)})"
                if len(by_point) == len(label)
                else f"its {len(by_point)} of {len(label)} points"  # the methods were swept
            )
            lines.append(f"| {method} | {rate} | {at} | {rate} | {at} | – |")
            continue
        if paired:
            p = _paired_p(frame[frame["method"] == method], low, high)
        else:
            p = fisher_p(*_hits(by_point[high]), *_hits(by_point[low]))
        lines.append(
            f"| {method} | {percent_cell(by_point[low])} | {label[low]} | "
            f"{percent_cell(by_point[high])} | {label[high]} | {p:.3g} "
            f"({min(1.0, p * pairs):.3g} over {pairs}) |"
        )
    test = (
        "Paired p: McNemar's exact test of the highest point against the lowest on the same trials"
        if paired
        else f"p: Fisher's exact test of the highest point against the lowest, as independent "
        f"samples (swept, {', '.join(f for f in swept if f in TRIAL_FIELDS)} gives each point "
        "trials of its own)"
    )
    lines += [
        "",
        f"{test}; the extremes are picked from every pair of points, so in brackets the "
        "Bonferroni bound over those pairs.",
    ]
    orders = {}  # at each point the methods run there, if more than one (methods may be swept)
    for point in label:
        here = {method: by_point[point]["rate"] for method, by_point in rates.items()
                if point in by_point}  # fmt: skip
        if len(here) > 1:
            orders[point] = _ranking(here)
    if orders:
        common = max(set(orders.values()), key=list(orders.values()).count)
        others = [f"{order} at {label[p]}" for p, order in orders.items() if order != common]
        kept = len(orders) - len(others)
        lines += ["", f"Ranking {common} (by success) at {kept} of {len(orders)} points."]
        if others:
            lines.append("Elsewhere: " + "; ".join(others) + ".")
    return "\n".join(lines) + "\n"


def _hits(entry: dict) -> tuple[int, int]:
    """The count and the trials of a ``rate_entry``."""
    return entry["count"], entry["n"]


def _paired_p(rows: pd.DataFrame, low: int, high: int) -> float:
    """McNemar's exact p of one method's rows at point ``high`` against ``low``, paired by
    trial (every point ran the same trials)."""
    if low == high:  # one point
        return 1.0
    won = rows.assign(won=rows["outcome"] == "success").pivot(
        index="trial", columns="point", values="won"
    )
    won = won[[low, high]].dropna().astype(bool)
    return mcnemar_p(int((won[high] & ~won[low]).sum()), int((won[low] & ~won[high]).sum()))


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
        rates = paper_rates(outcome_counts(part), len(part))
        values = [str(part[name].iloc[0]) for name in swept]
        cells = [percent_cell(rates[c]) for c in columns]
        lines.append("| " + " | ".join([*values, method, str(len(part)), *cells]) + " |")
    return "\n".join(lines) + "\n"
