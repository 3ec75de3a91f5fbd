"""The objects each method fails on most, each with the sheet of one of its failed trials
(``graspeval show``'s sheet: depth view, object cloud and grasp, the scene at each checkpoint),
for the report of a run over several objects."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from eval.results.files import file_safe
from eval.results.stats import wilson_interval
from mjcf.objectsets import distinct_names

# How far through the protocol a trial kept the object: never held (whatever stopped it), lost
# while held still, lost in the shake, kept.
_STAGE_REACHED = {"unstable": 1, "dropped": 2, "success": 3}


def worst_objects(frame: pd.DataFrame, method: str, count: int) -> list[tuple[str, int, int]]:
    """(object, successes, trials) of the ``count`` objects with the lowest success rate of
    ``method``; among equal rates, those whose trials failed earliest in the protocol first
    (never held before lost while held), then those with more trials, then by name."""
    mine = frame[frame["method"] == method]
    stage = mine["outcome"].map(_STAGE_REACHED).fillna(0).rename("stage")
    tally = (
        pd.concat([mine[["object", "outcome"]], stage], axis=1)
        .groupby("object")
        .agg(
            successes=("outcome", lambda o: int((o == "success").sum())),
            trials=("outcome", "size"),
            stage=("stage", "mean"),
        )
    )
    tally["rate"] = tally["successes"] / tally["trials"]
    order = ["rate", "stage", "trials", "object"]
    tally = tally.reset_index().sort_values(order, ascending=[1, 1, 0, 1])
    rows = tally.head(count).itertuples()
    return [(str(r.object), int(r.successes), int(r.trials)) for r in rows]


def write_worst(folder: Path, frame: pd.DataFrame, count: int) -> list[str]:
    """Replays one failed trial of each method's ``count`` worst objects into
    ``folder/worst/`` and returns the report's section (empty for one object or ``count`` 0)."""
    from eval.reports.sheet import write_sheet
    from eval.reports.show import replay

    if count < 1 or frame["object"].nunique() < 2:
        return []
    objects = sorted(frame["object"].unique())
    sheet_names = dict(zip(objects, distinct_names(objects), strict=True))
    lines = ["## The objects each method fails on most", ""]
    lines += ["One failed trial of each, replayed as `graspeval show` does.", ""]
    for method in frame["method"].unique():
        lines += [f"### {method}", ""]
        for name, successes, trials in worst_objects(frame, method, count):
            low, high = wilson_interval(successes, trials)
            rate = f"{successes}/{trials} succeeded [{100 * low:.0f}–{100 * high:.0f} %]"
            failed = frame[
                (frame["method"] == method)
                & (frame["object"] == name)
                & (frame["outcome"] != "success")
            ]
            if failed.empty:
                lines += [f"- {name}: {rate}", ""]
                continue
            trial = int(failed["trial"].iloc[0])
            sheet = folder / "worst" / f"{file_safe(method)}_{file_safe(sheet_names[name])}.png"
            write_sheet(replay(folder, trial, method, fps=1), sheet)
            outcome = failed["outcome"].iloc[0]
            lines += [f"- {name}: {rate}; trial {trial} ({outcome}):", ""]
            lines += [f"![{method} {name}](worst/{sheet.name})", ""]
    return lines
