"""A planner of one's own, as a graspeval user would write it: a seeded antipodal top-grasp
sampler.

It uses only ``graspgen`` (for the table segmentation and the ``Grasp`` type) and NumPy. Seen
from above, the object is its silhouette on the table; the two points where a line through a
centre leaves the silhouette have outward normals opposed along that line (on a convex
outline: an antipodal pair), so a closing axis along the line squeezes without sliding. The
sampler draws closing directions and centres from the run's seed, keeps the pairs the gripper
opens around, and prefers narrow grasps near the silhouette's centroid.

Evaluate it beside the paper's planner from this folder's parent (the repository root)::

    graspeval run --methods denoun,examples.antipodal:plan --objects tube,duct_tape --reps 2
"""

from __future__ import annotations

import numpy as np

import graspgen

SAMPLES = 96  # (direction, centre) draws per view
FINGER_HALF_WIDTH = 0.01  # m: the slab of points a finger pad meets
# Metres of width one metre off the centroid is worth: the narrowest line (across the outline,
# the pair most nearly antipodal) counts most; an off-centre grasp tips the object as it lifts.
CENTRE_WEIGHT = 0.1


def plan(points, config, reachable=None):
    """The best sampled top grasp the robot reaches (graspgen's planner interface)."""
    segmentation = graspgen.analyse(points, config).segmentation
    plane, cloud = segmentation.plane, segmentation.object_points
    up = plane.normal
    u = np.cross(up, [0.0, 1.0, 0.0] if abs(up[0]) > 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(up, u)
    flat = np.column_stack([cloud @ u, cloud @ v])
    heights = plane.signed_distance(cloud)
    rng = np.random.default_rng(config.seed)
    centroid = flat.mean(axis=0)
    scored = []
    for _ in range(SAMPLES):
        angle = rng.uniform(0.0, np.pi)
        along = np.array([np.cos(angle), np.sin(angle)])
        centre = centroid + 0.5 * (flat[rng.integers(len(flat))] - centroid)
        offset = flat - centre
        slab = np.abs(offset @ np.array([-along[1], along[0]])) < FINGER_HALF_WIDTH
        if slab.sum() < 5:
            continue
        reach = offset[slab] @ along
        width = float(reach.max() - reach.min())
        if width > config.max_opening:
            continue
        middle = centre + along * (reach.max() + reach.min()) / 2
        top = float(np.percentile(heights[slab], 99))
        score = width + CENTRE_WEIGHT * np.linalg.norm(middle - centroid)
        scored.append((score, middle, along, width, top))
    if not scored:
        raise graspgen.GraspError("no antipodal pair the gripper opens around in this view")
    scored.sort(key=lambda item: item[0])
    grasps = [_grasp(plane, u, v, config, *item[1:]) for item in scored[:8]]
    if reachable is None:
        return grasps[0]
    return next((g for g in grasps if reachable(g)), grasps[0].with_issues("unreachable"))


def _grasp(plane, u, v, config, middle, along, width, top):
    """The top grasp closing along ``along`` around ``middle``, fingertips at half height."""
    approach = -plane.normal
    closing = along[0] * u + along[1] * v
    height = max(top / 2, config.min_fingertip_height)
    on_table = plane.project((middle[0] * u + middle[1] * v)[None])[0]
    centre = on_table + height * plane.normal
    return graspgen.Grasp(
        kind="top",
        method="antipodal",
        position=centre - config.finger_length * approach,
        pregrasp=centre - config.pregrasp_distance * approach,
        rotation=graspgen.gripper_frame(approach, closing),
        centroid=centre,
        width=width,
        finger_length=config.finger_length,
        upright=False,
        issues=(),
    )
