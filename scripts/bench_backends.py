"""Backend benchmark for a GPU host: mjx (jax and warp) against raw ``mjx.step`` and the cpu
backend on the host's cores, on the same trials.

Two steps, so the GPU host needs no renderer: ``--prepare DIR`` (anywhere) renders, plans and
solves the IK of real trials of the tube, rolls each out in C MuJoCo to the moment the gripper
has closed, and saves the compiled model (.mjb) with those states and the controls that follow
(lift, transport, hold: the object in hand, the contact-rich part); ``--run DIR`` (on the GPU
host) tiles them to each batch size and times ``--steps`` physics steps of each backend.
Prints JSON with the device. ``--runs CPU_RUN MJX_RUN``: two ``graspeval run`` folders of the same
trials (e.g. ``offline_gpu.sh both``'s) set side by side, end to end: each run's trials' wall and
rows a second, the host's planning rate, the pool's world steps a trial step, world and trial
steps a second and GPU busy share, and the ratio (``graspeval compare``'s speed section).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np

from eval.backends import Batch
from eval.results.manifest import machine


def prepare(folder: Path, trials: int, keep_steps: int = 2000) -> None:
    from eval.config import RunConfig
    from eval.timer import Timer
    from eval.trial.objects import prepare_objects
    from eval.trial.prepare import prepare_trials
    from eval.trial.protocol import ProtocolConfig
    from eval.trial.sampling import sample_trials

    config = RunConfig(objects=("tube",), poses=2, reps=trials // 2, methods=("denoun",))
    item = prepare_objects(config, Timer())["tube"]
    specs = sample_trials({"tube": len(item.resting)}, 2, trials // 2, 0, item.built.cell)

    _, pending = prepare_trials(item, specs, config, ProtocolConfig(), Timer())
    from mujoco import rollout

    from eval.trial.protocol import CHECKPOINTS

    model = item.built.model
    closed = CHECKPOINTS.index("closed")
    states, controls, marks = [], [], []
    for p in pending:
        split = int(p.checkpoints[closed]) + 1
        path, _ = rollout.rollout(
            model, mujoco.MjData(model), p.state[None], p.controls[None, :split]
        )
        states.append(path[0, -1])
        controls.append(p.controls[split : split + keep_steps])
        marks.append(np.clip(p.checkpoints - split, 0, keep_steps - 1))
    length = min(len(c) for c in controls)
    folder.mkdir(parents=True, exist_ok=True)
    mujoco.mj_saveModel(model, str(folder / "scene.mjb"), None)
    np.savez_compressed(
        folder / "trials.npz",
        states=np.array(states),
        controls=np.array([c[:length] for c in controls], dtype=np.float32),
        checkpoints=np.minimum(np.array(marks), length - 1),
    )
    print(f"prepared {len(pending)} trials in {folder}")


def _tile(stored, n: int, steps: int, model) -> Batch:
    index = np.arange(n) % len(stored["states"])
    controls = stored["controls"][index, :steps]
    marks = np.minimum(stored["checkpoints"][index], steps - 1)
    return Batch([model] * n, stored["states"][index], list(controls), marks)


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def run(
    folder: Path,
    sizes: list[int],
    steps: int,
    impls: list[str],
    cpu_trials: int,
    graph_mode: str | None = None,
    raw: bool = True,
) -> dict:
    import jax

    from eval.backends.cpu import CpuBackend
    from eval.backends.mjx import MjxBackend

    model = mujoco.MjModel.from_binary_path(str(folder / "scene.mjb"))
    stored = dict(np.load(folder / "trials.npz"))
    report: dict = {"device": str(jax.devices()[0]), "steps": steps, "mjx": {}, "raw_mjx_step": {}}
    for impl in impls:
        for n in sizes:
            batch = _tile(stored, n, steps, model)
            backend = MjxBackend(impl=impl, chunk=n, graph_mode=graph_mode)
            first = _timed(lambda b=batch, k=backend: k.run(b))
            second = _timed(lambda b=batch, k=backend: k.run(b))
            stats = jax.devices()[0].memory_stats() or {}
            report["mjx"][f"{impl}/{n}"] = {
                "first_call_s": round(first, 1),
                "steps_per_s": round(n * steps / second),
                "compile_s_estimate": round(first - second, 1),
                "peak_device_bytes": stats.get("peak_bytes_in_use"),
                "graph_mode": backend.stats.graph_mode,
            }
            if backend.stats.graph_mode == "native" and jax.default_backend() == "gpu":
                import warp  # the native mode's memory is Warp's own pool, not JAX's

                peak = warp.get_mempool_used_mem_high("cuda:0")
                report["mjx"][f"{impl}/{n}"]["peak_device_bytes"] = peak
            print(json.dumps({f"{impl}/{n}": report["mjx"][f"{impl}/{n}"]}), flush=True)
            if raw:  # the ratio the backend is held to, at each size
                report["raw_mjx_step"][f"{impl}/{n}"] = _raw_step(model, stored, n, steps, impl)
                print(json.dumps({"raw": report["raw_mjx_step"][f"{impl}/{n}"]}), flush=True)
    cpu_batch = _tile(stored, cpu_trials, steps, model)
    seconds = _timed(lambda: CpuBackend().run(cpu_batch))
    report["cpu_backend"] = {
        "trials": cpu_trials,
        "threads": os.cpu_count(),
        "steps_per_s": round(cpu_trials * steps / seconds),
    }
    report["machine"] = machine()
    return report


def _raw_step(model, stored, n: int, steps: int, impl: str) -> dict:
    """mjx.step over the batch under one scan, no checkpoints or blocks: the backend's ceiling."""
    import jax
    import jax.numpy as jnp

    from eval.backends.mjx import MjxBackend
    from eval.backends.mjx_device import batched_step, constraint_rows, state_slices, warp_model

    if impl == "warp":
        model = warp_model(model)
    # The ceiling is MJX's own JAX step; on one GPU the backend would choose graph mode native,
    # which steps without JAX, so the JAX path's staged capture is named.
    on_gpu = impl == "warp" and jax.default_backend() == "gpu"
    backend = MjxBackend(impl=impl, graph_mode="warp_staged" if on_gpu else None)
    mx = backend._jax.put_model(model)
    contacts = backend.stats.contacts_per_world
    template = backend._jax.template(model, n, contacts, constraint_rows(model, contacts))
    init, _ = backend._jax.compiled()
    step = batched_step(impl)
    index = np.arange(n) % len(stored["states"])
    parts = {k: jnp.asarray(stored["states"][index, s]) for k, s in state_slices(model).items()}
    ctrl = jnp.asarray(stored["controls"][index, :steps].swapaxes(0, 1))  # time-major for scan

    # The model and template go in as arguments: closed over, they would be constants of the
    # executable, which Warp's staged CUDA graph failed to update on an H100 ("invalid argument").
    def rollout(mx, template, qpos, qvel, act, ctrl):
        start = init(mx, template, qpos, qvel, act)
        scan = jax.lax.scan(lambda d, c: (step(mx, d.replace(ctrl=c)), None), start, ctrl)
        return scan[0].qpos

    rollout = jax.jit(rollout)
    args = (mx, template, parts["qpos"], parts["qvel"], parts["act"], ctrl)
    jax.block_until_ready(rollout(*args))
    seconds = _timed(lambda: jax.block_until_ready(rollout(*args)))
    return {"worlds": n, "steps_per_s": round(n * steps / seconds)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--prepare", type=Path, help="folder to write prepared trials to")
    parser.add_argument("--trials", type=int, default=64, help="distinct trials to prepare")
    parser.add_argument("--run", type=Path, help="folder of prepared trials to time")
    parser.add_argument("--sizes", default="1024,4096", help="batch sizes (comma-separated)")
    parser.add_argument("--steps", type=int, default=1000, help="physics steps timed per batch")
    parser.add_argument(
        "--impls", default="jax", help="mjx implementations (jax,warp; none: the cpu backend only)"
    )
    parser.add_argument("--cpu-trials", type=int, default=256, help="trials for the cpu backend")
    parser.add_argument("--graph-mode", help="warp CUDA graph mode (WARP, WARP_STAGED, ...)")
    parser.add_argument("--no-raw", action="store_true", help="skip the raw mjx.step ceiling")
    parser.add_argument(
        "--runs",
        nargs=2,
        type=Path,
        metavar=("CPU_RUN", "MJX_RUN"),
        help="two run folders of the same trials: their speeds side by side",
    )
    args = parser.parse_args()
    if args.runs:
        from eval.reports.compare import compare_runs

        print(json.dumps(compare_runs(*args.runs)["speed"], indent=2))
    if args.prepare:
        prepare(args.prepare, args.trials)
    if args.run:
        sizes = [int(s) for s in args.sizes.split(",")]
        report = run(
            args.run,
            sizes,
            args.steps,
            [impl for impl in args.impls.split(",") if impl != "none"],
            args.cpu_trials,
            args.graph_mode,
            not args.no_raw,
        )
        print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
