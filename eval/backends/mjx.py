"""MJX backend: ``jax.vmap`` over trials, ``jax.lax.scan`` over steps, jitted.

Same inputs and outputs as the cpu backend. Only the sensors at each trial's checkpoints are
kept (a (trials, checkpoints, sensors) buffer carried through the scan), so memory does not grow
with the trial length; batches are chunked to a fixed size (the last one padded) so one batch
shape compiles once. ``impl="warp"`` (MuJoCo Warp) is used on a GPU when installed, else
``impl="jax"``. JAX's persistent compilation cache keeps compiled steps across runs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from eval.backends import Batch
from eval.config import RunConfigError

_PARTS = (
    mujoco.mjtState.mjSTATE_TIME,
    mujoco.mjtState.mjSTATE_QPOS,
    mujoco.mjtState.mjSTATE_QVEL,
    mujoco.mjtState.mjSTATE_ACT,
)


class MjxUnavailableError(RunConfigError):
    """JAX or MJX is missing, or the batch cannot run on MJX; the message says what to do."""


@dataclass
class MjxStats:
    """What the backend did: compilations per batch shape and the implementation used."""

    impl: str = ""
    device: str = ""
    compiles: int = 0
    shapes: list[tuple[int, int]] = field(default_factory=list)


def _state_slices(model: mujoco.MjModel) -> dict[str, slice]:
    """Where time, qpos, qvel and act lie in a STATE_SPEC vector (parts are in bit order)."""
    slices, start = {}, 0
    for name, part in zip(("time", "qpos", "qvel", "act"), _PARTS, strict=True):
        size = mujoco.mj_stateSize(model, part)
        slices[name] = slice(start, start + size)
        start += size
    return slices


def enable_compilation_cache() -> Path:
    """Points JAX's persistent compilation cache at ~/.cache/graspeval/jax (or $GRASPEVAL_CACHE)."""
    import jax

    root = Path(os.environ.get("GRASPEVAL_CACHE") or Path.home() / ".cache" / "graspeval")
    path = root / "jax"
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return path


def default_impl() -> str:
    """``warp`` on a GPU with MuJoCo Warp installed, else ``jax``."""
    import jax

    if jax.default_backend() == "gpu":
        try:
            import mujoco_warp  # noqa: F401
            import warp  # noqa: F401
        except ImportError:
            return "jax"
        return "warp"
    return "jax"


def _placement(devices: list):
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


class MjxBackend:
    """Runs batches on every local JAX device, the trials split evenly between them."""

    name = "mjx"

    def __init__(self, impl: str | None = None, chunk: int = 4096) -> None:
        try:
            import jax  # noqa: F401
            from mujoco import mjx  # noqa: F401
        except ImportError as exc:
            raise MjxUnavailableError(
                f"the mjx backend needs jax and mujoco-mjx ({exc}); pip install graspeval"
            ) from exc
        enable_compilation_cache()
        self.impl = impl or default_impl()
        self.chunk = chunk
        self.stats = MjxStats(impl=self.impl)
        self._compiled: dict[tuple, object] = {}

    def run(self, batch: Batch) -> np.ndarray:
        """Sensor data (n, k, nsensordata) at each trial's checkpoints; NaN from divergence on."""
        import jax
        from mujoco import mjx

        model = batch.models[0]
        if any(m is not model for m in batch.models):
            raise MjxUnavailableError(
                "the mjx backend runs one model per batch: mass/friction jitter is cpu-only"
            )
        self.stats.device = str(jax.devices()[0])
        mx = mjx.put_model(model, impl=self.impl)
        template = mjx.put_data(model, mujoco.MjData(model), impl=self.impl)
        slices = _state_slices(model)
        controls = batch.padded_controls().astype(np.float32)
        n, steps, _ = controls.shape
        devices = jax.devices()
        size = min(self.chunk, n)
        size += -size % len(devices)  # every device gets the same share of a chunk
        shard, replicate = _placement(devices)
        mx, template = replicate(mx), replicate(template)
        rollout = self._rollout(mx, template, size, steps, batch.checkpoints.shape[1])
        out = np.empty((n, batch.checkpoints.shape[1], model.nsensordata))
        for start in range(0, n, size):
            stop = min(start + size, n)
            pad = size - (stop - start)
            states = np.pad(batch.initial_states[start:stop], ((0, pad), (0, 0)), mode="edge")
            ctrl = np.pad(controls[start:stop], ((0, pad), (0, 0), (0, 0)), mode="edge")
            marks = np.pad(batch.checkpoints[start:stop], ((0, pad), (0, 0)), mode="edge")
            result = rollout(
                mx,
                template,
                shard(states[:, slices["qpos"]]),
                shard(states[:, slices["qvel"]]),
                shard(states[:, slices["act"]]),
                shard(ctrl.transpose(1, 0, 2), axis=1),
                shard(marks),
            )
            out[start:stop] = np.asarray(result)[: stop - start]
        return out

    def _rollout(self, mx, template, size: int, steps: int, marks: int):
        """The jitted batch rollout for one batch shape (compiled on first use)."""
        import jax
        import jax.numpy as jnp
        from mujoco import mjx

        key = (size, steps, marks)
        if key in self._compiled:
            return self._compiled[key]

        def one(mx, template, qpos, qvel, act, checkpoints, controls):
            data = template.replace(qpos=qpos, qvel=qvel, act=act)
            data = mjx.forward(mx, data)
            buffer = jnp.zeros((checkpoints.shape[0], data.sensordata.shape[0]))

            def step(carry, inputs):
                data, buffer, diverged = carry
                t, ctrl = inputs
                data = mjx.step(mx, data.replace(ctrl=ctrl))
                diverged = diverged | ~jnp.all(jnp.isfinite(data.qpos))
                reading = jnp.where(diverged, jnp.nan, data.sensordata)
                buffer = jnp.where((checkpoints == t)[:, None], reading[None], buffer)
                return (data, buffer, diverged), None

            (_, buffer, _), _ = jax.lax.scan(
                step, (data, buffer, jnp.array(False)), (jnp.arange(controls.shape[0]), controls)
            )
            return buffer

        batched = jax.vmap(one, in_axes=(None, None, 0, 0, 0, 0, 1))
        compiled = jax.jit(
            lambda mx, template, qpos, qvel, act, controls, checkpoints: batched(
                mx, template, qpos, qvel, act, checkpoints, controls
            )
        )
        self._compiled[key] = compiled
        self.stats.compiles += 1
        self.stats.shapes.append((size, steps))
        return compiled
