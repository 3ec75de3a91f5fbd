"""manifest.json: what produced a run (config, versions, commit, machine, timings).

Its ``schema`` names the layout (``graspeval.manifest/2``: the planners, planner errors,
command line and start and end times were added to version 1's fields).
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

from eval.threads import worker_threads

SCHEMA = "graspeval.manifest/2"


def manifest(config, timings: dict[str, float], extra: dict | None = None) -> dict:
    """Resolved config, seed, package versions, git commit, machine and stage timings."""
    versions = {}
    for package in (
        "graspeval",
        "mujoco",
        "mujoco-mjx",
        "jax",
        "numpy",
        "scipy",
        "trimesh",
        "coacd",
        "mink",
    ):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "schema": SCHEMA,
        "config": dataclasses.asdict(config),
        "seed": config.seed,
        "versions": versions,
        "git_commit": _git_commit(),
        "installed_from": _installed_from(),
        "machine": machine(),
        "seconds": {k: round(v, 3) for k, v in timings.items()},
        **(extra or {}),
    }


def timestamp() -> str:
    """Now, as a manifest's ``started`` and ``finished`` say it (UTC, to the second)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def machine() -> dict:
    """This machine, as manifests and the benchmarks in ``scripts/`` name it: the platform,
    hardware threads (``cores``), Python, the CPU's model and physical cores where Linux tells
    them, and the thread counts the workers start with."""
    return {
        "platform": platform.platform(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        **_processor(),
        "worker_threads": worker_threads(),
    }


def _processor(cpuinfo: str = "/proc/cpuinfo") -> dict:
    """The CPU's model name and its physical cores (``cores`` counts hardware threads, and two
    threads of one core share its arithmetic), where Linux's ``cpuinfo`` tells them."""
    try:
        text = Path(cpuinfo).read_text()
    except OSError:
        return {}
    entries = [dict(_fields(block)) for block in text.split("\n\n") if block.strip()]
    found = {}
    models = {e["model name"] for e in entries if "model name" in e}
    if models:
        found["cpu"] = "; ".join(sorted(models))
    cores = {(e.get("physical id"), e["core id"]) for e in entries if "core id" in e}
    if cores:
        found["physical_cores"] = len(cores)
    return found


def _fields(block: str):
    for line in block.splitlines():
        name, colon, value = line.partition(":")
        if colon:
            yield name.strip(), value.strip()


def _git_commit() -> str | None:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=5,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() or None


def _installed_from() -> str | None:
    """Where pip installed graspeval from (PEP 610's ``direct_url.json``): with ``pip install
    .`` there is no checkout to ask for a commit, but the source folder or URL is known."""
    try:
        text = metadata.distribution("graspeval").read_text("direct_url.json")
    except metadata.PackageNotFoundError:
        return None
    if not text:
        return None
    described = json.loads(text)
    commit = described.get("vcs_info", {}).get("commit_id")
    return f"{described.get('url')}" + (f"@{commit}" if commit else "")
