"""Progress in a log file: plain lines, no carriage returns or cursor moves."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
from eval.progress import progress
bar = progress(total=3, desc="trials", unit="trial")
for _ in range(3):
    bar.update()
bar.close()
for _ in progress(range(2), desc="objects", unit="obj", enabled=False):  # a worker's: silent
    pass
"""


def test_a_bar_writes_plain_lines_when_stderr_is_not_a_terminal():
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "\r" not in done.stderr and "\x1b[" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if line]
    assert lines[0].startswith("trials: 0/3 trial [") and lines[-1].startswith(
        "trials: 3/3 trial ["
    )
    assert len(lines) <= 4 and not any(line.startswith("objects") for line in lines)
