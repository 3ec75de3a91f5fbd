"""Evaluation: rendering, IK, trial protocol, backends, results and the ``graspeval`` CLI."""

import os

# Off-screen rendering without a display; MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")
