"""failure_rates.png: the paper's failure columns per method."""

from __future__ import annotations

from pathlib import Path

from eval.results.files import write_atomic
from eval.results.summary import PAPER_COLUMNS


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
