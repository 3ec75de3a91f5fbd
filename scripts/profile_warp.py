"""Where MuJoCo Warp's step time goes on a GPU, on the trials ``bench_backends.py --prepare`` saved.

For each model variant and batch size: GPU time per kernel of one step (eager launches, Warp's
activity timer); the rate of the step captured once as a CUDA graph and replayed (MuJoCo Warp with
no JAX around it: the ceiling); and the mjx backend's rate on the same trials in each
``--graph-modes`` mode, with how many CUDA graphs Warp captured under JAX while it ran. A variant
changes model options (``--variant fast:iterations=10,ls_iterations=8``) to see what the solver
settings cost.
Prints one JSON line per measurement.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np

from eval.backends.mjx import MjxBackend
from eval.backends.mjx_device import CAPACITY_OVERFLOW, constraint_rows, warp_model
from eval.backends.warp_native import worlds_at

CAPTURES = collections.Counter()


def _count_captures() -> None:
    """Counts the CUDA graphs Warp captures (its JAX FFI calls ``warp.ScopedCapture``)."""
    import warp

    class CountedCapture(warp.ScopedCapture):
        def __enter__(self):
            CAPTURES["graphs"] += 1
            return super().__enter__()

    warp.ScopedCapture = CountedCapture


def _variant(model: mujoco.MjModel, options: str) -> mujoco.MjModel:
    """A copy of the model with ``key=value`` options (``model.opt`` fields) changed."""
    model = warp_model(model)
    for item in filter(None, options.split(",")):
        key, value = item.split("=")
        setattr(model.opt, key, type(getattr(model.opt, key))(float(value)))
    return model


def _warp_world(model: mujoco.MjModel, stored: dict, n: int, contacts: int):
    """MuJoCo Warp model and data of n worlds at the stored states, and time-major controls."""
    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw

    index = np.arange(n) % len(stored["states"])
    mw = mjw.put_model(model)
    # As the backend: no printing from the kernels (overflow is counted below), and the same
    # kernels, so none are built for the profile alone (~60 s on an H100).
    mw.opt.warn_overflow = 0
    dw = worlds_at(model, stored["states"][index], contacts, constraint_rows(model, contacts))
    controls = np.ascontiguousarray(stored["controls"][index].swapaxes(0, 1), dtype=np.float32)
    return mw, dw, wp.array(controls, dtype=float)


def kernel_profile(mw, dw, controls, warmup: int, top: int) -> dict:
    """GPU milliseconds per kernel of one eager step after ``warmup`` steps of the trials."""
    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw

    for t in range(warmup):
        wp.copy(dw.ctrl, controls[t])
        mjw.step(mw, dw)
    wp.synchronize()
    start = time.perf_counter()
    with wp.ScopedTimer("step", print=False, cuda_filter=wp.TIMING_ALL, synchronize=True) as timer:
        mjw.step(mw, dw)
    wall = time.perf_counter() - start
    per_kernel: dict[str, list] = collections.defaultdict(lambda: [0.0, 0])
    for result in timer.timing_results:
        per_kernel[result.name][0] += result.elapsed
        per_kernel[result.name][1] += 1
    ranked = sorted(per_kernel.items(), key=lambda item: -item[1][0])
    return {
        "eager_step_ms": round(1e3 * wall, 2),
        "gpu_ms": round(sum(v[0] for v in per_kernel.values()), 2),
        "launches": sum(v[1] for v in per_kernel.values()),
        "top": [(name[:60], round(ms, 3), count) for name, (ms, count) in ranked[:top]],
        "contacts_per_world": round(int(dw.nacon.numpy()[0]) / dw.nworld, 1),
        "solver_iterations_mean": float(dw.solver_niter.numpy().mean()),
    }


def graph_rate(mw, dw, controls, warmup: int, steps: int) -> dict:
    """Steps per second of the step captured once as a CUDA graph and replayed."""
    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw

    with wp.ScopedCapture() as capture:
        mjw.step(mw, dw)
    wp.synchronize()
    start = time.perf_counter()
    for t in range(warmup, warmup + steps):
        wp.copy(dw.ctrl, controls[t % controls.shape[0]])
        wp.capture_launch(capture.graph)
    wp.synchronize()
    seconds = time.perf_counter() - start
    return {
        "steps_per_s": round(dw.nworld * steps / seconds),
        "ms_per_step": round(1e3 * seconds / steps, 3),
        "overflow_worlds": int((dw.overflow.numpy() & CAPACITY_OVERFLOW != 0).sum()),
    }


def mjx_rate(model, stored: dict, n: int, steps: int, contacts: int, graph_mode: str) -> dict:
    """The mjx backend (impl warp) on the same trials: second-call rate and graphs captured."""
    from eval.backends import Batch

    index = np.arange(n) % len(stored["states"])
    batch = Batch(
        [model] * n,
        stored["states"][index],
        list(stored["controls"][index, :steps]),
        np.minimum(stored["checkpoints"][index], steps - 1),
    )
    backend = MjxBackend(impl="warp", chunk=n, contacts_per_world=contacts, graph_mode=graph_mode)
    backend.run(batch)
    CAPTURES.clear()
    start = time.perf_counter()
    backend.run(batch)
    seconds = time.perf_counter() - start
    return {
        "steps_per_s": round(n * steps / seconds),
        "ms_per_step": round(1e3 * seconds / steps, 3),
        "graphs_captured": CAPTURES["graphs"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("folder", type=Path, help="trials saved by bench_backends.py --prepare")
    parser.add_argument("--sizes", default="1024,4096,16384", help="worlds (comma-separated)")
    parser.add_argument("--steps", type=int, default=256, help="steps timed (256-step blocks)")
    parser.add_argument("--warmup", type=int, default=100, help="eager steps before profiling")
    parser.add_argument("--contacts", type=int, default=32, help="contact capacity per world")
    parser.add_argument("--top", type=int, default=12, help="kernels listed per profile")
    parser.add_argument("--variant", action="append", help="NAME:key=value,... model options")
    parser.add_argument("--no-mjx", action="store_true", help="skip the mjx backend timing")
    parser.add_argument(
        "--graph-modes",
        default="native,warp_staged_ex,warp_staged",
        help="mjx backend graph modes timed",
    )
    args = parser.parse_args()
    _count_captures()
    base = mujoco.MjModel.from_binary_path(str(args.folder / "scene.mjb"))
    stored = dict(np.load(args.folder / "trials.npz"))
    for variant in args.variant or ["base:"]:
        name, _, options = variant.partition(":")
        model = _variant(base, options)
        for n in (int(s) for s in args.sizes.split(",")):
            mw, dw, controls = _warp_world(model, stored, n, args.contacts)
            row = {"variant": name, "worlds": n}
            row["profile"] = kernel_profile(mw, dw, controls, args.warmup, args.top)
            row["graph"] = graph_rate(mw, dw, controls, args.warmup, args.steps)
            print(json.dumps(row), flush=True)
            for mode in [] if args.no_mjx else args.graph_modes.split(","):
                rate = mjx_rate(model, stored, n, args.steps, args.contacts, mode)
                print(json.dumps({"variant": name, "worlds": n, mode: rate}), flush=True)


if __name__ == "__main__":
    main()
