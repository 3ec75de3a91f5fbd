"""Procedural MuJoCo scenes built with ``mujoco.MjSpec``: arm, grippers, camera, objects."""

import os

# Off-screen rendering without a display; MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

# The built-in objects' names, in their order (``mjcf.library.BUILTINS`` builds them): here, so
# that naming them needs no mesh library.
BUILTIN_NAMES = ("tube", "screwdriver", "gloves", "duct_tape", "adversarial")

# Seconds CoACD may take on one object before the object is left out (``mjcf.objects``; a run's
# --decompose-timeout): ~30 times the ~4 s it usually takes here. Here, for the same reason.
COACD_TIMEOUT = 120.0
# The longest time limit a run takes (CoACD's, a planner call's): a day. The OS's timers overflow
# past ~1e10 s, and a limit of days is no limit (0 says so for a planner).
LONGEST_TIMEOUT = 86_400.0
