"""A dataset's objects decomposed on every core before a run prepares them: CoACD takes seconds
an object, so a thousand objects one after another would hold the run for most of an hour.

Each worker builds objects through the same ``library.resolve`` a run uses, which leaves the
convex parts in the decomposition cache (keyed by mesh and parameters, written by rename, so two
runs filling it at once each write whole files); the run then loads them from there. An object
that cannot be built comes back as its reason, and the run goes on without it.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed

from eval.config import RunConfig
from eval.progress import progress

# Objects from which a run decomposes in worker processes: for a handful (the five built-ins,
# all cached after a first run), starting the processes costs more than it saves.
DATASET_OBJECTS = 8


def _build(name: str, scale: float | None, mass: float | None, friction: float) -> str | None:
    """Builds (and caches) one object; its reason if it cannot be built."""
    from eval.trial.prepare import skip_reason
    from mjcf import library

    try:
        library.resolve(name, scale=scale, mass=mass, friction=friction)
    except ValueError as exc:  # ObjectError, or MuJoCo or trimesh refusing the mesh
        return skip_reason(name, exc)
    return None


def decompose_in_workers(config: RunConfig) -> dict[str, str]:
    """Decomposes the objects of ``config`` in its workers (0: every core; one progress bar)
    when it names a dataset (more than ``DATASET_OBJECTS``); returns object -> reason for those
    that could not be built."""
    processes = config.workers or os.cpu_count() or 1
    if processes < 2 or len(config.objects) <= DATASET_OBJECTS:
        return {}
    reasons = {}
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(min(processes, len(config.objects)), mp_context=context) as pool:
        futures = {
            pool.submit(_build, name, config.scale, config.mass, config.friction): name
            for name in config.objects
        }
        done = as_completed(futures)
        for future in progress(done, total=len(futures), desc="decomposing", unit="obj"):
            reason = future.result()
            if reason is not None:
                reasons[futures[future]] = reason
    return reasons
