"""``graspeval report DIR``: Markdown and self-contained HTML from a run or sweep folder.

Tables with n and Wilson 95 % intervals beside the paper's, failure rate against each swept
field (lines) and against two (heatmap), per-object and per-pose breakdowns, and example trial
images when ``show`` has written any (``DIR/show/*.png``).
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import pandas as pd

from eval.errors import ReportError
from eval.results import markdown, spread_markdown, summarise, sweep_markdown
from eval.results.stats import wilson_interval


def _figure_png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    return buffer.getvalue()


def _failure(frame: pd.DataFrame) -> pd.Series:
    return frame["outcome"] != "success"


def line_plots(frame: pd.DataFrame, swept: list[str]) -> dict[str, bytes]:
    """Failure rate (with Wilson intervals) against each swept field, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = {}
    for name in swept:
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for method, part in frame.groupby("method"):
            stats = part.assign(failed=_failure(part)).groupby(name)["failed"].agg(["sum", "count"])
            bounds = [
                wilson_interval(int(s), int(n))
                for s, n in zip(stats["sum"], stats["count"], strict=True)
            ]
            rate = stats["sum"] / stats["count"]
            # a Wilson bound can sit a rounding error past the rate (0/n, n/n): never below 0
            low = [max(0.0, r - b[0]) for r, b in zip(rate, bounds, strict=True)]
            high = [max(0.0, b[1] - r) for r, b in zip(rate, bounds, strict=True)]
            ax.errorbar(
                stats.index.astype(str), rate, yerr=[low, high], marker="o", capsize=3, label=method
            )
        ax.set_xlabel(name)
        ax.set_ylabel("failure rate")
        ax.set_ylim(0, 1)
        ax.legend()
        fig.tight_layout()
        figures[f"failure_vs_{name}"] = _figure_png(fig)
        plt.close(fig)
    return figures


def heatmaps(frame: pd.DataFrame, swept: list[str]) -> dict[str, bytes]:
    """Failure rate over the first two swept fields, one heatmap per method."""
    if len(swept) < 2:
        return {}
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = swept[:2]
    figures = {}
    for method, part in frame.groupby("method"):
        table = part.assign(failed=_failure(part)).pivot_table(
            index=a, columns=b, values="failed", aggfunc="mean"
        )
        fig, ax = plt.subplots(figsize=(5, 3.6))
        image = ax.imshow(table.values, vmin=0, vmax=1, cmap="magma_r", aspect="auto")
        ax.set_xticks(range(len(table.columns)), [str(c) for c in table.columns])
        ax.set_yticks(range(len(table.index)), [str(i) for i in table.index])
        ax.set_xlabel(b)
        ax.set_ylabel(a)
        for (i, j), value in pd.DataFrame(table.values).stack().items():
            ax.text(j, i, f"{value:.2f}", ha="center", va="center", color="tab:blue")
        ax.set_title(f"{method}: failure rate")
        fig.colorbar(image, ax=ax)
        fig.tight_layout()
        figures[f"heatmap_{method}"] = _figure_png(fig)
        plt.close(fig)
    return figures


def build_report(folder: Path) -> tuple[Path, Path]:
    """Writes report.md (with PNGs beside it) and report.html (images inlined) into ``folder``."""
    trials = folder / "trials.parquet"
    if not trials.is_file():
        raise ReportError(f"{folder}: no trials.parquet; give a folder written by run or sweep")
    frame = pd.read_parquet(trials)
    sweep = folder / "sweep.json"
    swept = list(json.loads(sweep.read_text())["grid"]) if sweep.is_file() else []
    sections = ["# graspeval report", "", f"Source: `{folder}`, {len(frame)} rows.", ""]
    if swept:
        sections += ["## Sweep", "", sweep_markdown(frame, swept)]
        sections += ["## Spread over the sweep", "", spread_markdown(frame, swept)]
    sections += [markdown(summarise(frame)).replace("# Failure rates", "## Overall")]
    figures = {**line_plots(frame, swept), **heatmaps(frame, swept)}
    examples = sorted((folder / "show").glob("*.png")) if (folder / "show").is_dir() else []
    for name, png in figures.items():
        (folder / f"{name}.png").write_bytes(png)
        sections += [f"![{name}]({name}.png)", ""]
    for example in examples:
        sections += [f"![{example.stem}](show/{example.name})", ""]
    text = "\n".join(sections)
    md_path = folder / "report.md"
    md_path.write_text(text)
    images = {**figures, **{f"show/{p.name}": p.read_bytes() for p in examples}}
    html_path = folder / "report.html"
    html_path.write_text(_html(text, images))
    return md_path, html_path


def _html(text: str, images: dict[str, bytes]) -> str:
    """A self-contained page: Markdown tables as HTML tables, images as data URIs."""
    body, table = [], []

    def flush_table() -> None:
        if not table:
            return
        rows = [r for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
        cells = [[html.escape(c.strip()) for c in r.strip().strip("|").split("|")] for r in rows]
        head = "".join(f"<th>{c}</th>" for c in cells[0])
        rest = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in cells[1:])
        body.append(f"<table><tr>{head}</tr>{rest}</table>")
        table.clear()

    for line in text.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        if line.startswith("!["):
            name = line[line.index("(") + 1 : -1].removesuffix(".png")
            key = name if name in images else f"{name}.png"
            data = base64.b64encode(images[key]).decode()
            body.append(f'<img alt="{html.escape(name)}" src="data:image/png;base64,{data}">')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.strip():
            body.append(f"<p>{html.escape(line)}</p>")
    flush_table()
    style = (
        "body{font-family:sans-serif;max-width:960px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}img{max-width:100%}"
    )
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><style>{style}</style></head>"
        f"<body>{''.join(body)}</body></html>"
    )
