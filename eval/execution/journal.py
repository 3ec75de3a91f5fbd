"""Rows of a run kept on disk as they come (``OUT/journal/``), so that a run stopped part way
(Ctrl-C, a lost machine) resumes: the same command again runs only the trials it has no rows
for. The journal is the run's, by its identity (``RunConfig.identity``): another config's
rows are refused, never mixed in."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pandas as pd

from eval.config import RunConfig, changed_fields
from eval.errors import RunConfigError
from eval.results.files import read_trials, trials_frame, write_atomic
from eval.trial.sampling import TrialSpec


def claim(folder: Path, config: RunConfig, holds: str, record: bool = True) -> None:
    """Records in ``folder/config.json`` which run the files there (``holds``: what they are)
    belong to (``record`` false: only checks), or refuses a folder of another run's: resuming
    it would mix two runs' rows.

    Raises:
        RunConfigError: the folder is another config's.
    """
    index = folder / "config.json"
    described = config.identity()
    if not index.exists():
        if record:
            write_atomic(index, lambda p: p.write_text(json.dumps(described, indent=2)))
    elif (stored := json.loads(index.read_text())) != described:
        raise RunConfigError(
            f"{folder} holds {holds} of a run of another config (it differs in "
            f"{', '.join(changed_fields(stored, described))}); give a new --out, or pass "
            "--overwrite to start this one afresh"
        )


class RowJournal:
    """The rows of one run in ``folder``, written a file at a time.

    Args:
        folder: where the files go (``OUT/journal``).
        config: the run's config; a folder holding another config's rows is refused.
        every_rows: rows buffered before a file is written.
        every_seconds: seconds after which a file is written however few rows wait.
    """

    def __init__(
        self,
        folder: Path,
        config: RunConfig,
        every_rows: int = 1000,
        every_seconds: float = 30.0,
    ) -> None:
        self.folder = folder
        self.every_rows = every_rows
        self.every_seconds = every_seconds
        self._waiting: list[dict] = []
        self._written = time.monotonic()
        self._lock = threading.Lock()  # rows come from the simulation thread, a stop's flush not
        self._config = config
        # checked now, recorded with the first rows: a run refused or stopped before any leaves
        # no folder behind
        claim(folder, config, "the rows", record=False)
        self._files = len(list(folder.glob("*.parquet")))

    def resume(self, trials: list[TrialSpec], methods: int) -> tuple[list[dict], list[TrialSpec]]:
        """The journal's rows of those of ``trials`` it holds whole (a row for each of the
        ``methods``), and the trials left to run (in their order)."""
        files = sorted(self.folder.glob("*.parquet"))
        if not files:
            return [], list(trials)
        rows = pd.concat([read_trials(f) for f in files], ignore_index=True)
        rows = rows.drop_duplicates(["trial", "object", "seed", "method"])  # a trial run twice
        wanted = {(t.trial, t.object, t.seed): t for t in trials}
        keys = [(int(t), str(o), int(s)) for t, o, s in rows[["trial", "object", "seed"]].values]
        # a row of another draw (the run skipped other objects then) is not this run's trial
        methods_of: dict[tuple, set] = {}
        for key, method in zip(keys, rows["method"], strict=True):
            if key in wanted:
                methods_of.setdefault(key, set()).add(method)
        whole = {key for key, done in methods_of.items() if len(done) == methods}
        kept = rows[[key in whole for key in keys]]
        return kept.to_dict("records"), [t for key, t in wanted.items() if key not in whole]

    def add(self, rows: list[dict]) -> None:
        """Rows just made: written once enough have come, or enough time has passed."""
        with self._lock:
            self._waiting += rows
            late = time.monotonic() - self._written >= self.every_seconds
            if len(self._waiting) >= self.every_rows or (late and self._waiting):
                self._write()

    def flush(self) -> None:
        """Writes the rows waiting (a no-op when none are)."""
        with self._lock:
            self._write()

    def _write(self) -> None:
        if not self._waiting:
            return
        if not self._files:
            claim(self.folder, self._config, "the rows")
        frame = trials_frame(self._waiting)
        path = self.folder / f"{self._files:06d}.parquet"
        write_atomic(path, lambda p: frame.to_parquet(p, index=False))
        self._files += 1
        self._waiting = []
        self._written = time.monotonic()
