"""How fast two runs of the same trials went, read from their manifests: for ``graspeval
compare`` (the cpu backend against the mjx backend on one host: the speed-up a researcher
moving to a GPU gets, end to end) and ``scripts/bench_backends.py --runs``.

A run's wall here is its trials' own (the ``physics done`` milestone: from the start of its
trials, objects and backend included, to its last trial simulated; the command's imports and the
writing of its files are left out), over the rows it simulated (not those it resumed). For a
pool of worlds the manifest's backend record adds its figures: world steps a trial step, world
and trial steps a second over the pool's life, the GPU's busy share.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from eval.results.files import read_json

TRIALS_DONE = "physics done"  # the milestone that ends a run's trials (``eval.timer``)
PLANNED = "all trials planned"  # the milestone by which the host had planned every trial
POOL_FIGURES = ("world_steps_per_trial_step", "world_steps_per_second", "gpu_busy")
# The table's columns after each run's rows and trials' wall and rate, in order.
COLUMNS = ("planned_rows_per_second", "world_steps_per_trial_step", "world_steps_per_second",
           "trial_steps_per_second", "gpu_busy")  # fmt: skip
# The machine entries two runs must share to be timed on one host (``eval.results.manifest``).
HOST_FIELDS = ("platform", "cpu", "cores")


def run_speed(folder: Path, rows: pd.DataFrame) -> dict | None:
    """The speed of the run (or sweep) in ``folder`` whose rows are ``rows``; None where its
    manifest is missing or older than the milestones."""
    path = folder / "manifest.json"
    if not path.is_file():
        return None
    manifest = read_json(path)
    milestones = manifest.get("milestones") or {}
    seconds = milestones.get(TRIALS_DONE)
    if not seconds:
        return None
    simulated = _simulated_rows(manifest, rows)
    backend = manifest.get("backend") or {}
    machine = manifest.get("machine") or {}
    planned = milestones.get(PLANNED)
    speed = {
        "backend": backend.get("name") or (manifest.get("config") or {}).get("backend"),
        "host": {field: machine.get(field) for field in HOST_FIELDS},
        "device": backend.get("device_kind") or backend.get("device"),
        "rows": simulated,
        "seconds": seconds,
        "rows_per_second": round(simulated / seconds, 2),
        "planned_rows_per_second": round(simulated / planned, 2) if planned else None,
    }
    speed |= {figure: backend[figure] for figure in POOL_FIGURES if figure in backend}
    if backend.get("pool_seconds"):
        speed["trial_steps_per_second"] = round(backend["trial_steps"] / backend["pool_seconds"])
    return speed


def _simulated_rows(manifest: dict, rows: pd.DataFrame) -> int:
    """The rows the run simulated: a run's rows less those it resumed; a sweep's rows of the
    points it ran (not those written before it), less those they resumed."""
    if "points" not in manifest or "point" not in rows:
        return len(rows) - int(manifest.get("resumed_rows") or 0)
    ran = manifest["points"]
    mine = int(rows["point"].isin([point["point"] for point in ran]).sum())
    return mine - sum(int(point.get("resumed_rows") or 0) for point in ran)


def compare_speed(a: dict | None, b: dict | None) -> dict | None:
    """B's rows a second against A's, and whether the two ran on one kind of host (the same
    platform, CPU and cores: a ratio across hosts is not a backend's alone); None unless both
    runs have a speed."""
    if a is None or b is None:
        return None
    return {
        "a": a,
        "b": b,
        "b_over_a": round(b["rows_per_second"] / a["rows_per_second"], 2),
        "same_host": a["host"] == b["host"],
    }


def speed_markdown(speed: dict) -> list[str]:
    """The speeds as Markdown lines: a table of the two runs and the ratio."""
    lines = [
        "| run | backend | device | rows | trials' wall (s) | rows/s | planned rows/s | "
        "world / trial steps | world steps/s | trial steps/s | GPU busy |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for side in "ab":
        run = speed[side]
        cells = [run.get(column) for column in COLUMNS]
        lines.append(
            f"| {side.upper()} | {run['backend']} | {run['device'] or ''} | {run['rows']} | "
            f"{run['seconds']:.1f} | {run['rows_per_second']:.1f} | "
            + " | ".join("" if cell is None else f"{cell:,}" for cell in cells)
            + " |"
        )
    host = speed["a"]["host"]
    where = (
        f"on one kind of host ({host['cpu']}, {host['cores']} cores)"
        if speed["same_host"]
        else "on different hosts: not the backends' ratio alone"
    )
    return [*lines, "", f"B simulated {speed['b_over_a']}x A's rows a second, {where}."]
