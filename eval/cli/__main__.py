"""``python -m eval.cli``: the ``graspeval`` command."""

from eval.cli import console

console()
