"""One refilling pool of MuJoCo Warp worlds for every trial of a model structure.

Each world runs a trial of its own; when its trial ends (at the end of the block of steps it
ends in) its checkpoint sensors are read out and the next waiting trial is loaded into it, so
the GPU steps trials rather than the padding of chunks that run as long as their longest trial.
Everything between two blocks (read-out, loading, the next block) is queued on the pool's CUDA
stream without waiting for the GPU: the host waits only for the read-out of the block before
last. The worlds stepped follow the work to a quantum: as many as the trials running and
waiting need, the first worlds of a set allocated with room to grow (``Worlds.use``; a set twice
as large is allocated once the work outgrows it), fewer as the last trials drain, the trials
beyond the width moved into free worlds within it, so idle worlds stay a small share of the
steps. A trial whose outcome settles at a checkpoint (``Batch.stops``) ends there: the sensors
of the worlds that passed such a checkpoint in a block are read out with it and looked at once
the next block is queued; a trial that does not go on is read out after that block.
"""

from __future__ import annotations

import collections
import contextlib
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from eval.backends import mjx_device
from eval.backends.mjx_device import constraint_rows
from eval.backends.mjx_stats import MjxStats
from eval.backends.warp_stage import Staging
from eval.backends.warp_worlds import Worlds, leading_columns, move_rows, on_stream, trial_rows

CAPACITY_GROWTH = 2  # a new set of worlds has at least this factor more: few allocations
LENGTH_QUANTUM = 1024  # trial lengths the worlds take are rounded up to this many steps
NO_STOP = np.iinfo(np.int64).max  # the step of a world's next stop when it has none to come
# What the host keeps of each world: its trial's steps, those still to run, the step index of
# its next stop's checkpoint (``NO_STOP`` once none is to come or the world is free), which of
# the trial's stops that is, and the checkpoint it settled at (-1: none).
WORLD = np.dtype([("length", np.int64), ("left", np.int64), ("stop_step", np.int64),
                  ("stop", np.int64), ("settled", np.int64)])  # fmt: skip


def next_width(demand: int, quantum: int, widest: int) -> int:
    """The worlds to step for ``demand`` trials (running and waiting): enough for all of them,
    a multiple of ``quantum``, at least one quantum and at most ``widest``.

    A width a quantum narrower is taken as soon as the work allows (each width a capture of
    the step, 20-25 ms of an H100 host's time), since in the drain a step's time grows with
    its worlds."""
    return min(widest, max(quantum, -(-demand // quantum) * quantum))


def set_capacity(width: int, capacity: int, widest: int) -> int:
    """The worlds a new set allocates to step ``width`` of them when the set there is holds
    ``capacity`` (0: none yet): that capacity if ``width`` fits (a set rebuilt for longer
    trials or larger contact buffers), else ``CAPACITY_GROWTH`` times it, at least ``width``
    and a 16th of ``widest``, at most ``widest``."""
    if width <= capacity:
        return capacity
    return min(widest, max(width, CAPACITY_GROWTH * capacity, widest // 16))


@dataclass(frozen=True)
class PoolTrial:
    """A trial waiting for a world: row ``row`` of ``run`` (``batch.BatchRun``)."""

    run: object
    row: int


class WorldPool:
    """The worlds of one model structure and the trials waiting for them.

    Args:
        model: the model (``mjx_device.warp_model``) every trial of the pool simulates, per-world
            fields aside.
        fields: the model fields trials set per world (``SharedModel.values``), if any.
        device: a Warp device name.
        stats: the backend's statistics, updated as the pool runs.
        max_width: the widest the pool grows.
        quantum: widths are multiples of it.
        capacity_retries: contact-buffer doublings before an overflowing trial is given up.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        fields: tuple[str, ...],
        device: str,
        stats: MjxStats,
        max_width: int,
        quantum: int,
        capacity_retries: int,
    ) -> None:
        import warp as wp
        from mujoco.mjx.third_party import mujoco_warp as mjw

        self._wp = wp
        self.model, self.fields, self.stats = model, fields, stats
        self.device = wp.get_device(device)
        self.stream = wp.Stream(self.device) if self.device.is_cuda else None
        self.max_width, self.quantum = max_width, min(quantum, max_width)
        self.capacity_retries = capacity_retries
        with on_stream(self.device, self.stream):
            self.device_model = mjw.put_model(model)
            self.device_model.opt.warn_overflow = 0  # the pool reads the bits and reports
        self.staging = Staging(self.device, self.stream)
        self.waiting: collections.deque[PoolTrial] = collections.deque()
        self.worlds: Worlds | None = None
        self._trial: list[PoolTrial | None] = []  # each world's trial
        self._host = np.zeros(0, dtype=WORLD)  # each world's steps left and stops (``WORLD``)
        self._valid = np.zeros(0, dtype=bool)  # worlds holding a state: a trial's, or a copy
        self._reading: collections.deque = collections.deque()  # read-outs on their way
        self._stopping: collections.deque = collections.deque()  # stops' sensors on their way
        self.checkpoints = 0
        # host seconds of ``advance`` by part (a wait for the GPU counted apart) and when each
        # block was queued (``time.perf_counter``), for the manifest
        self.host_seconds: collections.Counter[str] = collections.Counter()
        self.block_times: list[float] = []

    def add(self, run, rows) -> None:
        """Queues rows ``rows`` of ``run`` (a batch of the pool's model structure)."""
        self.checkpoints = run.batch.checkpoints.shape[1]  # the same for every trial of a run
        self.waiting.extend(PoolTrial(run, int(r)) for r in rows)

    @property
    def busy(self) -> bool:
        """Whether trials wait, run or have sensors on their way."""
        return bool(self.waiting or self._reading or self.running)

    def advance(self) -> None:
        """Loads waiting trials into free worlds (resizing the pool if the work asks), queues a
        block of steps and the read-out of the trials that end in it, and delivers the
        read-out of the block before."""
        before = len(self._stopping)  # queued with earlier blocks: their sensors have come
        with on_stream(self.device, self.stream):
            with self._timing("resizing"):
                self._resize()
            with self._timing("loading trials"):
                self._load()
            if self.running:
                with self._timing("queueing blocks"):
                    self._step_block()
                    self._read_stops()
            with self._timing("reading out"):
                for _ in range(before):  # the trials they settle are read out after this block
                    self._stop(self._stopping.popleft())
                self._read_out()
        with self._timing("reading out"):
            while len(self._reading) > (1 if self.waiting or self.running else 0):
                self._deliver(self._reading.popleft())

    @contextlib.contextmanager
    def _timing(self, part: str):
        """Adds the host seconds inside to ``host_seconds[part]``, those spent waiting for the
        GPU to ``host_seconds["waiting for the GPU"]``."""
        began, waited = time.perf_counter(), self.staging.wait_seconds
        try:
            yield
        finally:
            waiting = self.staging.wait_seconds - waited
            self.host_seconds[part] += time.perf_counter() - began - waiting
            self.host_seconds["waiting for the GPU"] += waiting

    @property
    def running(self) -> int:
        """Trials in the pool's worlds."""
        return sum(t is not None for t in self._trial)

    @property
    def width(self) -> int:
        """The pool's worlds (0 before its first trials)."""
        return 0 if self.worlds is None else self.worlds.width

    def _resize(self) -> None:
        """The worlds stepped follow the work: a new set when the work outgrows the set there
        is, needs longer trials or larger contact buffers (the running worlds moved into it);
        fewer or more of the set's own worlds when the work no longer fills them or outgrows
        them within the set."""
        demand = self.running + len(self.waiting)
        if not demand:
            return
        worlds = self.worlds
        length = max((len(t.run.batch.controls[t.row]) for t in self.waiting), default=0)
        contacts = self.stats.contacts_per_world
        width = next_width(demand, self.quantum, self.max_width)
        if worlds is not None:
            length = max(length, worlds.length)
            if (width, contacts, length) == (worlds.width, worlds.contacts, worlds.length):
                return  # the worlds as they are serve
        length += -length % LENGTH_QUANTUM
        began = time.perf_counter()
        if worlds is not None and width <= worlds.capacity and worlds.fits(length, contacts):
            self._rewiden(width)
            self.stats.rewiden_seconds += time.perf_counter() - began
        else:
            capacity = set_capacity(width, 0 if worlds is None else worlds.capacity, self.max_width)
            self._rebuild(width, capacity, length, contacts)
            self.stats.rebuild_seconds += time.perf_counter() - began
        self.stats.pool_widths.append(width)

    def _rewiden(self, width: int) -> None:
        """Steps ``width`` of the worlds there are: narrower, the running trials beyond it
        moved into free worlds within it; wider, worlds not stepped for a while join in."""
        worlds = self.worlds
        if width < worlds.width:
            beyond = [w for w in range(width, worlds.width) if self._trial[w] is not None]
            free = [w for w in range(width) if self._trial[w] is None][: len(beyond)]
            if beyond:  # rows from beyond the new width into rows within it: none read twice
                src, dst = self.staging.indices(beyond), self.staging.indices(free)
                for rows in worlds.rows.values():
                    move_rows(rows, src, rows, dst)
            for a, b in zip(beyond, free, strict=True):
                self._trial[b], self._host[b] = self._trial[a], self._host[a]
            self._trial, self._host = self._trial[:width], self._host[:width]
        else:
            self._trial += [None] * (width - worlds.width)
            self._host = np.concatenate([self._host, np.zeros(width - worlds.width, WORLD)])
        dropped = worlds.use(width)
        if dropped is not None:
            self.staging.keep(dropped)  # the blocks queued may still replay it

    def _rebuild(self, width: int, capacity: int, length: int, contacts: int) -> None:
        """Moves the running trials into a new set of ``capacity`` worlds, ``width`` stepped."""
        old, running = self.worlds, [w for w, t in enumerate(self._trial) if t is not None]
        new = Worlds(
            self.model,
            self.device_model,
            self.fields,
            capacity,
            length,
            self.checkpoints,
            contacts,
            constraint_rows(self.model, contacts),
            self.stream,
            field_rows=self.max_width,
            stepped=width,
        )
        trials, host = [None] * width, np.zeros(width, dtype=WORLD)
        if old is not None:
            src, dst = self.staging.indices(running), self.staging.indices(range(len(running)))
            for name, rows in old.rows.items():
                target = new.rows[name]
                if name == "controls" and target.shape[1] != rows.shape[1]:
                    target = leading_columns(target, rows.shape[1])
                move_rows(rows, src, target, dst)
            for i, w in enumerate(running):
                trials[i], host[i] = self._trial[w], self._host[w]
            self.staging.keep(old)  # freed once the moves have run
        self.worlds, self._trial, self._host = new, trials, host
        self._valid = np.arange(capacity) < len(running)
        self.stats.pool_sets.append(capacity)
        self.stats.contacts_per_world = contacts
        self.stats.constraints_per_world = constraint_rows(self.model, contacts)

    def _load(self) -> None:
        """Waiting trials into the free worlds; worlds left blank copy a running one."""
        worlds = self.worlds
        if worlds is None:
            return
        free = [w for w, t in enumerate(self._trial) if t is None]
        taken = [self.waiting.popleft() for _ in range(min(len(free), len(self.waiting)))]
        for start in range(0, len(taken), self.staging.rows_per_upload):
            part = taken[start : start + self.staging.rows_per_upload]
            targets = free[start : start + len(part)]
            self._write(part, targets)
            for trial, w in zip(part, targets, strict=True):
                self._trial[w] = trial
                length = len(trial.run.batch.controls[trial.row])
                self._host[w] = (length, length, _stop_step(trial, 0), 0, -1)
                self.stats.trial_steps += length
            self._valid[targets] = True
        stepped = self._valid[: worlds.width]
        if not stepped.all() and stepped.any():
            blank = np.flatnonzero(~stepped)
            src = self.staging.indices(np.full(len(blank), np.flatnonzero(stepped)[0]))
            dst = self.staging.indices(blank)
            for rows in worlds.rows.values():
                move_rows(rows, src, rows, dst)
            stepped[:] = True

    def _write(self, trials: list[PoolTrial], worlds: list[int]) -> None:
        """Each trial's initial state, controls, checkpoints and per-world fields into its
        world, through the staging buffers."""
        model, target = self.model, self.worlds
        n, k = len(trials), target.checkpoints.shape[1]
        states = np.array([t.run.batch.initial_states[t.row] for t in trials])
        rows = trial_rows(model, states)
        controls = np.empty((n, target.length, model.nu), dtype=np.float32)
        for i, t in enumerate(trials):
            mine = t.run.batch.controls[t.row]
            controls[i, : len(mine)], controls[i, len(mine) :] = mine, mine[-1]
        rows["controls"] = controls
        rows["lengths"] = np.array([len(t.run.batch.controls[t.row]) for t in trials])
        rows["steps"] = np.zeros(n, dtype=np.int32)
        rows["checkpoints"] = np.array([t.run.batch.checkpoints[t.row] for t in trials])
        rows["diverged"] = np.zeros(n, dtype=np.int32)
        rows["out"] = np.zeros((n, k, model.nsensordata), dtype=np.float32)
        for name in self.fields:
            rows[name] = np.array([t.run.batch.shared.values[t.row][name] for t in trials])
        src, dst = self.staging.indices(range(n)), self.staging.indices(worlds)
        for name, values in rows.items():
            if name in target.rows:
                staged = self.staging.upload(name, values.reshape(n, -1), target.rows[name].dtype)
                move_rows(staged, src, target.rows[name], dst)

    def _step_block(self) -> None:
        """Queues a block of steps of every world, timed on the GPU."""
        worlds, steps = self.worlds, mjx_device.POOL_BLOCK_STEPS
        self.block_times.append(time.perf_counter())
        with self.staging.timed():
            for _ in range(steps):
                worlds.replay()
        self.stats.world_steps += worlds.width * steps
        running = np.array([t is not None for t in self._trial])
        self._host["left"][running] -= steps

    def _read_stops(self) -> None:
        """Queues the read-out of the sensors of the worlds whose trial passed a stop's
        checkpoint in the block just queued (its step index below the steps run)."""
        host = self._host
        passed = np.flatnonzero(host["stop_step"] < host["length"] - host["left"])
        if not len(passed):
            return
        got = self.staging.download(self.worlds.rows["out"], self.staging.indices(passed))
        asked = [(self._trial[w], int(host["stop"][w])) for w in passed]
        self._stopping.append((self.staging.mark(), got, asked))
        host["stop_step"][passed] = NO_STOP  # until its sensors have come

    def _stop(self, reading) -> None:
        """Ends the trials whose sensors at a stop say their outcome is settled (read out after
        the block just queued); the others wait for their next stop."""
        event, got, asked = reading
        self.staging.wait(event)
        sensors = np.array(got.numpy()).reshape(len(asked), self.checkpoints, -1)
        self.staging.give_back(got)
        world = {id(t): w for w, t in enumerate(self._trial) if t is not None}  # moved since
        for (trial, stop), trace in zip(asked, sensors, strict=True):
            w = world.get(id(trial))
            if w is None:
                continue  # it ended before its stop's sensors came
            stops, host = trial.run.batch.stops, self._host[w]
            checkpoint = stops.at[stop]
            if not stops.goes_on(trace[checkpoint]):
                # the trial's steps are those to its stop: the world's steps past it are waste
                self.stats.trial_steps -= int(host["length"]) - (_stop_step(trial, stop) + 1)
                host["left"], host["settled"] = 0, checkpoint
            else:
                host["stop"], host["stop_step"] = stop + 1, _stop_step(trial, stop + 1)

    def _read_out(self) -> None:
        """Queues the read-out of the trials that have ended: their sensors and overflow bits
        into pinned host memory; their worlds are free for the next trials."""
        host = self._host
        ended = [w for w, t in enumerate(self._trial) if t is not None and host["left"][w] <= 0]
        if not ended:
            return
        worlds = self.worlds
        rows = self.staging.indices(ended)
        got = {name: self.staging.download(worlds.rows[name], rows) for name in ("out", "overflow")}
        trials = [(self._trial[w], int(host["settled"][w])) for w in ended]
        self._reading.append((self.staging.mark(), got, trials, worlds))
        for w in ended:
            self._trial[w] = None
        host["stop_step"][ended] = NO_STOP

    def _deliver(self, reading) -> None:
        """The sensors of a read-out into their batches; a batch complete is handed on."""
        event, got, trials, worlds = reading
        self.staging.wait(event)
        sensors = np.array(got["out"].numpy())
        sensors = sensors.reshape(len(trials), worlds.checkpoints.shape[1], -1)
        lost = (got["overflow"].numpy()[:, 0] & mjx_device.CAPACITY_OVERFLOW) != 0
        self.staging.give_back(*got.values())
        for (trial, settled), trace, overflowed in zip(trials, sensors, lost, strict=True):
            if overflowed and self.stats.overflow_retries < self.capacity_retries:
                if worlds.contacts == self.stats.contacts_per_world:  # once per overflow
                    self.stats.overflow_retries += 1
                    self.stats.contacts_per_world *= 2
                self.waiting.appendleft(trial)
                continue
            if overflowed:
                trace = np.full_like(trace, np.nan)
                self.stats.overflowed_trials += 1
            elif settled >= 0:
                trace[settled + 1 :] = np.nan  # stepped past its stop: not the trial's sensors
            trial.run.finish(trial.row, trace)


def _stop_step(trial: PoolTrial, stop: int) -> int:
    """The step index of the checkpoint of ``trial``'s stop number ``stop`` (``NO_STOP`` past
    its last, or where its batch has none)."""
    stops = trial.run.batch.stops
    if stops is None or stop >= len(stops.at):
        return NO_STOP
    return int(trial.run.batch.checkpoints[trial.row][stops.at[stop]])
