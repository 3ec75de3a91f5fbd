"""``graspeval report DIR``: Markdown and self-contained HTML from a run, sweep or study folder.

A run: its summary (ours beside the paper's, paired tests) and the failure figure. A sweep:
its table per point, the spread over the points, each point's own summary (points are never
pooled: every point ran the same trials), failure rate against each swept field (lines) and
two (heatmap). A study (``tune``): ``eval.reports.study``. Trial sheets that ``show`` wrote
(``DIR/show/*.png``) close the report. Every figure is written as PNG and SVG beside the
report; the HTML inlines the PNGs.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path

import pandas as pd

from eval.errors import ReportError
from eval.reports.shapes import shape_figure
from eval.reports.study import study_report
from eval.reports.worst import write_worst
from eval.results import markdown, spread_markdown, summarise, sweep_markdown
from eval.results.files import (
    RUN_REPORT_FIGURES,
    SWEEP_INDEX,
    file_safe,
    holds,
    read_json,
    read_trials,
    unfinished,
)
from eval.results.plots import (
    MARKERS,
    axis_label,
    encoded,
    error_bars,
    failure_figure,
    pyplot,
)
from eval.results.stats import wilson_interval
from eval.results.tables import point_label


def _failure(frame: pd.DataFrame) -> pd.Series:
    return frame["outcome"] != "success"


def _axis_values(values: pd.Index) -> tuple[list, bool]:
    """The swept values as x positions: numbers where they are numbers, else categories."""
    numeric = pd.to_numeric(pd.Series(values), errors="coerce")
    if numeric.notna().all():
        return numeric.tolist(), True
    return list(range(len(values))), False


def _method_line(ax, part: pd.DataFrame, name: str, index: int, methods: int) -> set[int]:
    """One method's failure rate against ``name``; returns the trial counts of its points."""
    stats = part.assign(failed=_failure(part)).groupby(name)["failed"].agg(["sum", "count"])
    x, numeric = _axis_values(stats.index)
    shift = (max(x) - min(x) or 1.0) * 0.012 * (index - (methods - 1) / 2)
    rate = 100 * stats["sum"] / stats["count"]
    bounds = [wilson_interval(int(k), int(n)) for k, n in zip(stats["sum"], stats["count"],
                                                              strict=True)]  # fmt: skip
    ax.errorbar(
        [v + shift for v in x], rate, yerr=error_bars(rate, bounds), capsize=3,
        label=part["method"].iloc[0],
        marker=MARKERS[index % len(MARKERS)], linestyle="-" if index % 2 == 0 else "--",
    )  # fmt: skip
    if not numeric:
        ax.set_xticks(x, [str(v) for v in stats.index])
    return set(stats["count"].tolist())


def line_plots(frame: pd.DataFrame, swept: list[str]) -> dict[str, dict[str, bytes]]:
    """Failure rate (Wilson intervals) against each swept field, a line and marker per method,
    the methods set a little apart so that none hides another."""
    plt = pyplot()
    figures = {}
    methods = list(dict.fromkeys(frame["method"]))
    for name in swept:
        fig, ax = plt.subplots(figsize=(5.5, 3.4))
        counts: set[int] = set()
        for index, method in enumerate(methods):
            part = frame[frame["method"] == method]
            counts |= _method_line(ax, part, name, index, len(methods))
        ax.set_xlabel(axis_label(name))
        ax.set_ylabel("failure rate (%)")
        ax.set_ylim(-4, 104)  # markers at 0 % and 100 % stay in view
        n = ", ".join(map(str, sorted(counts)))
        others = [other for other in swept if other != name]
        pooled = f"\npooled over {', '.join(others)} (see the heatmap)" if others else ""
        ax.set_title(f"Failure rate against {name}; n = {n} trials a value and method{pooled}",
                     fontsize=9)  # fmt: skip
        ax.legend(fontsize=8)
        fig.tight_layout()
        figures[f"failure_vs_{name}"] = encoded(fig)
    return figures


def heatmaps(frame: pd.DataFrame, swept: list[str]) -> dict[str, dict[str, bytes]]:
    """Failure rate over the first two swept fields, one heatmap per method."""
    if len(swept) < 2:
        return {}
    plt = pyplot()
    a, b = swept[:2]
    figures = {}
    for method, part in frame.groupby("method", sort=False):
        table = part.assign(failed=_failure(part)).pivot_table(
            index=a, columns=b, values="failed", aggfunc="mean"
        )
        fig, ax = plt.subplots(figsize=(5, 3.6))
        image = ax.imshow(100 * table.values, vmin=0, vmax=100, cmap="magma_r", aspect="auto")
        ax.set_xticks(range(len(table.columns)), [str(c) for c in table.columns])
        ax.set_yticks(range(len(table.index)), [str(i) for i in table.index])
        ax.set_xlabel(axis_label(b))
        ax.set_ylabel(axis_label(a))
        for (i, j), value in pd.DataFrame(table.values).stack().items():
            ax.text(j, i, f"{100 * value:.0f}", ha="center", va="center", color="tab:blue")
        ax.set_title(f"{method}: failure rate (%)")
        fig.colorbar(image, ax=ax, label="failure rate (%)")
        fig.tight_layout()
        figures[f"heatmap_{file_safe(method)}"] = encoded(fig)
    return figures


def _demoted(text: str) -> str:
    """A summary's Markdown one heading level down, to sit under a point's heading."""
    return re.sub(r"^(#+) ", lambda m: "#" * (len(m.group(1)) + 2) + " ", text, flags=re.M)


def _points_sections(frame: pd.DataFrame, swept: list[str]) -> list[str]:
    sections = ["## Each point", "", "Every point ran the same trials; no table pools them.", ""]
    for point, part in frame.groupby("point", sort=True):
        label = point_label(part, swept)
        sections += [f"### Point {point}: {label}", "", _demoted(markdown(summarise(part)))]
    return sections


def build_report(folder: Path, worst: int = 3) -> tuple[Path, Path]:
    """Writes report.md (with PNG and SVG figures beside it) and report.html (the PNGs
    inlined) into ``folder``; for a run over several objects, the sheets of each method's
    ``worst`` objects (``worst/``)."""
    if (held := holds(folder)) is not None and held[0] == "study":
        sections, figures = study_report(folder)
        header = ["# graspeval report", "", f"Source: `{folder}`.", ""]
        return _write(folder, [*header, *sections], figures, [])
    trials = folder / "trials.parquet"
    if not trials.is_file():
        raise ReportError(
            f"{folder}: no trials.parquet{unfinished(folder)}; give a folder written by run, "
            "sweep or tune"
        )
    frame = read_trials(trials)
    sweep = folder / SWEEP_INDEX
    swept = list(read_json(sweep)["grid"]) if sweep.is_file() else []
    sections = ["# graspeval report", "", f"Source: `{folder}`, {len(frame)} rows.", ""]
    if swept:
        sections += ["## Sweep", "", sweep_markdown(frame, swept)]
        sections += ["## Spread over the sweep", "", spread_markdown(frame, swept)]
        figures = {**line_plots(frame, swept), **heatmaps(frame, swept)}
        after = _points_sections(frame, swept)
    else:
        summary = summarise(frame)
        sections += [markdown(summary).replace("# Failure rates", "## Failure rates", 1)]
        failure, shape = RUN_REPORT_FIGURES  # the names --overwrite clears
        figures = {failure: encoded(failure_figure(summary))}
        if len(summary.get("objects", {})) > 1:
            figures[shape] = encoded(shape_figure(summary["objects"]))
        after = write_worst(folder, frame, worst)
    return _write(folder, sections, figures, after)


def _write(
    folder: Path, sections: list[str], figures: dict[str, dict[str, bytes]], after: list[str]
) -> tuple[Path, Path]:
    """Writes the figures, then report.md and report.html: ``sections``, the figures,
    ``after`` and the sheets ``show`` wrote."""
    for name, files in figures.items():
        for kind, data in files.items():
            (folder / f"{name}.{kind}").write_bytes(data)
        sections += [f"![{name}]({name}.png)", ""]
    sections += after
    examples = sorted((folder / "show").glob("*.png")) if (folder / "show").is_dir() else []
    if examples:
        sections += ["## Trials replayed by `graspeval show`", ""]
    sections += [f"![{example.stem}](show/{example.name})\n" for example in examples]
    text = "\n".join(sections)
    md_path = folder / "report.md"
    md_path.write_text(text)
    html_path = folder / "report.html"
    html_path.write_text(_html(text, folder))
    return md_path, html_path


def _html(text: str, folder: Path) -> str:
    """A self-contained page: the Markdown through a Markdown library, images as data URIs."""
    import markdown as markdown_lib

    body = markdown_lib.markdown(text, extensions=["tables"])

    def inline(match: re.Match) -> str:
        data = base64.b64encode((folder / match.group(1)).read_bytes()).decode()
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', inline, body)
    style = (
        "body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}"
    )
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><style>{style}</style></head>"
        f"<body>{body}</body></html>"
    )
