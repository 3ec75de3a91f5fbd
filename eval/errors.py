"""The root of the evaluation's user-facing errors: the CLI reports any of them in one line.

The planners raise ``graspgen.GraspError`` and the scene builders ``mjcf.ObjectError``; the
three roots are all a caller has to catch.
"""

from __future__ import annotations


class EvalError(ValueError):
    """Base class: a run, study, report or replay cannot go ahead; the message says why."""


class RunConfigError(EvalError):
    """A run parameter is out of range; the message names it."""


class ConfigValueError(EvalError):
    """A config value could not be read; the message names the field and the expected form."""


class BackendUnavailableError(EvalError):
    """A backend's packages are missing, or a batch cannot run on it; the message says what
    to do."""


class RenderError(EvalError):
    """No off-screen OpenGL context can be opened here (``MUJOCO_GL``, its library); the
    message says what to set."""


class ReportError(EvalError):
    """The folder holds no run, sweep or finished study to report on."""


class CompareError(EvalError):
    """The two folders cannot be compared; the message says why."""


class ShowError(EvalError):
    """The folder or trial cannot be replayed; the message says why."""


class WorkerDiedError(EvalError):
    """A worker process died (a signal, the out-of-memory killer) where no planner can be
    blamed, or a planner killed its process on too many trials; the message says where."""


class PlannerTimeoutError(EvalError):
    """A planner ran past the run's time limit on too many trials; the message names it."""
