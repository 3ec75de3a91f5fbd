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
from eval.trial.prepare import Pending, open_camera, prepare_for_points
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
    points: tuple[int, ...],
    name: str,
    parts: ObjectParts,
    trials: list[TrialSpec],
    methods: tuple[str, ...] | None = None,
) -> list[tuple[list[dict], list[Pending], dict]]:
    """Shard ``task``: ``trials`` of object ``name`` of each of ``points`` (points with the
    same views: each trial rendered once for all of them; their ``methods`` only, when given),
    its whereabouts kept as it goes. Each point's rows, trials to simulate and seconds."""
    protocol, objects = _worker["protocol"], _worker["objects"]
    whereabouts = _worker["whereabouts"]
    whereabouts.task(task)
    configs = [_worker["configs"][point] for point in points]
    timers = [WatchedTimer(whereabouts=whereabouts, plan_timeout=c.plan_timeout) for c in configs]
    key = objects_key(configs[0]), name  # points that share their objects build them once
    if key not in objects:
        one = dataclasses.replace(configs[0], objects=(name,))
        built = prepare_objects(one, timers[0], show_progress=False, parts={name: parts})
        objects[key] = built[name]
    if methods is not None:
        configs = [dataclasses.replace(config, methods=methods) for config in configs]
    results = prepare_for_points(
        objects[key],
        trials,
        list(zip(configs, timers, strict=True)),
        protocol,
        _camera(key),
        whereabouts.trial,
    )
    return [
        (done, pending, dict(timer.seconds))
        for (done, pending), timer in zip(results, timers, strict=True)
    ]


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
