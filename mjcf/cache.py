"""The disk cache of slow per-object results, shared by every run on the machine."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def cache_dir(kind: str = "hulls") -> Path:
    """Where results of ``kind`` (``hulls``: decompositions, ``poses``: resting poses) are
    cached: $GRASPEVAL_CACHE, else ~/.cache/graspeval."""
    root = os.environ.get("GRASPEVAL_CACHE") or Path.home() / ".cache" / "graspeval"
    return Path(root) / kind


def write_cached(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes ``arrays`` to the cache file ``path`` by rename: two runs filling the cache at
    once each leave a whole file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as tmp:
        np.savez(tmp, **arrays)
    os.replace(tmp.name, path)
