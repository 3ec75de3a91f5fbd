"""``graspeval report`` on a ``tune`` folder: the study's trials ranked with their Wilson
intervals, the held-out check of the best, and success against each tuned field.

It reads what ``tune`` wrote (``best.json``, ``study_trials.csv``), not the Optuna storage, so
a study kept in a remote database reports from its folder alone.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from eval.errors import ReportError
from eval.results.files import read_json
from eval.results.plots import axis_label, encoded, error_bars, pyplot
from eval.results.stats import wilson_interval
from eval.results.summary import rate_entry
from eval.results.tables import counted_cell, params_text, value_text

STUDY_TRIALS = "study_trials.csv"
RANKED = 20  # study trials the ranking shows


def study_trials(folder: Path) -> pd.DataFrame:
    """The study's complete trials: ``number``, each tuned field (named as the run field),
    ``successes`` and ``trials`` (NaN for trials stored before counts were kept) and ``rate``.

    Raises:
        ReportError: no ``study_trials.csv``, or one that cannot be read.
    """
    path = folder / STUDY_TRIALS
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError) as error:
        raise ReportError(f"{path}: cannot read it ({error}); run graspeval tune again") from None
    if "state" in table:
        table = table[table["state"] == "COMPLETE"]
    fields = {c: c.removeprefix("params_") for c in table if c.startswith("params_")}
    counts = {"user_attrs_successes": "successes", "user_attrs_trials": "trials", "value": "rate"}
    table = table.rename(columns=fields | counts)
    for column in ("successes", "trials"):
        if column not in table:
            table[column] = float("nan")
    return table[["number", *fields.values(), "successes", "trials", "rate"]]


def _held_out_lines(best: dict) -> list[str]:
    held = best.get("held_out")
    if held is None:
        return ["No held-out check was run (`--no-held-out`): the best's rate above is the best of "
                "several noisy rates, an optimistic estimate.", ""]  # fmt: skip
    own = held["own"]
    rows = [
        ("the best", best["params"], held["best"]),
        ("the run's own", own["params"], own),
    ]
    lines = [
        "## Held out",
        "",
        f"The best and the run's own values on held-out trials (seed {held['seed']}: the same "
        "objects, poses and repetitions, drawn anew), paired: McNemar's exact p = "
        f"{held['mcnemar_p']:.3g}.",
        "",
        "| parameters | values | success |",
        "| --- | --- | ---: |",
    ]
    for name, params, rate in rows:
        lines.append(f"| {name} | {params_text(params)} | {counted_cell(rate)} |")
    return [*lines, ""]


def _figure(table: pd.DataFrame, field: str, best_number: int) -> dict[str, bytes]:
    """Success rate (Wilson bars) of every study trial against ``field``, the best marked."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    numeric = pd.to_numeric(table[field], errors="coerce").notna().all()
    values = table[field] if numeric else table[field].astype(str)
    rates = (100 * table["rate"]).tolist()
    counted = table["trials"].notna().all()
    bounds = (
        [
            wilson_interval(int(k), int(n))
            for k, n in zip(table["successes"], table["trials"], strict=True)
        ]
        if counted
        else [(r / 100, r / 100) for r in rates]
    )
    ax.errorbar(values, rates, yerr=error_bars(rates, bounds), fmt="o", capsize=3, alpha=0.7,
                label="study trials")  # fmt: skip
    chosen = table["number"] == best_number
    ax.plot(values[chosen], (100 * table["rate"])[chosen], "*", markersize=14, label="best")
    ax.set_xlabel(axis_label(field))
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(-4, 104)
    n = ", ".join(map(str, sorted(set(table["trials"].dropna().astype(int))))) or "?"
    ax.set_title(f"Success against {field}; n = {n} trials each", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return encoded(fig)


def study_report(folder: Path) -> tuple[list[str], dict[str, dict[str, bytes]]]:
    """The Markdown sections and the figures of a study folder's report.

    Raises:
        ReportError: the study has not finished (no ``best.json``) or its files are unreadable.
    """
    if not (folder / "best.json").is_file():
        raise ReportError(f"{folder}: no best.json yet; run graspeval tune there to its budget")
    best = read_json(folder / "best.json")
    table = study_trials(folder)
    fields = [c for c in table if c not in ("number", "successes", "trials", "rate")]
    ranked = table.sort_values(["rate", "number"], ascending=[False, True]).head(RANKED)
    chosen = best.get("best_trial", int(ranked["number"].iloc[0]))  # older best.json: none
    lines = [
        "## Study",
        "",
        f"{len(table)} complete study trials, each on the same grasp trials; the best for "
        f"{best.get('method', 'its method')} is number {chosen} ({params_text(best['params'])}). "
        "Each rate's interval is its "
        "own (Wilson 95 %); the best of many is optimistic, which the held-out check below "
        "measures.",
        "",
        f"| study trial | {' | '.join(fields)} | success |",
        f"| ---: | {' | '.join('---' for _ in fields)} | ---: |",
    ]
    for row in ranked.itertuples(index=False):
        cells = [value_text(getattr(row, f)) for f in fields]
        counted = None if pd.isna(row.trials) else rate_entry(int(row.successes), int(row.trials))
        rate = counted_cell(counted, row.rate)
        lines.append(f"| {row.number} | {' | '.join(cells)} | {rate} |")
    if len(table) > RANKED:
        lines.append(f"\nThe {RANKED} best of {len(table)}; `{STUDY_TRIALS}` holds them all.")
    lines += ["", *_held_out_lines(best)]
    figures = {f"success_vs_{field}": _figure(table, field, chosen) for field in fields}
    return lines, figures
