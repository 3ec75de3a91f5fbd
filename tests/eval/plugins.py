"""Planners as a user's package would hold them, for the plug-in tests."""

from __future__ import annotations

import dataclasses

import numpy as np

import graspgen


def broken(points, config, reachable=None):
    """A planner with a bug: fails on every view."""
    raise RuntimeError("index out of range in my network\nsecond line of the traceback text")


def seen_views(points, config, reachable=None, context=None):
    """Denoun's grasp, after checking the view it was given against its cloud: every cloud
    point must back-project from the depth image through the intrinsics and camera pose."""
    depth, pose, k = context.depth, context.camera_pose, context.intrinsics
    valid = np.isfinite(depth)
    v, u = np.nonzero(valid)
    z = depth[valid]
    camera = np.column_stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z])
    world = camera @ pose[:3, :3].T + pose[:3, 3]
    if world.shape != points.shape or not np.allclose(world, points, atol=1e-4):
        raise graspgen.GraspError("the context does not describe the cloud")
    return graspgen.denoun(points, config, reachable)


def exits(points, config, reachable=None):
    """A planner whose options parser refuses the command line it finds: graspeval's."""
    import argparse

    argparse.ArgumentParser(prog="my_planner").parse_args(["--graspeval-flag"])


def not_a_grasp(points, config, reachable=None):
    """A planner returning the wrong type."""
    return {"position": [0, 0, 0]}


def nan_position(points, config, reachable=None):
    """Denoun's grasp with a position the planner failed to compute."""
    grasp = graspgen.denoun(points, config, reachable)
    return dataclasses.replace(grasp, position=np.array([np.nan, 0.0, 0.0]))


def as_lists(points, config, reachable=None):
    """Denoun's grasp with its points and rotation as lists, as a plug-in may write them."""
    grasp = graspgen.denoun(points, config, reachable)
    arrays = ("position", "pregrasp", "rotation", "centroid")
    return dataclasses.replace(grasp, **{name: getattr(grasp, name).tolist() for name in arrays})


def two_arguments(points, config):
    """A planner written against the wrong interface: it takes no ``reachable``."""
    return graspgen.denoun(points, config)


def needs_context(points, config, reachable, context):
    """A planner that cannot work without the view (a run always gives it one)."""
    return seen_views(points, config, reachable, context)


@dataclasses.dataclass
class Configured:
    """A planner object holding its settings; a dataclass compares by value, so it is unhashable."""

    reachable_only: bool = True

    def __call__(self, points, config, reachable=None):
        return graspgen.denoun(points, config, reachable if self.reachable_only else None)


configured = Configured()


def scribbles(points, config, reachable=None, context=None):
    """Denoun's grasp, after which it writes over the cloud and the depth image it was given."""
    grasp = graspgen.denoun(points.copy(), config, reachable)
    points += 1.0
    context.depth[:] = 0.0
    context.camera_pose[:3, 3] = 0.0
    return grasp


def global_draws(points, config, reachable=None):
    """Denoun's grasp moved by draws from NumPy's and Python's global random states."""
    import random

    grasp = graspgen.denoun(points, config, reachable)
    shift = np.random.uniform(-0.005, 0.005, 3) + random.uniform(-0.005, 0.005)
    return dataclasses.replace(grasp, position=grasp.position + shift)


SEGFAULT_ON = "GRASPEVAL_TEST_SEGFAULT_ON"
KILLED_ONCE_ON, KILLED_ONCE_IN = "GRASPEVAL_TEST_KILLED_ONCE_ON", "GRASPEVAL_TEST_KILLED_ONCE_IN"


def _seeds(variable: str) -> set[int] | None:
    """The view seeds an environment variable names (``1,5``), or None for ``all``."""
    import os

    value = os.environ[variable]
    return None if value == "all" else {int(seed) for seed in value.split(",")}


def segfaults(points, config, reachable=None):
    """Denoun's grasp, except on the views whose seeds ``$GRASPEVAL_TEST_SEGFAULT_ON`` names (or
    ``all``): there its process dies as it would of a C extension's segfault."""
    import os
    import signal

    seeds = _seeds(SEGFAULT_ON)
    if seeds is None or config.seed in seeds:
        os.kill(os.getpid(), signal.SIGSEGV)
    return graspgen.denoun(points, config, reachable)


def always_segfaults(points, config, reachable=None):
    """A planner whose process dies on every view, with no setting to read (a Ray worker's
    environment is the cluster's)."""
    import os
    import signal

    os.kill(os.getpid(), signal.SIGSEGV)


def killed_once(points, config, reachable=None):
    """Denoun's grasp, except that the first time it plans a view whose seed
    ``$GRASPEVAL_TEST_KILLED_ONCE_ON`` names its process is killed (as the out-of-memory killer
    does: SIGKILL), noted in a file of ``$GRASPEVAL_TEST_KILLED_ONCE_IN`` so that it plans that
    view the next time."""
    import os
    import signal
    from pathlib import Path

    seen = Path(os.environ[KILLED_ONCE_IN]) / str(config.seed)
    if config.seed in _seeds(KILLED_ONCE_ON) and not seen.exists():
        seen.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return graspgen.denoun(points, config, reachable)


HANG_ON = "GRASPEVAL_TEST_HANG_ON"


def hangs(points, config, reachable=None):
    """Denoun's grasp, except on the views whose seeds ``$GRASPEVAL_TEST_HANG_ON`` names (or
    ``all``): there it loops in Python without end."""
    seeds = _seeds(HANG_ON)
    while seeds is None or config.seed in seeds:
        pass
    return graspgen.denoun(points, config, reachable)


def always_hangs(points, config, reachable=None):
    """A planner that loops without end on every view, with no setting to read (a Ray worker's
    environment is the cluster's)."""
    while True:
        pass


def hangs_deaf(points, config, reachable=None):
    """Denoun's grasp, except on the views ``$GRASPEVAL_TEST_HANG_ON`` names: there it waits
    without end where no signal reaches it, as a deadlocked C extension does."""
    import signal
    import time

    seeds = _seeds(HANG_ON)
    if seeds is None or config.seed in seeds:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        time.sleep(3600)
    return graspgen.denoun(points, config, reachable)


def always_hangs_deaf(points, config, reachable=None):
    """A planner that waits without end where no signal reaches it on every view, with no
    setting to read (a Ray worker's environment is the cluster's)."""
    import signal
    import time

    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
    time.sleep(3600)


def duct_tape_trial_3(points, config, reachable=None):
    """The grasp denoun planned for trial 3 of the five built-ins (one pose each, seed 0, the
    Kinect noise's draws of ``43920cd``): the row the two backends disagreed on
    (``test_marginal``), whatever the noise draws now."""
    return graspgen.Grasp(
        kind="top",
        method="denoun",
        position=np.array([0.6169186960943004, 0.051672676882524166, 0.13139945394853159]),
        pregrasp=np.array([0.6169175465855251, 0.051671012778639995, 0.27668724893749297]),
        rotation=np.array(
            [
                [0.9326573785165556, -0.3607633770714922, 7.91194315508579e-06],
                [-0.36076337714363893, -0.9326573784518761, 1.1453844998733118e-05],
                [3.247004359286199e-06, -1.3536852382850638e-05, -0.9999999999031053],
            ]
        ),
        centroid=np.array([0.6169195245713139, 0.05167387623988968, 0.026687248961716675]),
        width=0.09792961322366267,
        finger_length=0.10471220499696096,
        upright=False,
    )
