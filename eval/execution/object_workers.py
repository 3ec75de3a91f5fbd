"""A dataset's objects built on every core before a run compiles their scenes: CoACD takes
seconds an object and the resting-pose analysis tens of milliseconds, so a thousand objects one
after another would hold the run for most of an hour cold, and minutes warm.

Each worker builds objects through the same ``object_parts`` a run uses, which leaves the
convex parts and resting poses in their disk caches (keyed by mesh, hulls and parameters,
written by rename, so two runs filling them at once each write whole files), and sends the
parts back; the run only compiles each object's scene. An object that cannot be built comes
back as its reason, and the run goes on without it; so does one whose process dies building it
(the out-of-memory killer), built again alone first.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
from collections.abc import Callable, Iterator
from typing import TypeVar

from tqdm import tqdm

from eval.config import RunConfig
from eval.execution.solo import Death, SoloWorker
from eval.execution.whereabouts import WatchedPool, Whereabouts
from eval.execution.worker_deaths import start_death
from eval.progress import progress
from eval.trial.objects import ObjectParts, object_parts, skip_reason

# Objects from which a run builds them in worker processes: for a handful (the five built-ins,
# all cached after a first run), starting the processes costs more than it saves.
DATASET_OBJECTS = 8

Result = TypeVar("Result")


def in_workers(
    work: Callable[[str], Result],
    items: list[str],
    processes: int,
    died: Callable[[str, str], Result],
) -> Iterator[tuple[str, Result]]:
    """``(item, work(item))`` for each of ``items``, computed in ``processes`` fresh processes
    (``work`` must pickle: a module-level function or a partial of one), in the order they
    finish, under one progress bar.

    A process that dies (the out-of-memory killer, a crash) takes its pool with it: the items it
    and the others were building are built again alone, ``died(item, signal)`` where that process
    dies too, and the rest in a new pool.
    """
    if not items:
        return
    left = list(items)
    solo = SoloWorker(_keep, (), _marked)
    bar = progress(total=len(items), desc="objects", unit="obj")
    try:
        while left:
            where: dict[int, tuple[int, str]] = {}
            finished: set[int] = set()
            tasks = {index: (item,) for index, item in enumerate(left)}
            pool = WatchedPool(functools.partial(_marked, work), tasks, processes, _keep, (), where)
            with contextlib.closing(pool) as done:
                for index, result in done:
                    finished.add(index)
                    bar.update()
                    yield left[index], result
            if len(finished) == len(left):
                return
            suspects = [index for index in where if index not in finished]
            if not suspects and not finished:
                raise start_death("object")
            tqdm.write(
                f"graspeval: a worker process died with {len(suspects)} object(s) under way: "
                "each is built again alone, the others in a new pool",
                file=sys.stderr,
            )
            for index in suspects:
                result = solo.run(work, index, left[index])
                bar.update()
                yield (
                    left[index],
                    died(left[index], result.cause) if isinstance(result, Death) else result,
                )
            left = [item for i, item in enumerate(left) if i not in finished and i not in suspects]
    finally:  # stopped early (Ctrl-C, an error): the objects not yet started are not built
        solo.close()
        bar.close()


_kept: list[Whereabouts] = []


def _keep(whereabouts: Whereabouts) -> None:
    whereabouts.claim()
    _kept.append(whereabouts)


def _marked(work: Callable[[str], Result], index: int, item: str) -> Result:
    """``work(item)``, noted as this process's task ``index``."""
    _kept[0].task(index)
    return work(item)


def _build(name: str, config: RunConfig) -> ObjectParts | str:
    """One object's parts, or the reason it cannot be built."""
    try:
        return object_parts(name, config)
    except ValueError as exc:  # ObjectError, or MuJoCo or trimesh refusing the mesh
        return skip_reason(name, exc)


def died_building(name: str, cause: str) -> str:
    """The reason an object whose process died building it, alone too, is left out."""
    return f"its worker process died building it ({cause}), also alone"


def build_in_workers(config: RunConfig) -> tuple[dict[str, ObjectParts], dict[str, str]]:
    """The parts of the objects of ``config``, built in its workers (0: every core; one
    progress bar) when it names a dataset (more than ``DATASET_OBJECTS``; else nothing), and
    object -> reason for those that could not be built."""
    processes = config.workers or os.cpu_count() or 1
    if processes < 2 or len(config.objects) <= DATASET_OBJECTS:
        return {}, {}
    parts, reasons = {}, {}
    build = functools.partial(_build, config=config)
    for name, result in in_workers(build, list(config.objects), processes, died_building):
        if isinstance(result, str):
            reasons[name] = result
        else:
            parts[name] = result
    return parts, reasons
