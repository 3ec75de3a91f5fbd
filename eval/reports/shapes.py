"""The report's shape figure: each method's success against the objects' shape features
(``mjcf.features``), per object or, for a dataset, pooled in bins of objects."""

from __future__ import annotations

import numpy as np

from eval.results.plots import MARKERS, error_bars, pyplot
from eval.results.stats import wilson_interval
from mjcf.features import FEATURES

# Objects from which the shape figure pools them into bins of each feature: with one or two
# trials an object, each object's own rate is 0 or 100 % and its interval spans nearly all.
POOLED_OBJECTS = 50
FEATURE_BINS = 8


def shape_figure(objects: dict[str, dict]):
    """Each method's success per object (Wilson intervals) against each shape feature; over
    ``POOLED_OBJECTS`` objects, the trials pooled in bins of equal object count (Wilson
    intervals of the pooled counts) drawn over the objects' faint points."""
    plt = pyplot()
    units = {"size": "m", "mass": "kg"}
    methods = list(dict.fromkeys(m for entry in objects.values() for m in entry["success"]))
    fig, axes = plt.subplots(2, 3, figsize=(10, 5.6), sharey=True)
    crowded = len(objects) > 20  # faint bars, or a hundred intervals hide the points
    pooled = len(objects) > POOLED_OBJECTS
    bars = {"elinewidth": 0.5, "capsize": 0, "ecolor": "0.75"} if crowded else {"capsize": 2}
    for ax, feature in zip(axes.ravel(), FEATURES, strict=True):
        for index, method in enumerate(methods):
            points = [
                (entry["shape"][feature], entry["success"][method])
                for entry in objects.values()
                if entry["shape"][feature] is not None and method in entry["success"]
            ]
            if not points:
                continue
            marker, colour = MARKERS[index % len(MARKERS)], f"C{index}"
            rate = [100 * success["rate"] for _, success in points]
            bounds = [success["wilson95"] for _, success in points]
            ax.errorbar(
                [value for value, _ in points], rate,
                yerr=None if pooled else error_bars(rate, bounds),
                alpha=0.15 if pooled else 0.8, fmt=marker, markersize=3 if pooled else 6,
                color=colour, label=None if pooled else method, **bars,
            )  # fmt: skip
            if pooled:
                x, rate, bounds = _pooled_bins(points)
                ax.errorbar(
                    x, rate, yerr=error_bars(rate, bounds), fmt=f"{marker}-", capsize=3,
                    color=colour, label=f"{method} (pooled)",
                )  # fmt: skip
        ax.set_xlabel(f"{feature} ({units[feature]})" if feature in units else feature)
        ax.set_ylim(-4, 104)
    for ax in axes[:, 0]:
        ax.set_ylabel("success (%)")
    axes[0, 0].legend(fontsize=7)
    how = f"trials pooled in {FEATURE_BINS} bins of objects" if pooled else "per object"
    fig.suptitle(f"Success against object shape (mjcf/features.py), {how}, Wilson 95 %")
    fig.tight_layout()
    return fig


def _pooled_bins(points: list[tuple[float, dict]]) -> tuple[list, list, list]:
    """The objects in up to ``FEATURE_BINS`` bins of equal count by the feature (objects of
    equal value in one bin): each bin's mean feature, pooled success rate (%) and interval."""
    points = sorted(points, key=lambda point: point[0])
    values = np.array([value for value, _ in points], dtype=float)
    cuts = np.unique(np.quantile(values, np.linspace(0, 1, FEATURE_BINS + 1))[1:-1])
    bins = np.searchsorted(cuts, values, side="right")
    x, rate, bounds = [], [], []
    for number in np.unique(bins):
        members = [success for (_, success), b in zip(points, bins, strict=True) if b == number]
        hits, n = sum(m["count"] for m in members), sum(m["n"] for m in members)
        x.append(float(values[bins == number].mean()))
        rate.append(100 * hits / n if n else 0.0)
        bounds.append(list(wilson_interval(hits, n)))
    return x, rate, bounds
