"""MuJoCo Warp driven without JAX: a chunk's whole step (controls in, physics, checkpoint
sensors out) captured once as a CUDA graph and replayed, the state kept in Warp's arrays.

Why: on an H100, MuJoCo Warp's step replayed as one CUDA graph ran 1.87M steps/s at 4,096 worlds,
the same step under JAX (``mjx.step`` in a scan, graph mode ``warp_staged``) 0.88-1.06M: JAX hands
the step new buffers at every call, which Warp copies into the graph's own and back. On a CPU the
same kernels run as plain launches (for tests).
"""

import functools  # no postponed annotations here: Warp reads the kernels' at definition

import mujoco
import numpy as np

from eval.backends import Batch
from eval.backends.mjx_device import BLOCK_STEPS, control_blocks, state_slices


@functools.cache
def _kernels():
    """(load, record, tick): Warp kernels, built on first use (warp is an optional extra)."""
    import warp as wp

    @wp.kernel
    def load(
        step: wp.array(dtype=int), controls: wp.array3d(dtype=float), ctrl: wp.array2d(dtype=float)
    ):
        world, actuator = wp.tid()
        ctrl[world, actuator] = controls[step[0] % controls.shape[0], world, actuator]

    @wp.kernel
    def record(
        step: wp.array(dtype=int),
        checkpoints: wp.array2d(dtype=int),
        qpos: wp.array2d(dtype=float),
        sensordata: wp.array2d(dtype=float),
        diverged: wp.array(dtype=int),
        out: wp.array3d(dtype=float),
    ):
        world = wp.tid()
        for i in range(qpos.shape[1]):
            if not wp.isfinite(qpos[world, i]):
                diverged[world] = 1
        for j in range(checkpoints.shape[1]):
            if checkpoints[world, j] == step[0]:
                for s in range(sensordata.shape[1]):
                    out[world, j, s] = wp.where(diverged[world] != 0, wp.nan, sensordata[world, s])

    @wp.kernel
    def tick(step: wp.array(dtype=int)):
        step[0] = step[0] + 1

    return load, record, tick


def worlds_at(model: mujoco.MjModel, states: np.ndarray, contacts: int, constraint_rows: int):
    """MuJoCo Warp data of ``len(states)`` worlds at those full physics states (``STATE_SPEC``),
    with buffers for ``contacts`` and ``constraint_rows`` a world, on the current device."""
    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw

    n = len(states)
    data = mjw.make_data(model, nworld=n, naconmax=n * contacts, njmax=constraint_rows)
    for name, part in state_slices(model).items():
        if name != "time" and part.stop > part.start:
            values = states[:, part].astype(np.float32)
            wp.copy(getattr(data, name), wp.array(values, dtype=float))
    return data


class NativeWarp:
    """Runs chunks of one batch on MuJoCo Warp; the model goes to the device once."""

    def __init__(self, model: mujoco.MjModel, batch: Batch, device: str) -> None:
        import warp as wp
        from mujoco.mjx.third_party import mujoco_warp as mjw

        self._wp, self._mjw = wp, mjw
        self.device = wp.get_device(device)
        self.model = model
        self.batch = batch
        with wp.ScopedDevice(self.device):
            self._mw = mjw.put_model(model)
            self._mw.opt.warn_overflow = 0  # the backend reads the bits and reports

    def run(
        self, rows: np.ndarray, steps: int, contacts: int, constraint_rows: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sensors (len(rows), k, nsensordata) at the checkpoints of the trials ``rows`` run for
        ``steps`` steps with buffers for ``contacts`` and ``constraint_rows`` a world, and
        Warp's overflow bits."""
        wp, mjw, batch = self._wp, self._mjw, self.batch
        n = len(rows)
        with wp.ScopedDevice(self.device):
            self._set_world_values(rows)
            data = worlds_at(self.model, batch.initial_states[rows], contacts, constraint_rows)
            mjw.forward(self._mw, data)
            step = wp.zeros(1, dtype=int)
            checkpoints = wp.array(batch.checkpoints[rows].astype(np.int32), dtype=int)
            diverged = wp.zeros(n, dtype=int)
            out = wp.zeros((n, batch.checkpoints.shape[1], self.model.nsensordata), dtype=float)
            block = wp.zeros((BLOCK_STEPS, n, self.model.nu), dtype=float)
            replay = self._step_function(data, step, checkpoints, diverged, out, block)
            for _, controls in control_blocks(batch, rows, steps):
                wp.copy(block, wp.array(controls, dtype=float))
                for _ in range(BLOCK_STEPS):
                    replay()
            wp.synchronize_device(self.device)
            return out.numpy().astype(float), data.overflow.numpy().astype(int)

    def _set_world_values(self, rows: np.ndarray) -> None:
        """Each world's own fields (``SharedModel.values``) as per-world model arrays."""
        shared = self.batch.shared
        if shared is None:
            return
        for name in shared.values[0]:
            like = getattr(self._mw, name)
            stacked = np.stack([shared.values[r][name] for r in rows]).astype(np.float32)
            setattr(self._mw, name, self._wp.array(stacked, dtype=like.dtype))

    def _step_function(self, data, step, checkpoints, diverged, out, block):
        """One step of every world as a callable: a CUDA graph launch, or launches on a CPU."""
        wp, mjw = self._wp, self._mjw
        load, record, tick = _kernels()
        n, nu = data.ctrl.shape

        def one_step() -> None:
            wp.launch(load, dim=(n, nu), inputs=[step, block, data.ctrl])
            mjw.step(self._mw, data)
            wp.launch(
                record,
                dim=n,
                inputs=[step, checkpoints, data.qpos, data.sensordata, diverged, out],
            )
            wp.launch(tick, dim=1, inputs=[step])

        if not self.device.is_cuda:
            return one_step
        with wp.ScopedCapture(self.device) as capture:
            one_step()
        graph = capture.graph
        return lambda: wp.capture_launch(graph)
