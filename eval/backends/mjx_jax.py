"""The mjx backend's JAX path: ``mjx.step`` over the worlds (``jax.vmap``, or MuJoCo Warp's
batch), ``jax.lax.scan`` over a block of steps, jitted once per batch shape; the state stays on
the device between blocks and only the checkpoint sensors come back."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from eval.backends.batch import Batch
from eval.backends.mjx_device import batched_step, control_blocks, placement, state_slices

if TYPE_CHECKING:
    from eval.backends.mjx_stats import MjxStats


class JaxSteps:
    """Jitted (init, block) functions of one implementation, kept for every batch of a run.

    Args:
        impl: ``"jax"`` or ``"warp"``.
        graph_mode: MuJoCo Warp's CUDA graph mode under JAX (``None``/``"auto"``: staged on
            a GPU, MJX's default on a CPU).
        stats: the backend's record; compilations, shapes and the graph mode go into it.
    """

    def __init__(self, impl: str, graph_mode: str | None, stats: MjxStats) -> None:
        self.impl = impl
        self.graph_mode = graph_mode
        self.stats = stats
        self._functions: tuple | None = None

    def chunks(self, model: mujoco.MjModel, batch: Batch, devices: list):
        """``simulate(rows, steps, contacts, constraint_rows)``: sensors and overflow bits of a
        chunk of ``batch`` on ``devices`` (buffers for that many contacts and constraint rows a
        world), the model put on them once."""
        shard, replicate = placement(devices)
        mx = replicate(self.put_model(model))
        templates: dict[tuple[int, int], object] = {}

        def simulate(rows: np.ndarray, steps: int, contacts: int, constraint_rows: int):
            if (len(rows), contacts) not in templates:
                templates.clear()  # other buffer sizes: free the device memory
                worlds = len(rows) // len(devices)
                templates[len(rows), contacts] = replicate(
                    self.template(model, worlds, contacts, constraint_rows)
                )
            chunk_model = self._per_world(mx, batch.shared, rows, shard)
            return self._chunk(
                chunk_model, templates[len(rows), contacts], batch, rows, steps, shard
            )

        return simulate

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

    def put_model(self, model: mujoco.MjModel):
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

    def template(self, model: mujoco.MjModel, worlds: int, contacts: int, constraint_rows: int):
        """The data every trial starts from; warp's contact buffer is shared by the worlds of
        one device, its constraint rows are per world."""
        from mujoco import mjx

        if self.impl != "warp":
            return mjx.put_data(model, mujoco.MjData(model), impl=self.impl)
        return mjx.put_data(
            model,
            mujoco.MjData(model),
            impl="warp",
            naconmax=worlds * contacts,
            njmax=constraint_rows,
        )

    def _chunk(self, mx, template, batch: Batch, rows: np.ndarray, longest: int, shard):
        """Sensors (size, k, nsensordata) and warp's overflow bits (size,) of one chunk."""
        import jax.numpy as jnp

        init, block = self.compiled()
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
        for t0, step_controls in control_blocks(batch, rows, longest):
            data, buffer, diverged = block(
                mx, data, buffer, diverged, shard(step_controls, axis=1), jnp.int32(t0), checkpoints
            )
        if self.impl == "warp":
            overflow = np.asarray(data._impl.overflow).astype(int)
        else:
            overflow = np.zeros(len(rows), int)
        return np.asarray(buffer, dtype=float), overflow

    def compiled(self):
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
