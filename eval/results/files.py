"""Result files written safely: atomic writes with the umask's mode, and the rows as a frame."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pandas as pd

COLUMNS = ("trial", "object", "pose", "rep", "method", "grasp_kind", "outcome", "seed")


def _umask() -> int:
    """The process's umask (read by setting it, so not from a thread racing a file's creation:
    once per process at first use, before the run's threads start writing)."""
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0)
        os.umask(_UMASK)
    return _UMASK


_UMASK: int | None = None


def write_atomic(path: Path, write) -> None:
    """Writes through a temporary file in the same folder, then renames: never a torn file.

    The file gets the mode a plain ``open`` would give it (0666 less the umask), not the
    temporary file's private 0600.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as tmp:
        temp = Path(tmp.name)
    try:
        write(temp)
        os.chmod(temp, 0o666 & ~_umask())
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)


def trials_frame(rows: list[dict]) -> pd.DataFrame:
    """The rows as a frame, contract columns first."""
    frame = pd.DataFrame(rows)
    rest = [c for c in frame.columns if c not in COLUMNS]
    return frame[[*COLUMNS, *rest]]
