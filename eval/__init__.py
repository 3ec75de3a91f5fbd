"""Evaluation: rendering, IK, trial protocol, backends, results and the ``graspeval`` CLI.

The Python API is ``eval.evaluate(config=None, **fields) -> RunResult`` (``eval.api``).
"""

import os

# Off-screen rendering without a display; MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")


def __getattr__(name: str):
    """``evaluate`` and ``RunResult`` on first use: ``import eval`` (and ``--help``) stays light."""
    if name in ("evaluate", "RunResult", "RunConfig"):
        from eval import api

        return getattr(api, name)
    raise AttributeError(f"module 'eval' has no attribute {name!r}")
