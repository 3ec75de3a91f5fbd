"""Progress bars that read well on a terminal and in a log file.

On a terminal: tqdm's bar, redrawn in place. Where stderr is a file or a pipe (a batch job's
log), redrawing would fill it with carriage returns and cursor moves: there a bar writes one
plain line at most every ``LOG_INTERVAL`` seconds, and at its end.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable

from tqdm import tqdm

LOG_INTERVAL = 10.0  # s between a log's progress lines
_LOG_FORMAT = "{desc}: {n_fmt}/{total_fmt} {unit} [{elapsed} elapsed, {remaining} left]{postfix}"


def progress(
    iterable: Iterable | None = None, *, total: int | None = None, desc: str, unit: str,
    enabled: bool = True, leave: bool = True,
) -> tqdm:  # fmt: skip
    """A bar over ``iterable`` (or ``total`` steps, updated by hand); ``enabled`` false shows
    nothing (a worker process, whose bar would interleave with the run's)."""
    if sys.stderr.isatty():
        return tqdm(iterable, total=total, desc=desc, unit=unit, disable=not enabled, leave=leave)
    return tqdm(
        iterable, total=total, desc=desc, unit=unit, disable=not enabled, leave=True,
        mininterval=LOG_INTERVAL, bar_format=_LOG_FORMAT, ascii=True,
    )  # fmt: skip
