"""The Python API: ``evaluate`` runs the trials of a run and returns its results in memory.

Example:
    >>> import eval
    >>> result = eval.evaluate(objects=("tube",), poses=1, reps=2)
    >>> result.trials.groupby("method")["outcome"].value_counts()
    >>> result.write("runs/tube")  # the files graspeval run writes

Planners are named as on the command line, or passed as functions defined at the top level of
a module (so that worker processes can import them):

    >>> from mylab.planners import antipodal
    >>> eval.evaluate(methods=("denoun", antipodal), objects=("tube",))
"""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

import graspgen
from eval.config import RunConfig
from eval.errors import EvalError, RunConfigError
from eval.execution.dispatch import run_trials, warn_planner_errors
from eval.results import manifest, markdown, plot, summarise, trials_frame, write_atomic
from eval.results.files import (
    JOURNAL,
    RUN_FILES,
    clear_run,
    file_in_the_way,
    refuse_finished_run,
)
from eval.results.manifest import timestamp


@dataclass(frozen=True)
class RunResult:
    """A finished run.

    Attributes:
        config: the run's configuration (planners by name).
        trials: one row per (trial, method); the columns of ``trials.parquet``.
        summary: the content of ``summary.json``.
        manifest: the content of ``manifest.json``.
    """

    config: RunConfig
    trials: pd.DataFrame
    summary: dict
    manifest: dict

    def write(self, out_dir: str | Path, overwrite: bool = False) -> Path:
        """Writes exactly what ``graspeval run`` writes into ``out_dir``; returns the folder.
        Stopped mid-way (Ctrl-C, a full disk), it removes what it wrote; once written, the
        run's journal (``OUT/journal`` of the run's ``out``, its rows kept while it ran, and
        of ``out_dir``) is removed.

        Raises:
            EvalError: ``out_dir`` is or lies under a file, or holds a run already and
                ``overwrite`` is false (with it, that run's outputs, report and replays are
                removed first).
        """
        out = Path(out_dir)
        file = file_in_the_way(out)
        if file is not None:
            raise EvalError(f"out_dir {out}: {file} is a file; give a folder")
        refuse_finished_run(out, overwrite, ("out_dir", "overwrite=True"))
        if overwrite:
            clear_run(out)
        frame, summary = self.trials, self.summary
        record = json.dumps({**self.manifest, "out": str(out)}, indent=2)
        try:
            write_atomic(out / "trials.parquet", lambda p: frame.to_parquet(p, index=False))
            write_atomic(
                out / "summary.json", lambda p: p.write_text(json.dumps(summary, indent=2))
            )
            write_atomic(out / "summary.md", lambda p: p.write_text(markdown(summary)))
            plot(summary, out / "failure_rates.png")
            write_atomic(out / "manifest.json", lambda p: p.write_text(record))
        except BaseException:  # Ctrl-C or a full disk mid-way: no half run that looks whole
            for name in RUN_FILES:
                (out / name).unlink(missing_ok=True)
            raise
        kept_in = {out} | ({Path(self.config.out)} if self.config.out else set())
        for folder in kept_in:  # its rows are all in trials.parquet now
            clear_run(folder, (JOURNAL,))
        return out


def evaluate(config: RunConfig | None = None, **fields: Any) -> RunResult:
    """Runs the trials of ``config`` with ``fields`` (any ``RunConfig`` field) set over it.

    ``methods`` may hold planner functions or objects (bound at a module's top level) beside
    names; a lone string is taken as a one-item tuple for ``objects`` and ``methods``.

    Raises:
        RunConfigError: an unknown field, a value out of range (the message names it), or a
            ``config`` that is no ``RunConfig``.
        graspgen.GraspError, mjcf.ObjectError: a planner or object that cannot be used.
    """
    config = _config(config, fields)
    started = timestamp()
    rows, timer = run_trials(config, out=Path(config.out) if config.out else None)
    frame = trials_frame(rows)
    planner_errors = warn_planner_errors(rows)
    record = manifest(
        config,
        timer.seconds,
        {
            "backend": timer.backend,
            "milestones": timer.milestones.seconds,
            "planners": {m: graspgen.resolve(m).record() for m in config.methods},
            "planner_errors": planner_errors,
            "skipped_objects": timer.skipped,
            "resumed_rows": timer.resumed,
            "started": started,
            "finished": timestamp(),
            "command": sys.argv,
        },
    )
    summary = summarise(frame)
    if timer.skipped:
        summary["skipped_objects"] = timer.skipped
    return RunResult(config, frame, summary, record)


def _config(config: RunConfig | None, fields: dict[str, Any]) -> RunConfig:
    if config is not None and not isinstance(config, RunConfig):
        raise RunConfigError(
            f"config must be an eval.RunConfig, got {type(config).__name__} (give fields as "
            "keywords: evaluate(poses=2), or evaluate(**values) for a dict)"
        )
    known = {f.name for f in dataclasses.fields(RunConfig)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise RunConfigError(f"unknown run field(s) {unknown}; RunConfig has {sorted(known)}")
    for name in ("objects", "methods"):
        value = fields.get(name)
        if isinstance(value, str) or callable(value):
            fields[name] = (value,)
    if "methods" in fields:
        fields["methods"] = tuple(graspgen.planners.name_of(m) for m in fields["methods"])
    return dataclasses.replace(config or RunConfig(), **fields)
