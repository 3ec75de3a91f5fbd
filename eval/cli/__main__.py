"""``python -m eval.cli``: the ``graspeval`` command."""

import sys

from eval.cli import main

sys.exit(main())
