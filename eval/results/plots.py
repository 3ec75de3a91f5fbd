"""failure_rates.png and .svg: the paper's failure columns per method, ours beside the paper's."""

from __future__ import annotations

from pathlib import Path

from eval.results.files import write_atomic
from eval.results.summary import PAPER_COLUMNS, paper_entry


def pyplot():
    """matplotlib's pyplot without a display, SVG text kept as text (editable, searchable)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams["svg.fonttype"] = "none"
    return plt


MARKERS = ("o", "s", "^", "D", "v", "P")  # one a method, in order


# Units of the run fields a sweep or study may vary, for the axes (fields not named have none).
UNITS = {"h": "m", "friction": "μ", "close_effort": "share of TORQUE_MAX",
         "hold_force": "share of TORQUE_MAX", "camera_jitter": "mm, deg"}  # fmt: skip
UNITS |= {f"crop_{axis}_{end}": "m" for axis in "xyz" for end in ("min", "max")}


def axis_label(field: str) -> str:
    """A run field's name as an axis label, with its unit where it has one."""
    return f"{field} ({UNITS[field]})" if field in UNITS else field


def encoded(fig) -> dict[str, bytes]:
    """The figure as PNG and SVG bytes (a report writes both, and inlines the PNG)."""
    import io

    files = {}
    for kind in ("png", "svg"):
        buffer = io.BytesIO()
        fig.savefig(buffer, format=kind, dpi=90)
        files[kind] = buffer.getvalue()
    pyplot().close(fig)
    return files


def error_bars(rates, bounds) -> list[list[float]]:
    """Error bar lengths (percent) below and above each rate from its Wilson bounds (0-1): a
    bound can sit a rounding error past the rate (0/n, n/n), so never below 0."""
    low = [max(0.0, r - 100 * b[0]) for r, b in zip(rates, bounds, strict=True)]
    high = [max(0.0, 100 * b[1] - r) for r, b in zip(rates, bounds, strict=True)]
    return [low, high]


def _bars(ax, x, entry: dict, width: float, **style) -> None:
    """One method's paper columns as bars with their Wilson intervals (never below 0)."""
    cols = entry["paper_columns"]
    rates = [100 * cols[c]["rate"] for c in PAPER_COLUMNS]
    bounds = [cols[c]["wilson95"] for c in PAPER_COLUMNS]
    ax.bar(x, rates, width, yerr=error_bars(rates, bounds), capsize=3, **style)


def failure_figure(summary: dict):
    """The figure: per paper column, a bar per method (ours solid, the paper's hatched)."""
    import numpy as np

    plt = pyplot()

    bars = []  # (label, entry, style)
    for i, (method, entry) in enumerate(summary["methods"].items()):
        colour = f"C{i}"
        bars.append((f"{method}, ours (n={entry['n']})", entry, {"color": colour}))
        paper = paper_entry(method)
        if paper is not None:
            style = {"color": "white", "edgecolor": colour, "hatch": "///"}
            bars.append((f"{method}, the paper (n={paper['n']}, real)", paper, style))
    width = 0.8 / len(bars)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for i, (label, entry, style) in enumerate(bars):
        x = np.arange(len(PAPER_COLUMNS)) + (i - (len(bars) - 1) / 2) * width
        _bars(ax, x, entry, width, label=label, **style)
    ax.set_xticks(np.arange(len(PAPER_COLUMNS)), list(PAPER_COLUMNS))
    ax.set_ylabel("% of trials")
    ax.set_ylim(0, 100)
    ax.set_title("Failure rates with Wilson 95 % intervals")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot(summary: dict, path: Path) -> None:
    """Writes the failure figure to ``path`` (PNG) and beside it as SVG."""
    plt = pyplot()
    fig = failure_figure(summary)
    write_atomic(path, lambda p: fig.savefig(p, format="png", dpi=100))
    write_atomic(path.with_suffix(".svg"), lambda p: fig.savefig(p, format="svg"))
    plt.close(fig)
