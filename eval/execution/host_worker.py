"""A host worker's side of ``eval.execution.local``: its start (the run's configs and protocol,
its slot of whereabouts) and its shard task (the object's scene built once, a camera kept open,
the trials rendered, planned and solved). Apart from ``local`` so that a spawned worker imports
what a shard needs and not the main process's feeding, journal and results (pandas,
``scipy.stats``): 0.9-1.1 s of imports here against 1.5-1.7 s (4 rounds, interleaved), in
each of a run's workers.
"""

from __future__ import annotations

import dataclasses

from eval.config import RunConfig
from eval.execution.whereabouts import WatchedTimer, Whereabouts
from eval.trial.objects import ObjectParts, objects_key, prepare_objects
from eval.trial.prepare import Pending, open_camera, prepare_trials
from eval.trial.protocol import ProtocolConfig
from eval.trial.render import DepthCamera
from eval.trial.sampling import TrialSpec

_worker: dict = {}


def start_worker(
    configs: list[RunConfig], protocol: ProtocolConfig, whereabouts: Whereabouts
) -> None:
    """The worker's start: the run's points' ``configs``, the ``protocol``, its whereabouts."""
    whereabouts.claim()
    _worker.update(configs=configs, protocol=protocol, objects={}, whereabouts=whereabouts)


def prepare_task(
    task: int,
    point: int,
    name: str,
    parts: ObjectParts,
    trials: list[TrialSpec],
    methods: tuple[str, ...] | None = None,
) -> tuple[list[dict], list[Pending], dict]:
    """Shard ``task``: ``trials`` of object ``name`` of point ``point`` (its ``methods`` only,
    when given), its whereabouts kept as it goes."""
    config, protocol, objects = _worker["configs"][point], _worker["protocol"], _worker["objects"]
    whereabouts = _worker["whereabouts"]
    whereabouts.task(task)
    timer = WatchedTimer(whereabouts=whereabouts, plan_timeout=config.plan_timeout)
    key = objects_key(config), name  # points that share their objects build them once
    if key not in objects:
        one = dataclasses.replace(config, objects=(name,))
        objects[key] = prepare_objects(one, timer, show_progress=False, parts={name: parts})[name]
    if methods is not None:
        config = dataclasses.replace(config, methods=methods)
    done, pending = prepare_trials(
        objects[key], trials, config, protocol, timer, _camera(key), whereabouts.trial
    )
    return done, pending, dict(timer.seconds)


def _camera(key: tuple) -> DepthCamera:
    """The worker's camera on the scene of object ``key``, kept open for the next task (tasks
    come object by object; opening an OpenGL context costs ~70 ms). One at a time: with several
    open, rendering took 40 % longer on a CPU (Mesa)."""
    current = _worker.get("camera")
    if current is None or current[0] != key:
        if current is not None:
            current[1].close()
        _worker["camera"] = key, open_camera(_worker["objects"][key])
    return _worker["camera"][1]
