"""How long a thread that makes many short C calls waits for the GIL beside a thread running
Python, at Python's default switch interval (5 ms) and at the pool's (``SWITCH_SECONDS``).

The mjx pool's thread makes such calls (Warp's graph launches and copies, each letting go of
the GIL) while the main thread takes the workers' trials into batches; this times the pattern
itself, a C call (``usleep(20)``: 0.11 ms on this VM, its timer's slack) standing in for a
launch, beside a thread that runs Python all the time or a share of it. Prints JSON:
microseconds a call, by busy share and interval, and the machine.

Run: ``python scripts/bench_switch_interval.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval.backends.mjx_device import SWITCH_SECONDS
from eval.results.manifest import machine

BURST_SECONDS = 0.003  # the busy thread's Python runs in bursts this long


def _busy(share: float, stop: threading.Event) -> None:
    """Runs Python ``share`` of the time (in bursts, sleeping between them) until ``stop``."""
    while not stop.is_set():
        began = time.perf_counter()
        while time.perf_counter() - began < BURST_SECONDS:
            sum(range(200))
        if share < 1:
            time.sleep(BURST_SECONDS * (1 - share) / share)


def microseconds_a_call(interval: float, share: float, seconds: float) -> float:
    """Mean wall microseconds of a short C call here while another thread runs Python
    ``share`` of the time (0: no such thread), at switch ``interval``."""
    usleep = ctypes.CDLL(None).usleep
    before = sys.getswitchinterval()
    sys.setswitchinterval(interval)
    stop = threading.Event()
    other = threading.Thread(target=_busy, args=(share, stop)) if share else None
    try:
        if other is not None:
            other.start()
        began, calls = time.perf_counter(), 0
        while time.perf_counter() - began < seconds:
            for _ in range(128):  # a block's launches
                usleep(20)
            calls += 128
        return (time.perf_counter() - began) / calls * 1e6
    finally:
        stop.set()
        if other is not None:
            other.join()
        sys.setswitchinterval(before)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=1.0, help="timed per case")
    args = parser.parse_args()
    report = {
        f"busy {share:.0%}": {
            f"{interval * 1e3:g} ms": round(microseconds_a_call(interval, share, args.seconds))
            for interval in (0.005, SWITCH_SECONDS)
        }
        for share in (0.0, 0.3, 1.0)
    }
    print(json.dumps({"us_a_call": report, "machine": machine()}, indent=1))


if __name__ == "__main__":
    main()
