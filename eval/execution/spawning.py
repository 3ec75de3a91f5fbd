"""How many worker processes a run plans in, and their spawning: as the run starts, or earlier,
while the command that runs it still imports what it needs.

Light to import (the configs, the whereabouts, no scene, backend or results module), so that
``graspeval run`` can spawn its workers before its own imports (3.5 s on a 16-core GPU host,
where a worker took 7.9 s from its spawn to its first trials planned): ``workers_ahead``.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator
from typing import TYPE_CHECKING

from eval.config import RunConfig
from eval.execution.whereabouts import SpawnedWorkers
from graspgen.planners import BUILTINS

if TYPE_CHECKING:
    from eval.execution.whereabouts import Whereabouts
    from eval.trial.protocol import ProtocolConfig

# Trials per shard of host work (a worker task, a Ray task): small enough to spread over the
# workers, large enough to amortise a camera.
SHARD_TRIALS = 8

# Workers spawned ahead of their run (``workers_ahead``), with the configs they were started
# with; ``start_workers`` takes them for a run of the same configs and the default protocol.
_ahead: list[tuple[list[RunConfig], SpawnedWorkers]] = []


def most_trials(configs: list[RunConfig]) -> int:
    """The trials a run of ``configs`` (a sweep's points) can have: every object's poses and
    repetitions (fewer where an object rests fewer ways, or rows are resumed)."""
    return sum(len(c.objects) * c.poses * c.reps for c in configs)


def process_count(config: RunConfig, trials: int) -> int:
    """Worker processes for ``trials``: ``config.workers`` (0: every core), at most one a task."""
    wanted = config.workers or os.cpu_count() or 1
    return max(1, min(wanted, math.ceil(trials / SHARD_TRIALS)))


def plans_in_workers(configs: list[RunConfig], processes: int) -> bool:
    """Whether trials are prepared in worker processes rather than here: with more than one,
    and with one where a plug-in planner is run (a plug-in's crash, a segfault in its C
    extension, must not take the run with it: a first small run of a new planner is one
    shard) unless ``--workers 1`` asked for this process."""
    plugins = any(m not in BUILTINS for c in configs for m in c.methods)
    return processes > 1 or (plugins and configs[0].workers != 1)


def start_workers(
    configs: list[RunConfig], protocol: ProtocolConfig | None = None
) -> SpawnedWorkers | None:
    """The workers of a run of ``configs`` (a sweep's points), spawned and started before its
    backend and objects are set up (the mjx backend's JAX, MuJoCo Warp and device took 4.5 s
    on a GPU host), where the run will plan in workers, else ``None``; those spawned ahead for
    the same configs, if ``protocol`` is the default (``None`` stands for it)."""
    default = protocol is None or protocol == type(protocol)()
    for entry in _ahead:
        if default and entry[0] == configs:
            _ahead.remove(entry)
            return entry[1]
    processes = process_count(configs[0], most_trials(configs))
    if not plans_in_workers(configs, processes):
        return None
    return SpawnedWorkers(processes, _start_host_worker, (configs, protocol))


@contextlib.contextmanager
def workers_ahead(configs: list[RunConfig]) -> Iterator[None]:
    """Spawns the workers of a run of ``configs`` now, for the run's ``start_workers`` to take
    (the default protocol's; none for a Ray run, or for no configs: a sweep with every point
    written), and ends them at the end if it did not."""
    spawned = None if not configs or configs[0].ray else start_workers(configs)
    entry = (configs, spawned)
    if spawned is not None:
        _ahead.append(entry)
    try:
        yield
    finally:
        if entry in _ahead:  # not taken: the run failed first, or was not one of these configs
            _ahead.remove(entry)
            spawned.close()


def _start_host_worker(
    configs: list[RunConfig], protocol: ProtocolConfig | None, whereabouts: Whereabouts
) -> None:
    """A worker's start, its imports made there (``host_worker``: scenes, planners, rendering)."""
    from eval.execution.host_worker import start_worker
    from eval.trial.protocol import ProtocolConfig

    start_worker(configs, protocol or ProtocolConfig(), whereabouts)
