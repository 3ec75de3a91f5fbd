"""Where and how the mjx backend runs: JAX's compilation cache and devices, the implementation
choice, MuJoCo Warp's model copy and batched step, and the state layout the backends exchange.
"""

from __future__ import annotations

import copy
import gc
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mujoco
import numpy as np

# MuJoCo Warp allocates its own device memory beside JAX's: JAX must not take 75 % up front.
# (Read when JAX starts its backend, so this module is imported before anything runs on JAX.)
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

BLOCK_STEPS = 256  # physics steps per jitted call (or control upload); trials padded to it
# A pool's block: its worlds' ends and stops are seen at the end of a block, so a world whose
# trial ended or settled steps on to it (a settled one a block more). At 256 steps that was
# nearly all of the 1.12-1.14 world steps a trial step of the H100 runs. The host's work
# between two blocks (a width's capture 20-25 ms there, an upload of trials' controls) stays
# well under a block of 128 steps, 0.14 s at the narrowest pool.
POOL_BLOCK_STEPS = 128

# MuJoCo Warp's capacity bits (OverflowType): a world that sets one lost contacts or constraints.
# Contact overflow is set in every world (their contacts share one buffer), constraint rows per
# world. The solver-iteration bits (1 << 9, 1 << 10) are not capacity: the result stays valid.
CAPACITY_OVERFLOW = (1 << 9) - 1
CAPACITY_RETRIES = 3  # doublings of the warp buffers before an overflowing trial is given up

_PARTS = (
    mujoco.mjtState.mjSTATE_TIME,
    mujoco.mjtState.mjSTATE_QPOS,
    mujoco.mjtState.mjSTATE_QVEL,
    mujoco.mjtState.mjSTATE_ACT,
)


def state_slices(model: mujoco.MjModel) -> dict[str, slice]:
    """Where time, qpos, qvel and act lie in a STATE_SPEC vector (parts are in bit order)."""
    slices, start = {}, 0
    for name, part in zip(("time", "qpos", "qvel", "act"), _PARTS, strict=True):
        size = mujoco.mj_stateSize(model, part)
        slices[name] = slice(start, start + size)
        start += size
    return slices


def block_padded(steps: int) -> int:
    """``steps`` rounded up to whole blocks: how long a chunk really steps."""
    return steps + -steps % BLOCK_STEPS


def control_blocks(batch, rows: np.ndarray, steps: int) -> Iterator[tuple[int, np.ndarray]]:
    """(first step, (BLOCK_STEPS, len(rows), nu) float32 controls, time-major) of each block of
    the trials ``rows``, ``steps`` long (each holds its last control to the end)."""
    controls = batch.padded_controls(rows, block_padded(steps), np.float32)
    for t0 in range(0, controls.shape[1], BLOCK_STEPS):
        yield t0, np.ascontiguousarray(controls[:, t0 : t0 + BLOCK_STEPS].swapaxes(0, 1))


def enable_compilation_cache() -> Path:
    """Points JAX's persistent compilation cache at ~/.cache/graspeval/jax (or $GRASPEVAL_CACHE)."""
    import jax

    root = Path(os.environ.get("GRASPEVAL_CACHE") or Path.home() / ".cache" / "graspeval")
    path = root / "jax"
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return path


def warp_installed() -> bool:
    """MJX ships MuJoCo Warp; it runs once ``warp-lang`` is installed."""
    try:
        import warp  # noqa: F401
    except ImportError:
        return False
    return True


def default_impl() -> str:
    """``warp`` on a GPU with ``warp-lang`` installed, else ``jax``."""
    import jax

    return "warp" if jax.default_backend() == "gpu" and warp_installed() else "jax"


def batched_step(impl: str):
    """``mjx.step`` over a batch of worlds (leading axis). MuJoCo Warp steps a batch natively;
    vmapping it would copy its contact buffer, which the worlds share, into every world."""
    import jax
    from mujoco import mjx

    return mjx.step if impl == "warp" else jax.vmap(mjx.step, in_axes=(None, 0))


def warp_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy MuJoCo Warp accepts: it has no autoreset to disable (it never resets a NaN state,
    which is what disabling it means here)."""
    model = copy.copy(model)
    model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return model


def constraint_rows(model: mujoco.MjModel, contacts: int) -> int:
    """MuJoCo Warp's constraint rows a world needs for ``contacts`` contacts: elliptic cones
    take up to 6 rows a contact (condim 6), plus the joint and tendon limits."""
    return 6 * contacts + model.njnt + model.ntendon


@contextmanager
def collection_paused() -> Iterator[None]:
    """No garbage collection while Warp may be capturing a CUDA graph: an object freed then (an
    old compiled step, say) frees device memory mid-capture, which breaks it (seen on an H100:
    CUDA_ERROR_STREAM_CAPTURE_UNSUPPORTED). Garbage waits for the collector after the capture:
    a full collection first took 0.4 s of this VM's host (``scripts/bench_width_change.py``),
    where the capture took 2 ms, and a pool captures a step at every width it takes."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


# Python's thread switch interval while the pool's thread tends the GPU (Python's default: 5 ms)
SWITCH_SECONDS = 2e-4


@contextmanager
def quick_thread_switches() -> Iterator[None]:
    """Python's thread switch interval at most ``SWITCH_SECONDS`` inside, as before after it.

    Each Warp call of the pool's thread (a block is 128 graph launches, then its copies and
    read-outs) lets go of the GIL, and getting it back from a thread running Python (the main
    thread taking the workers' trials into batches) waits out that interval. On an H200 host
    (2026-12-25) queueing a block (128 graph launches) took ~140 ms of the host while trials
    came, and the GPU idled 15-45 % of that time (this wait one of two causes that fit; the
    other, pinned buffers made per copy, is ``warp_stage``'s). ``bench_switch_interval.py`` shows
    the wait on this VM: a C call of 0.11 ms alone (``usleep(20)``) took 5.3 ms beside a thread
    running Python at 5 ms, 0.45 ms at 0.2 ms."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(min(before, SWITCH_SECONDS))
    try:
        yield
    finally:
        sys.setswitchinterval(before)


def placement(devices: list):
    """(shard, replicate): arrays split along their trial axis over the devices, and pytrees
    (model, template data) copied to every device. One device: plain transfers."""
    import jax
    import jax.numpy as jnp
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    if len(devices) == 1:
        return (lambda array, axis=0: jnp.asarray(array)), (lambda tree: tree)
    mesh = Mesh(np.array(devices), ("trials",))

    def shard(array: np.ndarray, axis: int = 0):
        spec = [None] * array.ndim
        spec[axis] = "trials"
        return jax.device_put(array, NamedSharding(mesh, PartitionSpec(*spec)))

    def replicate(tree):
        return jax.device_put(tree, NamedSharding(mesh, PartitionSpec()))

    return shard, replicate
