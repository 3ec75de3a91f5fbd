"""Run outputs: trials.parquet, summary.json, summary.md (the paper's table), a plot, a manifest."""

from __future__ import annotations

from eval.results.files import COLUMNS, trials_frame, write_atomic
from eval.results.manifest import manifest
from eval.results.plots import plot
from eval.results.summary import (
    PAPER_COLUMNS,
    PAPER_TABLE,
    fidelity,
    paper_entry,
    rate_entry,
    summarise,
)
from eval.results.tables import (
    counted_cell,
    markdown,
    params_text,
    percent_cell,
    spread_markdown,
    sweep_markdown,
    value_text,
)

__all__ = [
    "COLUMNS",
    "PAPER_COLUMNS",
    "PAPER_TABLE",
    "counted_cell",
    "fidelity",
    "manifest",
    "markdown",
    "paper_entry",
    "params_text",
    "percent_cell",
    "plot",
    "rate_entry",
    "spread_markdown",
    "summarise",
    "sweep_markdown",
    "trials_frame",
    "value_text",
    "write_atomic",
]
