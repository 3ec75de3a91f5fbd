"""Procedural MuJoCo scenes built with ``mujoco.MjSpec``: arm, grippers, camera, objects."""

import os

# Off-screen rendering without a display; MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")
