"""A fixed number of MuJoCo Warp worlds, each on a trial of its own: per-world step counters,
controls, checkpoints and sensors, one step of all of them captured as a CUDA graph, and rows
moved in and out of the worlds by one kernel (a trial loaded, its sensors read, a world moved to
another set of worlds) so that the pool (``warp_pool``) refills worlds without stopping the GPU.

The state a world carries from one step to the next is MuJoCo's integration state: qpos, qvel,
act, time and the solver's warm start (``qacc_warmstart``); every other field of MuJoCo Warp's
data is recomputed at the start of a step. Controls come from the world's own row of
``controls``, so no control is uploaded while the worlds step.
"""

import contextlib
import copy
import functools  # no postponed annotations here: Warp reads the kernels' at definition
from typing import Any

import mujoco
import numpy as np

from eval.backends.mjx_device import state_slices

# What moves with a world besides the model's per-world fields: MuJoCo Warp's data fields ...
DATA_ROWS = ("qpos", "qvel", "act", "time", "qacc_warmstart", "overflow")
# ... and the trial's own arrays here.
TRIAL_ROWS = ("controls", "lengths", "steps", "checkpoints", "diverged", "out")


@functools.cache
def kernels():
    """(load, record, move_rows): Warp kernels, built on first use (warp is an optional extra)."""
    import warp as wp

    @wp.kernel
    def load(
        steps: wp.array(dtype=int),
        lengths: wp.array(dtype=int),
        controls: wp.array3d(dtype=float),
        ctrl: wp.array2d(dtype=float),
    ):
        world, actuator = wp.tid()
        step = wp.max(0, wp.min(steps[world], lengths[world] - 1))  # held after the end
        ctrl[world, actuator] = controls[world, step, actuator]

    @wp.kernel
    def record(
        steps: wp.array(dtype=int),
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
            if checkpoints[world, j] == steps[world]:
                for s in range(sensordata.shape[1]):
                    out[world, j, s] = wp.where(diverged[world] != 0, wp.nan, sensordata[world, s])
        steps[world] = steps[world] + 1

    @wp.kernel
    def move_rows(
        src: wp.array2d(dtype=Any),
        src_rows: wp.array(dtype=int),
        dst: wp.array2d(dtype=Any),
        dst_rows: wp.array(dtype=int),
    ):
        i, j = wp.tid()
        dst[dst_rows[i], j] = src[src_rows[i], j]

    return load, record, move_rows


def flat_rows(array):
    """``array`` (a contiguous Warp array, one row per world) seen as a 2-D array of scalars."""
    import warp as wp

    scalar = getattr(array.dtype, "_wp_scalar_type_", array.dtype)
    columns = int(np.prod(array.shape[1:], dtype=int)) * wp.types.type_size(array.dtype)
    return wp.array(
        ptr=array.ptr, dtype=scalar, shape=(array.shape[0], columns), device=array.device
    )


def leading_columns(rows, columns: int):
    """The first ``columns`` columns of each row of a flat 2-D Warp array (a strided view)."""
    import warp as wp

    return wp.array(
        ptr=rows.ptr,
        dtype=rows.dtype,
        shape=(rows.shape[0], columns),
        strides=(rows.strides[0], rows.strides[1]),
        device=rows.device,
    )


def move_rows(src, src_rows, dst, dst_rows) -> None:
    """Copies rows ``src_rows`` of ``src`` to rows ``dst_rows`` of ``dst`` (flat views of
    arrays of the same dtype and width), on the current stream."""
    import warp as wp

    if len(src_rows) and src.shape[1]:
        wp.launch(
            kernels()[2],
            dim=(len(src_rows), src.shape[1]),
            inputs=[src, src_rows, dst, dst_rows],
        )


class Worlds:
    """``width`` MuJoCo Warp worlds of one model structure, with room for trials of up to
    ``length`` steps, stepped together by ``replay()`` (a CUDA graph launch; on a CPU, launches).

    Args:
        model: the host model (its structure and default values).
        device_model: ``model`` on the device (``mjw.put_model``), shared by every ``Worlds``.
        fields: names of the model fields that differ between trials (``SharedModel.values``).
        width: the number of worlds.
        length: the longest trial the worlds take.
        checkpoints: checkpoints per trial.
        contacts: contact buffer per world.
        constraint_rows: constraint rows per world.
        stream: the CUDA stream the worlds step on (None on a CPU).
        field_rows: rows of each per-world field (default ``width``; world w reads row w). MuJoCo
            Warp compiles its broadphase anew for every row count of these fields (the counts
            are constants in its code: a first step at a new width took 0.4 to 3.4 s on this
            VM's CPU), so a pool that changes width keeps one count.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        device_model,
        fields: tuple[str, ...],
        width: int,
        length: int,
        checkpoints: int,
        contacts: int,
        constraint_rows: int,
        stream,
        field_rows: int | None = None,
    ) -> None:
        import warp as wp
        from mujoco.mjx.third_party import mujoco_warp as mjw

        self._wp, self._mjw = wp, mjw
        self.width, self.length, self.contacts, self.fields = width, length, contacts, fields
        self.stream = stream
        self.model = copy.copy(device_model)
        # Each world its own row, the model's value until a trial sets it: the device model's one
        # row copied to every world on the device (a 200-object structure's fields at 4,096
        # worlds were 146 MB to repeat and convert on the host, 0.6 s here, at every rebuild).
        field_rows = field_rows or width
        first, every = wp.zeros(field_rows, dtype=int), wp.array(np.arange(field_rows), dtype=int)
        for name in fields:
            one = getattr(device_model, name)
            rows = wp.empty((field_rows, *one.shape[1:]), dtype=one.dtype)
            move_rows(flat_rows(one), first, flat_rows(rows), every)
            setattr(self.model, name, rows)
        self.data = mjw.make_data(
            model, nworld=width, naconmax=width * contacts, njmax=constraint_rows
        )
        self.controls = wp.zeros((width, length, model.nu), dtype=float)
        self.lengths = wp.ones(width, dtype=int)
        self.steps = wp.zeros(width, dtype=int)
        self.checkpoints = wp.full((width, checkpoints), -1, dtype=int)
        self.diverged = wp.zeros(width, dtype=int)
        self.out = wp.zeros((width, checkpoints, model.nsensordata), dtype=float)
        self.rows = self._rows()
        self.replay = self._step_function()

    def _rows(self) -> dict:
        """Flat views of everything that moves with a world, by name."""
        rows = {name: getattr(self.data, name) for name in DATA_ROWS}
        rows |= {name: getattr(self, name) for name in TRIAL_ROWS}
        rows |= {name: getattr(self.model, name) for name in self.fields}
        return {name: flat_rows(array) for name, array in rows.items() if array.shape[-1] != 0}

    def _step_function(self):
        """One step of every world as a callable: a CUDA graph launch, or launches on a CPU."""
        wp, mjw, data = self._wp, self._mjw, self.data
        load, record, _ = kernels()
        width, nu = data.ctrl.shape

        def one_step() -> None:
            load_inputs = [self.steps, self.lengths, self.controls, data.ctrl]
            wp.launch(load, dim=(width, nu), inputs=load_inputs)
            mjw.step(self.model, data)
            record_inputs = [self.steps, self.checkpoints, data.qpos, data.sensordata]
            wp.launch(record, dim=width, inputs=[*record_inputs, self.diverged, self.out])

        if self.stream is None:
            return one_step
        with wp.ScopedCapture(self.stream.device, stream=self.stream) as capture:
            one_step()
        graph, stream = capture.graph, self.stream
        return lambda: wp.capture_launch(graph, stream=stream)


def trial_rows(model: mujoco.MjModel, states: np.ndarray) -> dict[str, np.ndarray]:
    """The data rows (``DATA_ROWS``) of worlds starting at the full physics ``states``: each
    from its state, with no warm start and no overflow, as C MuJoCo starts a trial."""
    parts = state_slices(model)
    n = len(states)
    rows = {name: states[:, parts[name]] for name in ("qpos", "qvel", "act", "time")}
    rows["qacc_warmstart"] = np.zeros((n, model.nv))
    rows["overflow"] = np.zeros((n, 1), dtype=np.int32)
    return rows


@contextlib.contextmanager
def on_stream(device, stream):
    """``device`` and ``stream`` as Warp's current ones (no wait on other streams)."""
    import warp as wp

    with contextlib.ExitStack() as scope:
        scope.enter_context(wp.ScopedDevice(device))
        if stream is not None:
            scope.enter_context(wp.ScopedStream(stream, sync_enter=False))
        yield
