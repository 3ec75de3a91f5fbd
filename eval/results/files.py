"""Result files written safely (atomic writes with the umask's mode, the rows as a frame) and read
back with an error a user can act on."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pandas as pd

from eval.errors import EvalError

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


def file_safe(name: str) -> str:
    """``name`` (a method such as ``package.module:plan``, an object path) as a file name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def trials_frame(rows: list[dict]) -> pd.DataFrame:
    """The rows as a frame, contract columns first."""
    frame = pd.DataFrame(rows)
    rest = [c for c in frame.columns if c not in COLUMNS]
    return frame[[*COLUMNS, *rest]]


def read_trials(path: Path) -> pd.DataFrame:
    """The rows of a run's or a sweep point's Parquet file.

    Raises:
        EvalError: the file cannot be read as Parquet (damaged, cut short, not Parquet).
    """
    import pyarrow

    try:
        return pd.read_parquet(path)
    except (OSError, pyarrow.ArrowException) as exc:
        raise EvalError(f"{path}: cannot read it as Parquet ({exc})") from None


def read_json(path: Path) -> dict:
    """A run's manifest.json or a sweep's sweep.json.

    Raises:
        EvalError: the file cannot be read or is not a JSON object.
    """
    try:
        content = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise EvalError(f"{path}: cannot read it ({exc})") from None
    if not isinstance(content, dict):
        raise EvalError(f"{path}: not what graspeval writes (a JSON object)")
    return content


# The files whose presence says a folder holds a finished run.
RUN_MARKERS = ("manifest.json", "trials.parquet")
# The file that says a folder holds a sweep (``eval.studies.sweep``).
SWEEP_INDEX = "sweep.json"
# The files that say a folder holds a study (``eval.studies.tune``; no study.db with --storage).
STUDY_MARKERS = ("study.db", "best.json")


def holds(out: Path) -> tuple[str, str] | None:
    """What ``out`` holds ("sweep", "study" or "run") and the file that says so; None for
    none. A sweep is asked first: it writes a trials.parquet too."""
    for kind, markers in (
        ("sweep", (SWEEP_INDEX,)),
        ("study", STUDY_MARKERS),
        ("run", RUN_MARKERS),
    ):
        found = next((name for name in markers if (out / name).exists()), None)
        if found is not None:
            return kind, found
    return None


def refuse_other_kind(out: Path, mine: str, out_flag: str = "--out") -> None:
    """Refuses to write a ``mine`` ("run", "sweep" or "study") into a folder holding another
    kind: their files would mix, and each resumes from its own. ``out_flag`` names where the
    folder came from (the API's argument rather than the CLI's flag).

    Raises:
        EvalError: naming what the folder holds and the file that says so.
    """
    found = holds(out)
    if found is not None and found[0] != mine:
        raise EvalError(
            f"{out} holds a {found[0]} ({found[1]}), not a {mine}; give a new {out_flag}"
        )


# The files a run writes, in the order they are listed.
RUN_FILES = (
    "trials.parquet",
    "summary.json",
    "summary.md",
    "failure_rates.png",
    "failure_rates.svg",
    "manifest.json",
)
# The figures the report of a run draws (``eval.reports.report``), each as PNG and SVG.
RUN_REPORT_FIGURES = ("report_failure_rates", "success_vs_shape")
# The folders a run keeps its rows in while it runs: locally (``eval.execution.journal``) and
# on Ray (``eval.execution.cluster``); a re-run resumes from them, ``--overwrite`` starts afresh.
JOURNAL, SHARDS = "journal", "shards"
RUN_STATE = (JOURNAL, SHARDS)
# What a run, its report and its replays write into its folder (``--overwrite`` removes these).
RUN_OUTPUTS = (
    *RUN_FILES, "report.md", "report.html",
    *(f"{name}.{kind}" for name in RUN_REPORT_FIGURES for kind in ("png", "svg")),
    "show", "worst", *RUN_STATE,
)  # fmt: skip


def missing_folders(folder: Path) -> list[Path]:
    """``folder`` and the folders above it that do not exist, deepest first."""
    return [path for path in (folder, *folder.parents) if not path.exists()]


def file_in_the_way(folder: Path) -> Path | None:
    """The file that ``folder`` is, or that one of the folders above it is; None for none."""
    return next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)


def unfinished(folder: Path) -> str:
    """What to say of a folder without trials.parquet: that there is no such folder, that it is
    a file, or that it holds a stopped run."""
    if not folder.is_dir():
        return " (a file, not a folder)" if folder.exists() else " (no such folder)"
    if (folder / JOURNAL).is_dir():
        return f" (a run stopped part way: the same command with --out {folder} finishes it)"
    return ""


def refuse_finished_run(
    out: Path, overwrite: bool = False, flags: tuple[str, str] = ("--out", "--overwrite")
) -> None:
    """Refuses to write a run into a folder that holds one already (its files, and anything
    beside them such as ``show/`` sheets, would mix with the new run's), unless ``overwrite``
    (``clear_run`` removes that run's outputs once the new one is ready to write). ``flags``
    name the folder's and the overwrite's arguments in the message.

    Raises:
        EvalError: naming the file found; a sweep's or a study's folder, even with
            ``overwrite`` (its points or its study would stay beside the run).
    """
    out_flag, overwrite_flag = flags
    refuse_other_kind(out, "run", out_flag)
    found = [name for name in RUN_MARKERS if (out / name).exists()]
    if found and not overwrite:
        raise EvalError(
            f"{out} already holds a run ({found[0]}); give a new {out_flag}, remove that "
            f"folder, or pass {overwrite_flag}"
        )


def clear_run(out: Path, outputs: tuple[str, ...] = RUN_OUTPUTS) -> None:
    """Removes ``outputs`` (by default everything a run, its report and replays wrote) from
    ``out``; nothing else in the folder."""
    for name in outputs:
        path = out / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


@contextmanager
def unclaimed_on_failure(
    out: Path, written: tuple[str, ...], kept: Callable[[], bool]
) -> Iterator[None]:
    """Where the block fails before it has ``kept`` anything to resume from, removes what it
    wrote into ``out`` (``written``: first the file saying what the folder holds, which it
    claims if absent), or ``out`` itself with the folders above it if they did not exist: a
    command refused part way (no object could be built, a storage that cannot be opened) leaves
    the folder free for the next one."""
    made = missing_folders(out)
    claimed = not (out / written[0]).exists()
    try:
        yield
    except BaseException:
        if claimed and not kept():
            if made:
                shutil.rmtree(made[-1], ignore_errors=True)
            else:
                clear_run(out, written)
        raise
