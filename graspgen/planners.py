"""Planners by name: the built-ins, ``package.module:function`` and installed plug-ins.

A planner is any callable ``planner(points, config, reachable) -> Grasp``:

- ``points``: (N, 3) float cloud in the world frame (z up, metres), NaNs already dropped;
- ``config``: the run's :class:`~graspgen.GraspConfig` (crop box, gripper opening and finger
  length, pregrasp distance ``h``, ``seed`` for any random draw);
- ``reachable``: ``None`` or a predicate ``reachable(grasp) -> bool`` (the robot's IK along the
  trial's waypoints); a planner may use it to skip candidates the arm cannot reach.

It returns a :class:`~graspgen.Grasp` (any 6-DoF gripper frame; ``kind`` may be ``"other"``;
finite, its ``rotation`` a rotation: :meth:`~graspgen.Grasp.check`) or raises
:class:`~graspgen.GraspError` for "no grasp in this view". A planner that also declares a
``context`` parameter (or ``**kwargs``) is given a :class:`PlanContext`: the depth image, the
intrinsics and the camera pose, what a learned planner works from.

Names, wherever a method is named: ``denoun`` and ``suzuki`` (built in); ``package.module:function``
(imported where it runs, so in every worker process too; the current folder is searched after
the installed packages); or a name in the entry-point group ``graspeval.planners`` of an
installed package (``[project.entry-points."graspeval.planners"] mine = "pkg.mod:plan"``).
"""

from __future__ import annotations

import functools
import importlib
import inspect
import os
import random
import sys
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Protocol

import numpy as np

from graspgen.cloud import Intrinsics
from graspgen.config import GraspConfig
from graspgen.errors import UnknownPlannerError
from graspgen.grasp import Grasp

ENTRY_POINT_GROUP = "graspeval.planners"
BUILTINS = {"denoun": "graspgen.planner:denoun", "suzuki": "graspgen.planner:suzuki"}

Reachable = Callable[[Grasp], bool]


@dataclass(frozen=True)
class PlanContext:
    """What the camera saw, for a planner that works from the image rather than the cloud.

    Attributes:
        depth: (H, W) depth along the optical axis in metres, NaN where the sensor gave none.
        intrinsics: the depth camera's pinhole intrinsics.
        camera_pose: 4x4 camera-to-world pose of the optical frame (OpenCV: z forward, y down)
            as the robot believes it (with the run's calibration error, if any).
    """

    depth: np.ndarray
    intrinsics: Intrinsics
    camera_pose: np.ndarray


class Planner(Protocol):
    """The planner interface (see the module docstring); ``context`` is optional to declare."""

    def __call__(
        self, points: np.ndarray, config: GraspConfig, reachable: Reachable | None
    ) -> Grasp: ...


@dataclass(frozen=True)
class ResolvedPlanner:
    """A planner name and the function it names.

    Attributes:
        name: the name as given (the ``method`` column of the results).
        target: ``module:function`` of the function.
        source: ``builtin``, ``module`` or ``entry point of DISTRIBUTION``.
        version: the version of the distribution that ships the function's module, or ``None``
            for a module that no installed distribution ships.
    """

    name: str
    target: str
    source: str
    version: str | None
    function: Callable[..., Grasp]

    def __call__(
        self,
        points: np.ndarray,
        config: GraspConfig,
        reachable: Reachable | None = None,
        context: PlanContext | None = None,
    ) -> Grasp:
        """Calls the planner (with ``context`` if it takes one)."""
        return call(self.function, points, config, reachable, context)

    def record(self) -> dict:
        """The manifest's entry for this planner."""
        return {"target": self.target, "source": self.source, "version": self.version}


# What a plug-in planner's own failure may be, caught at its call and its import: any error, and
# SystemExit (argparse in its code refusing graspeval's command line, a demo wrapper's exit).
PLANNER_FAILURES = (Exception, SystemExit)


def seed_global_random(seed: int) -> None:
    """Seeds NumPy's and Python's global random states: a run does before each planner call, so
    a plug-in drawing from them (not from ``config.seed``) draws the same for the same trial."""
    np.random.seed(seed % 2**32)
    random.seed(seed)


def failure_line(error: BaseException) -> str:
    """An exception in one line, ``Type: first line of its message``: how a run records a plug-in
    planner's failure with its trial, and how the CLI reports one. ``SystemExit`` (argparse in a
    planner's code refusing graspeval's command line) reads ``SystemExit: sys.exit(2)``."""
    if isinstance(error, SystemExit):
        return f"SystemExit: sys.exit({error.code!r})"
    message = str(error).strip().splitlines()
    return f"{type(error).__name__}: {message[0] if message else ''}".strip()


def call(
    function: Callable[..., Grasp],
    points: np.ndarray,
    config: GraspConfig,
    reachable: Reachable | None = None,
    context: PlanContext | None = None,
) -> Grasp:
    """Calls a planner function, with ``context`` if its signature takes one.

    Raises:
        TypeError: the function returned something other than a ``Grasp``.
        ValueError: the grasp cannot be taken (``Grasp.checked``).
    """
    if context is not None and _takes_context(function):
        grasp = function(points, config, reachable, context=context)
    else:
        grasp = function(points, config, reachable)
    if not isinstance(grasp, Grasp):
        raise TypeError(f"returned {type(grasp).__name__}, not a graspgen.Grasp")
    return grasp.checked()


def _takes_context(function: Callable[..., Grasp]) -> bool:
    parameters = inspect.signature(function).parameters.values()
    return any(p.name == "context" or p.kind is p.VAR_KEYWORD for p in parameters)


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _import(target: str, name: str) -> Callable[..., Grasp]:
    module_name, _, attribute = target.partition(":")
    if not module_name or not attribute:
        raise UnknownPlannerError(f"planner {name!r}: write package.module:function")
    try:
        module = _import_module(module_name)
    except ImportError as exc:
        raise UnknownPlannerError(f"planner {name!r}: cannot import {module_name} ({exc})") from exc
    except PLANNER_FAILURES as exc:  # its own code failed as it ran (no GPU for its model)
        raise UnknownPlannerError(
            f"planner {name!r}: importing {module_name} failed: {failure_line(exc)}"
        ) from exc
    function = module
    for part in attribute.split("."):
        function = getattr(function, part, None)
    if not callable(function):
        raise UnknownPlannerError(f"planner {name!r}: {module_name} has no function {attribute!r}")
    _check_interface(function, name, attribute)
    return function


def _check_interface(function: Callable[..., Grasp], name: str, attribute: str) -> None:
    """Refuses a function the trials could not call as ``planner(points, config, reachable)``:
    told once before any work, not once per view as a planner error."""
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):  # a compiled callable without one: called as it is
        return
    context = {"context": None} if _takes_context(function) else {}  # a run always gives one
    try:
        signature.bind(None, None, None, **context)
    except TypeError:
        raise UnknownPlannerError(
            f"planner {name!r}: {attribute}{signature} cannot be called as "
            "planner(points, config, reachable) (graspgen.Planner)"
        ) from None


def _import_module(module_name: str):
    """Imports ``module_name``; the current folder is tried last, never ahead of installed
    packages (a user's ``eval/`` there must not shadow ours)."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        here = os.getcwd()
        if here in sys.path or not (exc.name and module_name.startswith(exc.name)):
            raise
        sys.path.append(here)
        return importlib.import_module(module_name)


def _version(module_name: str) -> str | None:
    top = module_name.split(".")[0]
    for distribution in _distributions().get(top, []):
        try:
            return metadata.version(distribution)
        except metadata.PackageNotFoundError:
            continue
    return None


@functools.cache
def _distributions() -> dict[str, list[str]]:
    """Each importable top-level name's distributions: read once a process, as it reads every
    installed package's file list (0.5 s here, paid again for each planner before)."""
    return dict(metadata.packages_distributions())


@functools.cache
def resolve(name: str) -> ResolvedPlanner:
    """The planner ``name`` names: a built-in, an entry point or ``module:function``.

    Raises:
        UnknownPlannerError: the name resolves to no callable; the message lists the names
            available.
    """
    if name in BUILTINS:
        target, source = BUILTINS[name], "builtin"
    elif name in (points := _entry_points()):
        target, source = points[name].value, f"entry point of {_distribution(points[name])}"
    elif ":" in name:
        target, source = name, "module"
    else:
        raise UnknownPlannerError(
            f"unknown planner {name!r}; available: {', '.join(available_names())}, or "
            "package.module:function"
        )
    function = _import(target, name)
    return ResolvedPlanner(name, target, source, _version(target.partition(":")[0]), function)


def _distribution(entry: metadata.EntryPoint) -> str:
    return entry.dist.name if entry.dist is not None else "an unknown distribution"


def available_names() -> list[str]:
    """The built-in planners and those installed in the entry-point group."""
    return [*BUILTINS, *sorted(set(_entry_points()) - set(BUILTINS))]


def name_of(planner: str | Callable[..., Grasp]) -> str:
    """A planner's name: a name as it is, a function as ``module:function``, a planner object
    as ``module:name`` of its class's module binding it (which must resolve back to it, so a
    worker process can import it: define it at a module's top level).

    Raises:
        UnknownPlannerError: a function that cannot be found again by its name, or something
            that is neither a name nor callable.
    """
    if isinstance(planner, str):
        return planner
    if not callable(planner):
        raise UnknownPlannerError(
            f"a planner is a name or a planner function, not {type(planner).__name__} {planner!r}"
        )
    module = getattr(planner, "__module__", None)
    qualname = getattr(planner, "__qualname__", None) or _global_name(planner, module)
    target = f"{module}:{qualname}"
    try:
        found = _import(target, target)
    except UnknownPlannerError:
        found = None
    if found is not planner:
        raise UnknownPlannerError(
            f"planner {planner!r} cannot be imported as {target}: pass a function defined at the "
            "top level of a module"
        )
    return target


def _global_name(value: object, module_name: str | None) -> str | None:
    """The name module ``module_name``'s top level binds ``value`` to, if it does."""
    module = sys.modules.get(module_name or "")
    names = vars(module).items() if module is not None else ()
    return next((name for name, bound in names if bound is value), None)
