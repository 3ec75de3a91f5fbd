"""MuJoCo Warp driven without JAX: a chunk's whole step (controls in, physics, checkpoint
sensors out) captured once as a CUDA graph and replayed, the state kept in Warp's arrays.

Why: on an H100, MuJoCo Warp's step replayed as one CUDA graph ran 1.87M steps/s at 4,096 worlds,
the same step under JAX (``mjx.step`` in a scan, graph mode ``warp_staged``) 0.88-1.06M: JAX hands
the step new buffers at every call, which Warp copies into the graph's own and back. On a CPU the
same kernels run as plain launches (for tests).
"""

import collections
import copy
import functools  # no postponed annotations here: Warp reads the kernels' at definition

import mujoco
import numpy as np

from eval.backends import mjx_device
from eval.backends.batch import Batch
from eval.backends.mjx_device import control_blocks, state_slices
from eval.backends.warp_worlds import flat_rows, on_stream
from eval.backends.warp_worlds import kernels as worlds_kernels

QUEUED_BLOCKS = 2  # blocks of steps a chunk may have queued on the GPU


@functools.cache
def _load():
    """The kernel that sets each world's controls from the block of its chunk (built on first
    use: warp is an optional extra); the sensors are recorded by ``warp_worlds``' kernel."""
    import warp as wp

    @wp.kernel
    def load(
        steps: wp.array(dtype=int),
        controls: wp.array3d(dtype=float),
        ctrl: wp.array2d(dtype=float),
    ):
        world, actuator = wp.tid()
        ctrl[world, actuator] = controls[steps[world] % controls.shape[0], world, actuator]

    return load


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
    """MuJoCo Warp for the trials of one batch; the model goes to the device once, and each
    chunk of trials starts as a ``ChunkRun`` of its own.

    ``field_rows``: rows of each per-world field, at least (the widest chunk): MuJoCo Warp
    compiles its broadphase for each row count of these fields, so chunks of every size share
    one count (see ``warp_worlds.Worlds``).
    """

    def __init__(
        self, model: mujoco.MjModel, batch: Batch, device: str, field_rows: int = 0
    ) -> None:
        import warp as wp
        from mujoco.mjx.third_party import mujoco_warp as mjw

        self.device = wp.get_device(device)
        self.model = model
        self.batch, self.field_rows = batch, field_rows
        with wp.ScopedDevice(self.device):
            self.device_model = mjw.put_model(model)
            self.device_model.opt.warn_overflow = 0  # the backend reads the bits and reports

    def start(self, rows: np.ndarray, steps: int, contacts: int, constraint_rows: int):
        """The trials ``rows``, ``steps`` long, set up to step on their own stream."""
        return ChunkRun(self, rows, steps, contacts, constraint_rows)


class ChunkRun:
    """A chunk of a batch's trials as Warp worlds on a CUDA stream of their own, so that
    chunks started one after another step side by side; ``advance`` queues a block of steps
    (a replayed CUDA graph each; on a CPU, plain launches)."""

    def __init__(
        self, engine: NativeWarp, rows: np.ndarray, steps: int, contacts: int, constraint_rows: int
    ) -> None:
        import warp as wp
        from mujoco.mjx.third_party import mujoco_warp as mjw

        self._wp, self._mjw = wp, mjw
        self.device = engine.device
        self.stream = wp.Stream(self.device) if self.device.is_cuda else None
        batch, model = engine.batch, engine.model
        n = len(rows)
        with on_stream(self.device, self.stream):
            self._model = _with_world_values(engine.device_model, batch, rows, engine.field_rows)
            self._data = worlds_at(model, batch.initial_states[rows], contacts, constraint_rows)
            mjw.forward(self._model, self._data)
            self._steps = wp.zeros(n, dtype=int)  # the same in every world of a chunk
            self._checkpoints = wp.array(batch.checkpoints[rows].astype(np.int32), dtype=int)
            self._diverged = wp.zeros(n, dtype=int)
            self._out = wp.zeros((n, batch.checkpoints.shape[1], model.nsensordata), dtype=float)
            self._block = wp.zeros((mjx_device.BLOCK_STEPS, n, model.nu), dtype=float)
            self._replay = self._step_function()
        self._blocks = control_blocks(batch, rows, steps)
        self._queued: collections.deque = collections.deque()

    def advance(self) -> bool:
        """Queues the next block of steps; False when every block was queued already."""
        controls = next(self._blocks, None)
        if controls is None:
            return False
        with on_stream(self.device, self.stream):
            self._wp.copy(self._block, self._wp.array(controls[1], dtype=float))
            for _ in range(len(controls[1])):
                self._replay()
        if self.stream is not None:
            # At most QUEUED_BLOCKS on the GPU: it stays busy while the caller, not held up by
            # a long queue, tends the other chunks and starts new ones.
            self._queued.append(self.stream.record_event())
            if len(self._queued) > QUEUED_BLOCKS:
                self._wp.synchronize_event(self._queued.popleft())
        return True

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        """Waits for the chunk; its checkpoint sensors and Warp's overflow bits."""
        with on_stream(self.device, self.stream):
            return self._out.numpy().astype(float), self._data.overflow.numpy().astype(int)

    def _step_function(self):
        """One step of every world as a callable: a CUDA graph launch, or launches on a CPU."""
        wp, mjw, data = self._wp, self._mjw, self._data
        load, record = _load(), worlds_kernels()[1]
        n, nu = data.ctrl.shape
        record_inputs = [
            self._steps,
            self._checkpoints,
            data.qpos,
            data.sensordata,
            self._diverged,
            self._out,
        ]

        def one_step() -> None:
            wp.launch(load, dim=(n, nu), inputs=[self._steps, self._block, data.ctrl])
            mjw.step(self._model, data)
            wp.launch(record, dim=n, inputs=record_inputs)  # and steps on the counters

        if not self.device.is_cuda:
            return one_step
        with wp.ScopedCapture(self.device, stream=self.stream) as capture:
            one_step()
        graph, stream = capture.graph, self.stream
        return lambda: wp.capture_launch(graph, stream=stream)


def _with_world_values(device_model, batch: Batch, rows: np.ndarray, field_rows: int = 0):
    """The device model with each world's own fields (``SharedModel.values``) as per-world
    arrays of at least ``field_rows`` rows (world w reads row w); a shallow copy, so chunks
    stepping side by side keep their own."""
    if batch.shared is None:
        return device_model
    import warp as wp

    model = copy.copy(device_model)
    n = len(rows)
    for name in batch.shared.values[0]:
        like = getattr(device_model, name)
        array = wp.zeros((max(n, field_rows), *like.shape[1:]), dtype=like.dtype)
        flat = flat_rows(array)  # MuJoCo's layout, row by row (geom_aabb: 6 values a geom)
        worlds = wp.array(
            ptr=flat.ptr, dtype=flat.dtype, shape=(n, flat.shape[1]), device=flat.device
        )
        stacked = np.stack([batch.shared.values[r][name] for r in rows]).reshape(n, -1)
        wp.copy(worlds, wp.array(stacked, dtype=flat.dtype))
        setattr(model, name, array)
    return model
