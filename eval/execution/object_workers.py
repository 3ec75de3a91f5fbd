"""A dataset's objects built on every core before a run compiles their scenes: CoACD takes
seconds an object and the resting-pose analysis tens of milliseconds, so a thousand objects one
after another would hold the run for most of an hour cold, and minutes warm.

Each worker builds objects through the same ``object_parts`` a run uses, which leaves the
convex parts and resting poses in their disk caches (keyed by mesh, hulls and parameters,
written by rename, so two runs filling them at once each write whole files), and sends the
parts back; the run only compiles each object's scene. An object that cannot be built comes
back as its reason, and the run goes on without it.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TypeVar

from eval.config import RunConfig
from eval.progress import progress
from eval.trial.objects import ObjectParts, object_parts, skip_reason

# Objects from which a run builds them in worker processes: for a handful (the five built-ins,
# all cached after a first run), starting the processes costs more than it saves.
DATASET_OBJECTS = 8

Result = TypeVar("Result")


def in_workers(
    work: Callable[[str], Result], items: list[str], processes: int
) -> Iterator[tuple[str, Result]]:
    """``(item, work(item))`` for each of ``items``, computed in ``processes`` fresh processes
    (``work`` must pickle: a module-level function or a partial of one), in the order they
    finish, under one progress bar."""
    if not items:
        return
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(min(processes, len(items)), mp_context=context)
    try:
        futures = {pool.submit(work, item): item for item in items}
        done = as_completed(futures)
        for future in progress(done, total=len(futures), desc="objects", unit="obj"):
            yield futures[future], future.result()
    finally:  # stopped early (Ctrl-C, an error): the objects not yet started are not built
        pool.shutdown(cancel_futures=True)


def _build(name: str, config: RunConfig) -> ObjectParts | str:
    """One object's parts, or the reason it cannot be built."""
    try:
        return object_parts(name, config)
    except ValueError as exc:  # ObjectError, or MuJoCo or trimesh refusing the mesh
        return skip_reason(name, exc)


def build_in_workers(config: RunConfig) -> tuple[dict[str, ObjectParts], dict[str, str]]:
    """The parts of the objects of ``config``, built in its workers (0: every core; one
    progress bar) when it names a dataset (more than ``DATASET_OBJECTS``; else nothing), and
    object -> reason for those that could not be built."""
    processes = config.workers or os.cpu_count() or 1
    if processes < 2 or len(config.objects) <= DATASET_OBJECTS:
        return {}, {}
    parts, reasons = {}, {}
    build = functools.partial(_build, config=config)
    for name, result in in_workers(build, list(config.objects), processes):
        if isinstance(result, str):
            reasons[name] = result
        else:
            parts[name] = result
    return parts, reasons
