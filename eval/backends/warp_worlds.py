"""A fixed number of MuJoCo Warp worlds, each on a trial of its own: per-world step counters,
controls, checkpoints and sensors, one step of all of them captured as a CUDA graph, and rows
moved in and out of the worlds by one kernel (a trial loaded, its sensors read, a world moved to
another set of worlds) so that the pool (``warp_pool``) refills worlds without stopping the GPU.

The state a world carries from one step to the next is MuJoCo's integration state: qpos, qvel,
act, time and the solver's warm start (``qacc_warmstart``); every other field of MuJoCo Warp's
data is recomputed at the start of a step. Controls come from the world's own row of
``controls``, so no control is uploaded while the worlds step.
"""

import collections
import contextlib
import copy
import dataclasses
import functools  # no postponed annotations here: Warp reads the kernels' at definition
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from eval.backends.mjx_device import collection_paused, state_slices

# What moves with a world besides the model's per-world fields: MuJoCo Warp's data fields ...
DATA_ROWS = ("qpos", "qvel", "act", "time", "qacc_warmstart", "overflow")
# ... and the trial's own arrays here.
TRIAL_ROWS = ("controls", "lengths", "steps", "checkpoints", "diverged", "out")
# Captured steps of a set of worlds kept for widths it may return to. Each holds the scratch
# buffers MuJoCo Warp allocates in its step (counted on this VM's CPU: 361 kB a world, most of it
# convex collision's, so ~3 GB at 9,216 worlds): two at most, the one in use and the last.
KEPT_STEPS = 2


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


def first_worlds(data, width: int, contacts: int):
    """MuJoCo Warp ``data`` cut to its first ``width`` worlds, in ``data``'s memory: what
    ``make_data`` gives for ``width`` worlds of ``contacts`` contacts each, every array that
    MuJoCo Warp declares per world or per contact slot a view of its first rows."""
    from mujoco.mjx.third_party.mujoco_warp._src import types

    sizes = {"nworld": (data.nworld, width), "naconmax": (data.naconmax, width * contacts)}
    view = _first_rows(data, types.Data, sizes)
    view.nworld, view.naconmax = width, width * contacts
    view.naccdmax = min(data.naccdmax, view.naconmax)
    return view


def _first_rows(struct, kind, sizes: dict[str, tuple[int, int]]):
    """A shallow copy of ``struct`` (a MuJoCo Warp dataclass ``kind``) whose arrays declared
    with a leading size named in ``sizes`` (name: (its size, the rows kept)) are cut to their
    first rows, nested structs alike."""
    view = copy.copy(struct)
    for spec in dataclasses.fields(kind):
        value = getattr(struct, spec.name)
        if dataclasses.is_dataclass(spec.type):
            setattr(view, spec.name, _first_rows(value, spec.type, sizes))
        elif (size := sizes.get(getattr(spec.type, "shape", ("",))[0])) is not None:
            setattr(view, spec.name, _first(value, *size))
    return view


def _first(array, size: int, rows: int):
    """The first ``rows`` rows of a Warp array whose leading size is ``size``; an empty one
    (unused: its other sizes 0, or left unallocated) has no rows to view and is made anew."""
    if array.size:
        return array[:rows]
    if array.shape[0] != size:
        return array
    import warp as wp

    return wp.empty((rows, *array.shape[1:]), dtype=array.dtype, device=array.device)


class Worlds:
    """``width`` MuJoCo Warp worlds of one model structure, with room for trials of up to
    ``length`` steps, stepped together by ``replay()`` (a CUDA graph launch; on a CPU, launches).
    ``use`` narrows the worlds stepped to the first of them (and widens them back), so a pool
    that drains steps fewer worlds without allocating new ones.

    Args:
        model: the host model (its structure and default values).
        device_model: ``model`` on the device (``mjw.put_model``), shared by every ``Worlds``.
        fields: names of the model fields that differ between trials (``SharedModel.values``).
        width: the number of worlds (``capacity``).
        length: the longest trial the worlds take.
        checkpoints: checkpoints per trial.
        contacts: contact buffer per world.
        constraint_rows: constraint rows per world.
        stream: the CUDA stream the worlds step on (None on a CPU).
        field_rows: rows of each per-world field (default ``width``; world w reads row w). MuJoCo
            Warp compiles its broadphase anew for every row count of these fields (the counts
            are constants in its code: a first step at a new width took 0.4 to 3.4 s on this
            VM's CPU), so a pool that changes width keeps one count.
        stepped: the worlds stepped at first (``use``; default all ``width``).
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
        stepped: int | None = None,
    ) -> None:
        import warp as wp
        from mujoco.mjx.third_party import mujoco_warp as mjw

        self._wp, self._mjw = wp, mjw
        self.capacity, self.length, self.contacts, self.fields = width, length, contacts, fields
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
        self._captured: collections.OrderedDict[int, Callable[[], None]] = collections.OrderedDict()
        self.use(stepped or width)

    def use(self, width: int) -> Callable[[], None] | None:
        """Steps the first ``width`` worlds (at most ``capacity``) from now on, the rest left as
        they are: ``replay`` becomes their step, captured for that width once (the last
        ``KEPT_STEPS`` widths' are kept). Returns a step no longer kept, which queued work may
        still replay: the caller holds it until that work has run."""
        if width not in self._captured:
            data = self.data
            if width != self.capacity:
                data = first_worlds(self.data, width, self.contacts)
            with collection_paused():  # a capture must not see device memory freed
                self._captured[width] = self._step_function(data)
        self._captured.move_to_end(width)
        self.width, self.replay = width, self._captured[width]
        if len(self._captured) > KEPT_STEPS:
            return self._captured.popitem(last=False)[1]
        return None

    def fits(self, length: int, contacts: int) -> bool:
        """Whether these worlds take trials of ``length`` steps with ``contacts`` contacts
        each (the contact buffer is not resized in place)."""
        return length <= self.length and contacts == self.contacts

    def _rows(self) -> dict:
        """Flat views of everything that moves with a world, by name."""
        rows = {name: getattr(self.data, name) for name in DATA_ROWS}
        rows |= {name: getattr(self, name) for name in TRIAL_ROWS}
        rows |= {name: getattr(self.model, name) for name in self.fields}
        return {name: flat_rows(array) for name, array in rows.items() if array.shape[-1] != 0}

    def _step_function(self, data) -> Callable[[], None]:
        """One step of every world of ``data`` (all worlds, or the first of them) as a
        callable: a CUDA graph launch, or launches on a CPU."""
        wp, mjw = self._wp, self._mjw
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
