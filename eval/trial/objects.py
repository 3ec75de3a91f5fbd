"""A run's objects prepared once: each built (or loaded from the caches), checked against the
gripper, its resting poses and shape features found (``ObjectParts``, what worker processes
send back), then its scene compiled (``PreparedObject``); the objects that cannot be built left
out with their reasons."""

from __future__ import annotations

import sys
from dataclasses import dataclass, fields

import numpy as np
from tqdm import tqdm

from eval.config import RunConfig
from eval.progress import progress
from eval.timer import Timer
from mjcf import grippers, library, poses, scene
from mjcf.decompose import DecompositionParams
from mjcf.errors import ObjectError
from mjcf.features import narrowest_width, object_features
from mjcf.objects import ObjectAsset


@dataclass(frozen=True)
class ObjectParts:
    """What an object's trials need of it before its scene: the object, its resting poses and
    its shape features (as row columns: ``object_size``, ...; ``mjcf.features``). The costly
    part of preparing an object, and small enough to pass between processes."""

    asset: ObjectAsset
    resting: list[poses.RestingPose]
    shape: dict

    @property
    def parts(self) -> ObjectParts:
        """These fields alone, without what a subclass adds (``PreparedObject``'s scene): what a
        process is sent to build the scene."""
        return ObjectParts(
            **{field.name: getattr(self, field.name) for field in fields(ObjectParts)}
        )


def objects_key(config: RunConfig) -> tuple:
    """The fields the objects and their scenes are built from: points equal in them share their
    objects and, where the backend pads objects, their padded structures."""
    return config.objects, config.scale, config.mass, config.friction, config.gripper, config.poses


def object_parts(name: str, config: RunConfig) -> ObjectParts:
    """Builds (or loads from the caches) object ``name`` of ``config``, its poses and features.

    Raises:
        ObjectError: the object cannot be built, has no resting pose, or is too big for the
            gripper in every direction (no planner could grasp it).
    """
    params = DecompositionParams(timeout=config.decompose_timeout)
    asset = library.resolve(
        name, scale=config.scale, mass=config.mass, friction=config.friction, params=params
    )
    opening = grippers.gripper_info(config.gripper).max_opening
    width = narrowest_width(np.vstack(asset.hulls), fits=opening)
    if width > opening:
        raise ObjectError(
            f"{name}: too big for the {config.gripper} gripper: {100 * width:.1f} cm across "
            f"where narrowest, and it opens {100 * opening:g} cm"
        )
    resting = poses.stable_poses(asset, config.poses)
    shape = {f"object_{k}": v for k, v in object_features(asset).items()}
    return ObjectParts(asset, resting, shape)


@dataclass(frozen=True)
class PreparedObject(ObjectParts):
    """An object's parts with its compiled scene: everything reused across its trials,
    computed once with the object, not with every shard of its trials."""

    built: scene.Scene


def prepare_objects(
    config: RunConfig,
    timer: Timer,
    show_progress: bool = True,
    skipped: dict[str, str] | None = None,
    parts: dict[str, ObjectParts] | None = None,
) -> dict[str, PreparedObject]:
    """Builds (or loads from the cache) every object of the run and its scene (a worker
    process passes ``show_progress`` false: its bar would cut into the run's).

    With ``skipped`` (object -> reason), the objects in it are left out, and so is an object
    that cannot be built, its reason added; without it such an object raises. The objects in
    ``parts`` (built elsewhere, e.g. in worker processes) only get their scenes.

    Raises:
        ObjectError: an object cannot be built (without ``skipped``), or none can.
    """
    prepared = {}
    parts = parts or {}
    names = [n for n in config.objects if skipped is None or n not in skipped]
    for name in progress(names, desc="objects", unit="obj", leave=False, enabled=show_progress):
        try:
            with timer.stage("build"):
                item = parts[name] if name in parts else object_parts(name, config)
                built = scene.build_scene(item.asset, config.gripper)
                prepared[name] = PreparedObject(**vars(item.parts), built=built)
        except ValueError as exc:  # ObjectError, or MuJoCo refusing the model
            if skipped is None:
                raise
            skipped[name] = skip_reason(name, exc)
    if not prepared:
        reasons = "; ".join(f"{n}: {r}" for n, r in (skipped or {}).items())
        raise ObjectError(f"no object of the run could be built ({reasons})")
    return prepared


def skip_reason(name: str, error: Exception) -> str:
    """The one-line reason object ``name`` was left out (without the name itself)."""
    return str(error).splitlines()[0].removeprefix(f"{name}: ")


def warn_skipped(skipped: dict[str, str]) -> None:
    """One stderr line per object the run goes on without, with its reason."""
    for name, reason in skipped.items():
        tqdm.write(f"graspeval: left out {name}: {reason}", file=sys.stderr)


def warn_fewer_poses(config: RunConfig, prepared: dict[str, PreparedObject]) -> None:
    """One line per object with fewer distinct resting poses than the run asks for: its pose
    slots reuse them, and the per-pose tables show each pose with its own n."""
    for name, item in prepared.items():
        if len(item.resting) < config.poses:
            tqdm.write(
                f"graspeval: {name} has {len(item.resting)} distinct resting pose(s), not "
                f"{config.poses}: its {config.poses * config.reps} trials share them",
                file=sys.stderr,
            )
