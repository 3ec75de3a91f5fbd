"""Evaluation: rendering, IK, trial protocol, backends, results and the ``graspeval`` CLI.

The Python API is ``eval.evaluate(config=None, **fields) -> RunResult`` (``eval.api``).
"""

import importlib.util
import os
from pathlib import Path

# Off-screen rendering without a display; MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")


def _check_siblings() -> None:
    """Refuses to start when a package of someone else's stands in for ``mjcf`` or
    ``graspgen`` (a folder with that name and an ``__init__.py``, or a module file, ahead of
    ours on ``sys.path``): the error names it, rather than a confusing failure later."""
    home = Path(__file__).resolve().parent.parent
    for name in ("graspgen", "mjcf"):
        spec = importlib.util.find_spec(name)
        origin = Path(spec.origin).resolve() if spec and spec.origin else None
        if origin is None or origin.parent.parent != home:
            raise ImportError(
                f"graspeval's {name!r} package is shadowed by {origin or 'nothing'} (ours is in "
                f"{home}): rename that, or run Python with -P (PYTHONSAFEPATH=1) to keep the "
                "current folder off sys.path"
            )


_check_siblings()


def __getattr__(name: str):
    """``evaluate`` and ``RunResult`` on first use: ``import eval`` (and ``--help``) stays light."""
    if name in ("evaluate", "RunResult"):
        from eval import api

        return getattr(api, name)
    raise AttributeError(f"module 'eval' has no attribute {name!r}")
