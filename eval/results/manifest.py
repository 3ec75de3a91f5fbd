"""manifest.json: what produced a run (config, versions, commit, machine, timings)."""

from __future__ import annotations

import dataclasses
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path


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
        "config": dataclasses.asdict(config),
        "seed": config.seed,
        "versions": versions,
        "git_commit": _git_commit(),
        "machine": {
            "platform": platform.platform(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "seconds": {k: round(v, 3) for k, v in timings.items()},
        **(extra or {}),
    }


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
