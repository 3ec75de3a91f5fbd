"""What the pool's host work between two blocks costs, and whether the GPU goes on meanwhile.

The pool (``eval.backends.warp_pool``) queues a block of steps and then, while the GPU runs it,
does its host work for the next: a new width captured, trials' rows uploaded, sensors read
out, now and then a new set of worlds. Each operation here is timed right after a block is
queued: its host seconds, then the seconds the host still waits for that block. An operation
that lets the GPU go on leaves about the block's time less its own to wait; one that waits for
the GPU (a synchronising copy, say) leaves none, and in a run its seconds are the GPU's idle.

Runs on the prepared tube trials of ``bench_backends.py --prepare DIR`` (a GPU host; on a CPU
every launch runs at once, so the overlap figures mean nothing there). Prints JSON.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np

from eval.results.manifest import machine


def probe(folder: Path, capacity: int, width: int, contacts: int, steps: int) -> dict:
    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw

    from eval.backends.mjx_device import constraint_rows, warp_model
    from eval.backends.warp_stage import Staging
    from eval.backends.warp_worlds import Worlds, move_rows, on_stream, trial_rows

    model = warp_model(mujoco.MjModel.from_binary_path(str(folder / "scene.mjb")))
    stored = dict(np.load(folder / "trials.npz"))
    device = wp.get_device("cuda:0" if wp.is_cuda_available() else "cpu")
    stream = wp.Stream(device) if device.is_cuda else None
    rows = constraint_rows(model, contacts)
    report: dict = {"device": device.name, "capacity": capacity, "block_steps": steps}
    with on_stream(device, stream):
        device_model = mjw.put_model(model)
        staging = Staging(device, stream)

        def new_set(stepped: int) -> Worlds:
            worlds = Worlds(
                model, device_model, (), capacity, 1024, 1, contacts, rows, stream,
                stepped=stepped,
            )  # fmt: skip
            states = stored["states"][np.arange(capacity) % len(stored["states"])]
            every = staging.indices(np.arange(capacity))
            for name, values in trial_rows(model, states).items():  # the tube's closed grasps
                if name in worlds.rows:
                    target = worlds.rows[name]
                    staged = staging.upload(name, values.reshape(capacity, -1), target.dtype)
                    move_rows(staged, every, target, every)
            return worlds

        worlds = new_set(width)
        for _ in range(8):  # the step's first replays (module loads, graph upload) untimed
            worlds.replay()
        wp.synchronize_device(device)

        def block() -> None:
            for _ in range(steps):
                worlds.replay()

        began = time.perf_counter()
        block()
        wp.synchronize_device(device)
        report["block_s"] = round(time.perf_counter() - began, 4)
        widths = iter(range(width - width // 24, 0, -max(1, width // 24)))  # 256 at 6,144
        controls = np.zeros((Staging.rows_per_upload, 1024 * model.nu), np.float32)
        operations = {
            "capture a new width (use)": lambda: worlds.use(next(widths)),
            "a width captured before (use)": lambda: worlds.use(worlds.width),
            "gc.collect()": gc.collect,
            "gc.collect(1)": lambda: gc.collect(1),
            "indices of 512 worlds": lambda: staging.indices(np.arange(512)),
            "upload of 512 trials' controls": lambda: staging.upload(
                "controls", controls, worlds.rows["controls"].dtype
            ),
            "download of 512 worlds' sensors": lambda: staging.give_back(  # as the pool does
                staging.download(worlds.rows["out"], staging.indices(np.arange(512)))
            ),
            "a new set of worlds": lambda: new_set(worlds.width),
        }
        report["operations"] = {}
        for name, operation in operations.items():
            timings = []
            for _ in range(3):
                block()
                began = time.perf_counter()
                operation()
                host = time.perf_counter() - began
                wp.synchronize_device(device)
                left = time.perf_counter() - began - host
                timings.append({"host_s": round(host, 4), "then_waited_s": round(left, 4)})
            report["operations"][name] = timings
            print(json.dumps({name: timings}), flush=True)
    report["machine"] = machine()
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="prepared trials (bench_backends --prepare)")
    parser.add_argument("--capacity", type=int, default=8192, help="worlds allocated")
    parser.add_argument("--width", type=int, default=6144, help="worlds stepped at first")
    parser.add_argument("--contacts", type=int, default=64, help="contacts a world")
    parser.add_argument("--steps", type=int, default=256, help="steps a block")
    args = parser.parse_args()
    if not (0 < args.width <= args.capacity):
        sys.exit(f"--width must be 1 to --capacity ({args.capacity}), got {args.width}")
    print(json.dumps(probe(args.folder, args.capacity, args.width, args.contacts, args.steps)))


if __name__ == "__main__":
    main()
