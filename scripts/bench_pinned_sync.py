"""Whether a host-side memory operation waits for the GPU: each made while a kernel of about
``--seconds`` runs on a stream of its own, timed on the host.

The mjx pool's host work between two blocks overlaps the GPU's work only if none of it waits
for the GPU. CUDA lists a page-locked allocation among its implicit synchronisations, and
freeing one (cudaFreeHost) or copying from pageable memory may wait too; ``warp_stage.Staging``
lends and reuses its pinned buffers because of that. This measures each operation as the pool
used to make it (a pinned allocation, a pinned free, an index array copied from pageable
memory) and as it makes it now (a pinned buffer reused): an operation that waits takes about
the kernel's time left, one that does not takes microseconds. On a CPU every launch runs at
once, so the figures mean nothing there. Prints JSON: host milliseconds per operation (median
of ``--repeats``), the kernel's milliseconds, and the machine.

Run (a GPU host, warp installed): ``python scripts/bench_pinned_sync.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from eval.results.manifest import machine

INDICES = 16384  # an index array as wide as the widest pool


def _spin_kernel():
    import warp as wp

    @wp.kernel
    def spin(out: wp.array(dtype=float), iterations: int):
        i = wp.tid()
        x = float(i)
        for _ in range(iterations):
            x = x * 0.9999 + 1.0
        out[i] = x

    return spin


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=0.2, help="the kernel's time (s)")
    parser.add_argument("--repeats", type=int, default=5, help="times each operation")
    args = parser.parse_args()

    import warp as wp

    from eval.backends.warp_stage import Staging

    wp.config.quiet = True  # no banner
    wp.config.log_level = wp.LOG_WARNING  # no line per kernel module loaded
    device = wp.get_device("cuda:0" if wp.is_cuda_available() else "cpu")
    stream = wp.Stream(device) if device.is_cuda else None
    spin, out = _spin_kernel(), wp.zeros(1 << 16, dtype=float, device=device)
    staging = Staging(device, stream)
    pinned = device.is_cuda

    def kernel(iterations: int) -> float:
        """Queues the kernel; the seconds it runs when timed alone."""
        began = time.perf_counter()
        wp.launch(spin, dim=out.shape[0], inputs=[out, iterations], device=device, stream=stream)
        if stream is not None:
            wp.synchronize_stream(stream)
        return time.perf_counter() - began

    iterations = 1 << 10
    kernel(iterations)  # compiled and loaded
    while (alone := kernel(iterations)) < args.seconds / 4 and iterations < 1 << 30:
        iterations *= 2
    iterations = max(1, round(iterations * args.seconds / alone))
    alone = kernel(iterations)

    doomed: list = []

    def free_pinned() -> None:
        doomed.pop()  # the last reference: Warp frees it now
        gc.collect(0)

    def reused() -> None:
        scoped = contextlib.nullcontext()
        if stream is not None:
            scoped = wp.ScopedStream(stream, sync_enter=False)
        with scoped:
            staging.indices(np.arange(INDICES))

    operations = {
        "pinned allocation, 1 MB (a read-out's buffer before)": lambda: wp.empty(
            1 << 18, dtype=float, device="cpu", pinned=pinned
        ),
        "pinned free, 1 MB (a read-out's buffer delivered, before)": free_pinned,
        "index array from pageable memory, 64 kB (before)": lambda: wp.array(
            np.arange(INDICES, dtype=np.int32), dtype=int, device=device
        ),
        "index array from a reused pinned buffer, 64 kB (Staging now)": reused,
    }
    report: dict = {"kernel_ms": round(alone * 1e3, 1), "host_ms": {}}
    reused()  # its buffer made once, outside the timing
    staging.wait(staging.mark())
    for name, operation in operations.items():
        timings = []
        for _ in range(args.repeats):
            doomed.append(wp.empty(1 << 18, dtype=float, device="cpu", pinned=pinned))
            wp.launch(
                spin, dim=out.shape[0], inputs=[out, iterations], device=device, stream=stream
            )
            began = time.perf_counter()
            operation()
            timings.append(time.perf_counter() - began)
            if stream is not None:
                wp.synchronize_stream(stream)
            staging.wait(staging.mark())
            doomed.clear()
        report["host_ms"][name] = round(statistics.median(timings) * 1e3, 3)
    report["device"] = device.name
    report["machine"] = machine()
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
