"""Where a ``graspeval`` process's wall goes outside ``evaluate``: the command run in a child
process that stamps the end of its import of ``eval.api`` (as the command makes it), ``evaluate``'s
start and end, the end of writing the results and its last exit handler, and the child's end as
this process sees it (the interpreter's teardown, if any, is the last step). Prints JSON
(seconds from the child's start).
The code run is the first ``eval`` on ``PYTHONPATH``, else this repository's.

    python scripts/bench_outside.py run --backend mjx --reps 334 --workers 15 --out /tmp/x
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from eval.results.manifest import machine  # noqa: E402 - the repository on the path first

CHILD = """
import atexit, importlib.abc, importlib.util, sys, time
began = float(sys.argv[1])
def stamp(what):
    print(f"@stamp {what} {time.time() - began:.3f}", file=sys.stderr, flush=True)
stamp("started")
atexit.register(stamp, "last exit handler")  # the first registered runs last
def stamped(api):
    evaluate, write = api.evaluate, api.RunResult.write
    def stamped_evaluate(*args, **kwargs):
        stamp("evaluate starts")
        try:
            return evaluate(*args, **kwargs)
        finally:
            stamp("evaluate ends")
    def stamped_write(self, *args, **kwargs):
        try:
            return write(self, *args, **kwargs)
        finally:
            stamp("written")
    api.evaluate, api.RunResult.write = stamped_evaluate, stamped_write
    stamp("imported")
class WhenImported(importlib.abc.MetaPathFinder):
    # eval.api stamped as the command imports it, not before: the command may start work
    # (spawn its workers) before that import
    def find_spec(self, name, path, target=None):
        if name != "eval.api":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        run = spec.loader.exec_module
        def exec_module(module):
            run(module)
            stamped(module)
        spec.loader.exec_module = exec_module
        return spec
sys.meta_path.insert(0, WhenImported())
sys.argv = ["graspeval", *sys.argv[2:]]
try:
    from eval.cli import console
except ImportError:  # a commit from before it (offline_gpu.sh baseline-run)
    from eval.cli import main
    console = lambda: sys.exit(main())
console()
"""


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        sys.exit(__doc__)
    paths = [*filter(None, [os.environ.get("PYTHONPATH")]), str(ROOT)]  # a given path first
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    began = time.time()
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, repr(began), *sys.argv[1:]],
        stdout=sys.stderr,  # the command's own output: this one prints only the JSON
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    stamps = {}
    for line in child.stderr:
        if line.startswith("@stamp "):
            what, seconds = line[len("@stamp ") :].rsplit(" ", 1)
            stamps[what] = float(seconds)
        else:
            sys.stderr.write(line)
    code = child.wait()
    stamps["ended"] = round(time.time() - began, 3)
    print(json.dumps({"command": sys.argv[1:], "exit_code": code, "seconds": stamps,
                      "machine": machine()}))  # fmt: skip
    sys.exit(code)


if __name__ == "__main__":
    main()
