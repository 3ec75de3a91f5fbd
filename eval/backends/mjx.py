"""MJX backend: ``jax.vmap`` over trials, ``jax.lax.scan`` over steps, jitted.

Same inputs and outputs as the cpu backend. Only the sensors at each trial's checkpoints are
kept (a (trials, checkpoints, sensors) buffer carried through the scan), so memory does not grow
with the trial length; batches are chunked to a few sizes (``chunk``, or a power of two for the
last chunk, padded) so a batch shape compiles once. ``impl="warp"`` (MuJoCo Warp) is used on a
GPU when installed, else ``impl="jax"``. JAX's persistent compilation cache keeps compiled
steps across runs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from eval.backends import Batch
from eval.backends.mjx_device import (
    batched_step,
    collection_paused,
    constraint_rows,
    default_impl,
    enable_compilation_cache,
    placement,
    state_slices,
    warp_installed,
    warp_model,
)
from eval.config import RunConfigError


class MjxUnavailableError(RunConfigError):
    """JAX or MJX is missing, or the batch cannot run on MJX; the message says what to do."""


# MuJoCo Warp's capacity bits (OverflowType): a world that sets one lost contacts or constraints.
# Contact overflow is set in every world (their contacts share one buffer), constraint rows per
# world. The solver-iteration bits (1 << 9, 1 << 10) are not capacity: the result stays valid.
CAPACITY_OVERFLOW = (1 << 9) - 1
CAPACITY_RETRIES = 3  # doublings of the warp buffers before an overflowing trial is given up
BLOCK_STEPS = 256  # physics steps per jitted call; trials are padded to a multiple of it


@dataclass
class MjxStats:
    """What the backend did: compilations per batch shape, the implementation and its buffers."""

    impl: str = ""
    device: str = ""
    compiles: int = 0
    shapes: list[tuple[int, int]] = field(default_factory=list)
    world_steps: int = 0  # physics steps of all worlds, padding included
    precision: str = "float32"
    deterministic: bool = True
    contacts_per_world: int = 0
    constraints_per_world: int = 0
    overflow_retries: int = 0
    overflowed_trials: int = 0
    graph_mode: str = ""

    def record(self) -> dict:
        """The manifest's ``backend`` entry."""
        record = asdict(self)
        if self.impl == "warp":
            record["note"] = (
                "MuJoCo Warp on a GPU sums contact forces with atomics: reruns may differ in the "
                "last bits, so outcomes near a threshold can flip between runs"
            )
        return record


class MjxBackend:
    """Runs batches on every local JAX device, the trials split evenly between them.

    A chunk of trials is stepped in blocks of ``BLOCK_STEPS`` (a jitted scan), the state staying
    on the device between blocks, so one compilation serves every trial length and object of one
    model structure; the host prepares the next block's controls while the device steps.
    """

    name = "mjx"

    def __init__(
        self,
        impl: str | None = None,
        chunk: int = 4096,
        contacts_per_world: int = 64,
        graph_mode: str | None = None,
    ) -> None:
        try:
            import jax
            from mujoco import mjx  # noqa: F401
        except ImportError as exc:
            raise MjxUnavailableError(
                f"the mjx backend needs jax and mujoco-mjx ({exc}); pip install graspeval"
            ) from exc
        if impl == "warp" and not warp_installed():
            raise MjxUnavailableError(
                "mjx impl warp needs MuJoCo Warp: pip install 'graspeval[warp]', or use impl jax"
            )
        enable_compilation_cache()
        self.impl = impl or default_impl()
        if self.impl == "warp":
            import warp

            warp.config.quiet = True  # no banner
            warp.config.log_level = warp.LOG_WARNING  # no line per kernel module loaded
        graph_mode = graph_mode and graph_mode.lower()
        on_cpu = jax.default_backend() != "gpu"
        if self.impl == "warp" and on_cpu and graph_mode not in (None, "auto", "none"):
            raise MjxUnavailableError(
                f"mjx graph mode {graph_mode} captures CUDA graphs: it needs a GPU (here: auto "
                "or none)"
            )
        self.chunk = chunk
        self.graph_mode = graph_mode
        self.stats = MjxStats(impl=self.impl, contacts_per_world=contacts_per_world)
        self._functions: tuple | None = None

    def record(self) -> dict:
        """The manifest's ``backend`` entry."""
        return {"name": self.name, **self.stats.record()}

    def run(self, batch: Batch) -> np.ndarray:
        """Sensor data (n, k, nsensordata) at each trial's checkpoints; NaN from divergence on,
        and for a trial whose contacts outgrew the warp buffers after every retry.

        Trials are chunked in order of length, so a chunk steps only as long as its own longest
        trial; a chunk holds ``chunk`` worlds, or the power of two that fits its trials (few batch
        shapes to compile). A trial whose contacts outgrew the buffers runs again (with the
        others that did) on buffers twice as large."""
        import jax

        model = self._model(batch)
        devices = jax.devices()
        self.stats.device = str(devices[0])
        self.stats.deterministic = not (self.impl == "warp" and devices[0].platform == "gpu")
        n = len(batch.controls)
        lengths = np.array([len(c) for c in batch.controls])
        order = np.argsort(lengths, kind="stable")
        shard, replicate = placement(devices)
        mx = replicate(self._put_model(model))
        out = np.empty((n, batch.checkpoints.shape[1], model.nsensordata))
        templates: dict[int, object] = {}
        chunks = [order[start : start + self.chunk] for start in range(0, n, self.chunk)]
        while chunks:
            trials = chunks.pop(0)
            size = min(self.chunk, 1 << (len(trials) - 1).bit_length())
            size += -size % len(devices)  # every device gets the same share of a chunk
            rows = np.resize(trials, size)  # padded with repeated trials
            if size not in templates:
                templates[size] = replicate(self._template(model, size // len(devices)))
            with collection_paused():
                sensors, overflow = self._chunk(
                    self._per_world(mx, batch.shared, rows, shard),
                    templates[size],
                    batch,
                    rows,
                    lengths[trials].max(),
                    shard,
                )
            out[trials] = sensors[: len(trials)]
            lost = (overflow[: len(trials)] & CAPACITY_OVERFLOW) != 0
            if not lost.any():
                continue
            if self.stats.overflow_retries < CAPACITY_RETRIES:  # buffers stay doubled
                self.stats.overflow_retries += 1
                self.stats.contacts_per_world *= 2
                templates.clear()
                chunks.insert(0, trials[lost])  # only those trials run again
            else:
                out[trials[lost]] = np.nan
                self.stats.overflowed_trials += int(lost.sum())
        return out

    @property
    def pads_objects(self) -> bool:
        """Whether trials of different objects (see ``mjcf.padded``) can share a batch."""
        return self.impl == "warp"

    def _model(self, batch: Batch) -> mujoco.MjModel:
        """The one model the batch's trials are simulated on (per-world values aside)."""
        if batch.shared is not None:
            if not self.pads_objects:
                raise MjxUnavailableError(
                    "trials of several objects, or with mass/friction jitter, share a batch "
                    "only under MuJoCo Warp: --mjx-impl warp, or the cpu backend"
                )
            return warp_model(batch.shared.model)
        model = batch.models[0]
        if any(m is not model for m in batch.models):
            raise MjxUnavailableError(
                "the mjx backend runs one model per batch unless its trials come padded to one "
                "structure (mjcf.padded); mass/friction jitter needs that, or the cpu backend"
            )
        return warp_model(model) if self.impl == "warp" else model

    @staticmethod
    def _per_world(mx, shared, rows: np.ndarray, shard):
        """The device model with the chunk's per-world fields (MuJoCo Warp indexes a model
        array with a leading world axis by world; its layouts may differ from MuJoCo's)."""
        if shared is None:
            return mx
        arrays = {}
        for name in shared.values[0]:
            like = getattr(mx, name)
            stacked = np.stack([shared.values[r][name] for r in rows])
            arrays[name] = shard(stacked.reshape(len(rows), *like.shape).astype(like.dtype))
        return mx.replace(**arrays)

    def _put_model(self, model: mujoco.MjModel):
        """The model on the device; under warp with the chosen CUDA graph capture mode, and
        without Warp's per-step overflow printing (this backend reads the bits and reports)."""
        import jax
        from mujoco import mjx

        if self.impl != "warp":
            return mjx.put_model(model, impl=self.impl)
        import warp

        name = self.graph_mode
        if name in (None, "auto"):
            # Measured on an H100: the default (WARP) mode captured a new CUDA graph at every
            # step of the scan (its buffers move), ~20 ms each, 10x the step's own 2.2 ms;
            # staged mode captures once and copies the buffers in. On a CPU, MJX's own choice.
            name = "warp_staged" if jax.default_backend() == "gpu" else None
        self.stats.graph_mode = name or "default"
        mode = name and getattr(warp.JaxCallableGraphMode, name.upper())
        mx = mjx.put_model(model, impl="warp", graph_mode=mode)
        quiet = mx.opt.replace(_impl=mx.opt._impl.replace(warn_overflow=0))
        return mx.replace(opt=quiet)

    def _template(self, model: mujoco.MjModel, worlds: int):
        """The data every trial starts from; warp's contact buffer is shared by the worlds of
        one device, its constraint rows are per world."""
        from mujoco import mjx

        if self.impl != "warp":
            return mjx.put_data(model, mujoco.MjData(model), impl=self.impl)
        contacts = self.stats.contacts_per_world
        self.stats.constraints_per_world = constraint_rows(model, contacts)
        return mjx.put_data(
            model,
            mujoco.MjData(model),
            impl="warp",
            naconmax=worlds * contacts,
            njmax=self.stats.constraints_per_world,
        )

    def _chunk(self, mx, template, batch: Batch, rows: np.ndarray, longest: int, shard):
        """Sensors (size, k, nsensordata) and warp's overflow bits (size,) of one chunk."""
        import jax.numpy as jnp

        init, block = self._compiled()
        states = batch.initial_states[rows]
        slices = state_slices(batch.models[0])
        data = init(
            mx,
            template,
            shard(states[:, slices["qpos"]]),
            shard(states[:, slices["qvel"]]),
            shard(states[:, slices["act"]]),
        )
        checkpoints = shard(batch.checkpoints[rows])
        buffer = shard(np.zeros((len(rows), batch.checkpoints.shape[1], data.sensordata.shape[1])))
        diverged = shard(np.zeros(len(rows), dtype=bool))
        controls = batch.padded_controls(rows, longest + -longest % BLOCK_STEPS, np.float32)
        self.stats.world_steps += controls.shape[0] * controls.shape[1]
        for t0 in range(0, controls.shape[1], BLOCK_STEPS):
            step_controls = np.ascontiguousarray(controls[:, t0 : t0 + BLOCK_STEPS].swapaxes(0, 1))
            data, buffer, diverged = block(
                mx, data, buffer, diverged, shard(step_controls, axis=1), jnp.int32(t0), checkpoints
            )
        if self.impl == "warp":
            overflow = np.asarray(data._impl.overflow).astype(int)
        else:
            overflow = np.zeros(len(rows), int)
        return np.asarray(buffer, dtype=float), overflow

    def _compiled(self):
        """The jitted (init, block) pair; each trace of the block counts as a compilation."""
        if self._functions:
            return self._functions
        import jax
        import jax.numpy as jnp
        from mujoco import mjx

        step_all = batched_step(self.impl)

        def init(mx, template, qpos, qvel, act):
            def one(qpos, qvel, act):
                return mjx.forward(mx, template.replace(qpos=qpos, qvel=qvel, act=act))

            return jax.vmap(one)(qpos, qvel, act)

        def block(mx, data, buffer, diverged, controls, t0, checkpoints):
            self.stats.compiles += 1
            self.stats.shapes.append((controls.shape[1], controls.shape[0]))

            def step(carry, inputs):
                data, buffer, diverged = carry
                t, ctrl = inputs
                data = step_all(mx, data.replace(ctrl=ctrl))
                diverged = diverged | ~jnp.all(jnp.isfinite(data.qpos), axis=1)
                reading = jnp.where(diverged[:, None], jnp.nan, data.sensordata)
                hit = (checkpoints == t)[:, :, None]
                return (data, jnp.where(hit, reading[:, None, :], buffer), diverged), None

            times = t0 + jnp.arange(controls.shape[0], dtype=jnp.int32)
            (data, buffer, diverged), _ = jax.lax.scan(
                step, (data, buffer, diverged), (times, controls)
            )
            return data, buffer, diverged

        self._functions = jax.jit(init), jax.jit(block, donate_argnums=(1, 2))
        return self._functions
