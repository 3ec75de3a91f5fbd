"""The two built-in planners and the entry point ``plan``.

``denoun``: Denoun et al.'s method as DESIGN §2 reads it. ``suzuki``: the baseline, rebuilt from
the way Denoun et al. characterise Suzuki & Oka (2016).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from graspgen import planners
from graspgen.candidates import Target, side_grasp, top_grasp
from graspgen.config import GraspConfig
from graspgen.errors import ConfigError
from graspgen.estimate import ObjectEstimate, estimate
from graspgen.grasp import Grasp
from graspgen.planners import PlanContext
from graspgen.segment import Segmentation, segment

Reachable = planners.Reachable


@dataclass(frozen=True)
class Analysis:
    """Segmentation and shape estimate of one view, shared by all planners."""

    segmentation: Segmentation
    estimate: ObjectEstimate


def analyse(points: object, config: GraspConfig | None = None) -> Analysis:
    """Segments the view and estimates the object's shape (see ``segment`` and ``estimate``)."""
    config = config or GraspConfig()
    seg = segment(points, config)
    return Analysis(seg, estimate(seg.object_points, seg.plane, config.top_percentile))


# The fields of GraspConfig that ``analyse`` reads (``segment`` and ``estimate``): configs equal
# in them analyse a view alike, whatever their h, rules or gripper.
ANALYSIS_FIELDS = (
    "crop", "voxel_size", "plane_threshold", "ransac_iterations", "min_plane_fraction", "seed",
    "min_object_points", "cluster_tolerance", "top_percentile",
)  # fmt: skip

_last_analysis: tuple[np.ndarray, tuple, Analysis] | None = None


def _shared_analysis(points: object, config: GraspConfig) -> Analysis:
    """``analyse(points, config)``, the last one kept: the methods of one trial plan from the
    same view (each from a copy of its own), as do a sweep's points that differ in h or the
    rules, and the analysis, a pure function of the points and the config's
    ``ANALYSIS_FIELDS``, is most of a built-in planner's time. The kept analysis is the
    built-ins' alone; ``analyse`` itself always computes."""
    global _last_analysis
    key = tuple(getattr(config, name) for name in ANALYSIS_FIELDS)
    if isinstance(points, np.ndarray) and _last_analysis is not None:
        seen, seen_key, analysis = _last_analysis
        if seen_key == key and seen.dtype == points.dtype and np.array_equal(seen, points):
            return analysis
    analysis = analyse(points, config)
    if isinstance(points, np.ndarray):
        _last_analysis = points.copy(), key, analysis
    return analysis


def denoun_candidates(analysis: Analysis, config: GraspConfig) -> list[Grasp]:
    """Top and side candidates around the plane-corrected centroid, preferred one first.

    With ``axis_rule="results"`` an upright object prefers the side grasp and a lying one the top
    grasp; ``"literal"`` swaps them, as the paper's last paragraph reads literally.
    """
    est = analysis.estimate
    upright = est.is_upright(config.upright_angle_deg, config.upright_ratio)
    target = Target(
        estimate=est,
        object_points=analysis.segmentation.object_points,
        centroid=est.corrected if config.centroid_correction else est.mean,
        upright=upright,
        method="denoun",
        config=config,
    )
    side_first = upright == (config.axis_rule == "results")
    top, side = top_grasp(target), side_grasp(target)
    return [side, top] if side_first else [top, side]


def suzuki_candidates(analysis: Analysis, config: GraspConfig) -> list[Grasp]:
    """The baseline, reconstructed from Denoun et al.'s description of Suzuki & Oka (2016).

    The centroid is the plain mean of the visible object points (no plane correction), only top
    grasps are made, and the fingers close across the principal axis of the points projected on
    the table. It cannot make a grasp suited to a standing object.
    """
    est = analysis.estimate
    target = Target(
        estimate=est,
        object_points=analysis.segmentation.object_points,
        centroid=est.mean,
        upright=est.is_upright(config.upright_angle_deg, config.upright_ratio),
        method="suzuki",
        config=config,
    )
    return [top_grasp(target)]


# The built-in planners' candidate generators, by name.
METHODS: dict[str, Callable[[Analysis, GraspConfig], list[Grasp]]] = {
    "denoun": denoun_candidates,
    "suzuki": suzuki_candidates,
}


def plan_candidates(
    points: object,
    method: str = "denoun",
    config: GraspConfig | None = None,
    reachable: Reachable | None = None,
) -> list[Grasp]:
    """All candidates of the built-in ``method`` for a world-frame (N, 3) cloud, preferred first.

    ``reachable`` (for example an IK check) marks the candidates the robot cannot reach.
    """
    config = config or GraspConfig()
    if method not in METHODS:
        raise ConfigError(
            f"{method!r} has no candidate list: built-in planners are {sorted(METHODS)}"
        )
    candidates = METHODS[method](_shared_analysis(points, config), config)
    if reachable is None:
        return candidates
    return [g if reachable(g) else g.with_issues("unreachable by the robot") for g in candidates]


def choose(candidates: list[Grasp], reachable: Reachable | None = None) -> Grasp:
    """The preferred candidate unless it has an issue (too wide for the gripper, fingertips in
    the table, unreachable) and another has none; when every candidate has issues, the
    preferred one with its issues listed."""
    if reachable is None:
        return next((g for g in candidates if g.feasible), candidates[0])
    # Reachability (an IK solve) is the costly check: asked only of candidates that could win.
    chosen = next((g for g in candidates if g.feasible and reachable(g)), None)
    if chosen is not None:
        return chosen
    preferred = candidates[0]
    return preferred if reachable(preferred) else preferred.with_issues("unreachable by the robot")


def denoun(
    points: object, config: GraspConfig | None = None, reachable: Reachable | None = None
) -> Grasp:
    """Denoun et al.'s planner: a top or a side grasp (see ``denoun_candidates``)."""
    config = config or GraspConfig()
    return choose(denoun_candidates(_shared_analysis(points, config), config), reachable)


def suzuki(
    points: object, config: GraspConfig | None = None, reachable: Reachable | None = None
) -> Grasp:
    """The baseline: a top grasp (see ``suzuki_candidates``)."""
    config = config or GraspConfig()
    return choose(suzuki_candidates(_shared_analysis(points, config), config), reachable)


def plan(
    points: object,
    method: str | Callable[..., Grasp] = "denoun",
    config: GraspConfig | None = None,
    reachable: Reachable | None = None,
    context: PlanContext | None = None,
) -> Grasp:
    """Plans one grasp from a world-frame (N, 3) point cloud (z up, metres).

    ``method`` is a planner's name (``denoun``, ``suzuki``, an installed plug-in or
    ``package.module:function``, see ``graspgen.planners``) or a planner function.

    Raises:
        GraspError: (or a subclass) for bad input: wrong shape, too few or no finite points,
            no plane, nothing above the plane, a planner name that resolves to nothing, a
            ``config`` that is no ``GraspConfig``.
    """
    config = GraspConfig() if config is None else config
    if not isinstance(config, GraspConfig):
        raise ConfigError(
            f"config must be a graspgen.GraspConfig (GraspConfig(**values) for a dict), got "
            f"{type(config).__name__}"
        )
    # name_of refuses what is neither a name nor callable; a function is called as it is
    function = method if callable(method) else planners.resolve(planners.name_of(method)).function
    return planners.call(function, points, config, reachable, context)
