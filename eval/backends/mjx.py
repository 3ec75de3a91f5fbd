"""MJX backend: the cpu backend's inputs and outputs, thousands of trials at once on MJX.

Only the sensors at each trial's checkpoints are kept, so memory does not grow with the trial
length; batches are chunked by trial length (``chunk`` trials; under JAX the last chunk padded to
a power of two, few shapes to compile). Two ways to step a chunk: under JAX (``mjx_jax``:
``jax.vmap`` over trials, ``jax.lax.scan`` over steps, jitted once per batch shape, JAX's
persistent compilation cache across runs), or for MuJoCo Warp natively (``warp_native``, graph
mode ``native``: the step captured once as a CUDA graph, up to ``streams`` chunks side by side,
batches taken from a queue as they come). ``impl="warp"`` (MuJoCo Warp) is used on a GPU when
installed, else ``impl="jax"``.
"""

from __future__ import annotations

import collections
import queue
import time
from collections.abc import Callable

import mujoco
import numpy as np

from eval.backends.batch import Batch, alone
from eval.backends.mjx_device import (
    CAPACITY_OVERFLOW,
    CAPACITY_RETRIES,
    block_padded,
    collection_paused,
    constraint_rows,
    default_impl,
    enable_compilation_cache,
    warp_installed,
    warp_model,
)
from eval.backends.mjx_jax import JaxSteps
from eval.backends.mjx_stats import MjxStats
from eval.backends.warp_native import NativeWarp
from eval.backends.warp_pool import WorldPool
from eval.errors import BackendUnavailableError


class MjxUnavailableError(BackendUnavailableError):
    """JAX or MJX is missing, or the batch cannot run on MJX; the message says what to do."""


POOL_WORLDS = 16384  # the widest pool on a GPU
POOL_FEED = 256  # trials a batch handed to a pool (it takes them as they are planned)


class MjxBackend:
    """Runs batches on every local JAX device, the trials split evenly between them (graph
    mode ``native``: on the first GPU only).

    A chunk of trials is stepped in blocks of ``BLOCK_STEPS`` (a jitted scan, or a replayed
    CUDA graph), the state staying on the device between blocks, so one compilation serves
    every trial length and object of one model structure.
    """

    name = "mjx"
    takes_queue = True

    def __init__(
        self,
        impl: str | None = None,
        chunk: int = 4096,
        contacts_per_world: int = 64,
        graph_mode: str | None = None,
        streams: int = 4,
        pool: int | None = None,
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
        if self.impl == "warp" and not on_cpu and graph_mode in (None, "auto"):
            # Measured on an H100: native stepped 1.33x (4,096 worlds) and 1.23x (16,384) the
            # rate of warp_staged, and a 10k-trial run took 100 s rather than 217 s.
            graph_mode = "native" if len(jax.devices()) == 1 else "warp_staged"
        if graph_mode == "native" and self.impl != "warp":
            raise MjxUnavailableError("mjx graph mode native is MuJoCo Warp's: --mjx-impl warp")
        if self.impl == "warp" and on_cpu and graph_mode not in (None, "auto", "none", "native"):
            raise MjxUnavailableError(
                f"mjx graph mode {graph_mode} captures CUDA graphs: it needs a GPU (here: auto "
                "or none)"
            )
        self.graph_mode = graph_mode
        self._streams = streams
        if pool is None:  # a pool pays off on a GPU; on a CPU worlds cost the same one by one
            pool = POOL_WORLDS if graph_mode == "native" and not on_cpu else 0
        self.pool = pool if graph_mode == "native" else 0
        # A pool takes trials as they are planned: the host hands them on in small batches.
        self.chunk = min(chunk, POOL_FEED) if self.pool else chunk
        self.stats = MjxStats(impl=self.impl, contacts_per_world=contacts_per_world)
        self._jax = JaxSteps(self.impl, graph_mode, self.stats)

    def record(self) -> dict:
        """The manifest's ``backend`` entry."""
        return {"name": self.name, **self.stats.record()}

    @property
    def streams(self) -> int:
        """Chunks stepped side by side: ``streams`` in graph mode ``native`` (each on its own
        CUDA stream; on a CPU, in turns), else one at a time."""
        return self._streams if self.graph_mode == "native" else 1

    def run(self, batch: Batch) -> np.ndarray:
        """Sensor data (n, k, nsensordata) at each trial's checkpoints; NaN from divergence on,
        and for a trial whose contacts outgrew the warp buffers after every retry.

        Trials are chunked in order of length, so a chunk steps only as long as its own longest
        trial; a chunk holds ``chunk`` worlds, or (under JAX) the power of two that fits its
        trials (few batch shapes to compile). A trial whose contacts outgrew the buffers runs
        again (with the others that did) on buffers twice as large."""
        return alone(self.run_queue, batch)

    def run_queue(self, jobs: queue.Queue, done: Callable[[object, np.ndarray], None]) -> float:
        """Steps the batches put on ``jobs`` as ``(key, batch)`` until a ``None``; calls
        ``done(key, sensors)`` (``run``'s result) as each batch completes. Returns the seconds
        spent simulating (not waiting for batches).

        Up to ``streams`` chunks step side by side, and a batch that arrives joins them at the
        next block of steps: physics starts with the first chunk and keeps pace with the
        batches as they come, rather than one chunk after another."""
        if self.pool:
            return self._run_pool(jobs, done)
        active: list[tuple[_BatchRun, np.ndarray, object]] = []
        waiting: collections.deque[tuple[_BatchRun, np.ndarray]] = collections.deque()
        feed, start = _Feed(jobs), time.perf_counter()
        while feed.more or active or waiting:
            while len(active) + len(waiting) < self.streams and (
                job := feed.take(wait=not (active or waiting))
            ):
                opened = self._open(*job, done)
                chunks = opened.chunks(self.chunk)
                waiting.extend((opened, trials) for trials in chunks)
                if not chunks:  # an empty batch is done as it comes
                    done(opened.key, opened.out)
            while waiting and len(active) < self.streams:
                opened, trials = waiting.popleft()
                active.append((opened, trials, self._start(opened, trials)))
            still = []
            for opened, trials, chunk in active:
                if chunk.advance():
                    still.append((opened, trials, chunk))
                else:
                    waiting.extendleft(self._finish(opened, trials, chunk))
            active = still
        return time.perf_counter() - start - feed.idle

    def _run_pool(self, jobs: queue.Queue, done: Callable[[object, np.ndarray], None]) -> float:
        """``run_queue`` on pools of worlds (``warp_pool``), one a model structure: each batch's
        trials join their pool as the batch comes, and every pool steps a block in turn."""
        pools: dict[int, tuple[mujoco.MjModel, WorldPool]] = {}
        feed, start = _Feed(jobs), time.perf_counter()
        while feed.more or any(pool.busy for _, pool in pools.values()):
            wait = not any(pool.busy for _, pool in pools.values())
            while job := feed.take(wait):
                wait = False
                key, batch = job
                source = self._source(batch)  # checked per batch, copied once per pool
                opened = _BatchRun(key, batch, source, None, done, 1, False)
                opened.running = len(batch.controls)
                if not opened.running:
                    done(key, opened.out)
                    continue
                if id(source) not in pools:
                    pools[id(source)] = source, self._pool(self._model(batch), batch)
                pools[id(source)][1].add(opened, range(opened.running))
            for _, pool in pools.values():
                if pool.busy:
                    pool.advance()
        self.stats.gpu_seconds += sum(pool.staging.gpu_seconds() for _, pool in pools.values())
        return time.perf_counter() - start - feed.idle

    def _pool(self, model: mujoco.MjModel, batch: Batch) -> WorldPool:
        """A pool of worlds for the model structure of ``batch``."""
        fields = tuple(batch.shared.values[0]) if batch.shared is not None else ()
        return WorldPool(
            model,
            fields,
            self._device(),
            self.stats,
            max_width=self.pool,
            quantum=max(1, self.pool // 16),
            capacity_retries=CAPACITY_RETRIES,
        )

    def _devices(self) -> list:
        """JAX's devices, the first noted in the statistics (graph mode native runs there)."""
        import jax

        devices = jax.devices()
        self.stats.device = str(devices[0])
        self.stats.deterministic = not (self.impl == "warp" and devices[0].platform == "gpu")
        return devices

    def _device(self) -> str:
        """The Warp device of graph mode native: the first GPU, or the CPU."""
        self.stats.graph_mode = "native"
        return "cuda:0" if self._devices()[0].platform == "gpu" else "cpu"

    def _open(self, key, batch: Batch, done) -> _BatchRun:
        model = self._model(batch)
        if self.graph_mode == "native":
            start = NativeWarp(model, batch, self._device()).start
            multiple, pow2 = 1, False
        else:
            devices = self._devices()
            simulate = self._jax.chunks(model, batch, devices)
            start = lambda *args: _Finished(simulate(*args))  # noqa: E731
            multiple, pow2 = len(devices), True  # every device gets the same share
        return _BatchRun(key, batch, model, start, done, multiple, pow2)

    def _start(self, opened: _BatchRun, trials: np.ndarray):
        """Starts a chunk of ``trials``, padded with repeated trials to its size."""
        size = len(trials)
        if opened.pow2:
            size = min(self.chunk, 1 << (size - 1).bit_length())
        size += -size % opened.multiple
        contacts = self.stats.contacts_per_world
        self.stats.constraints_per_world = constraint_rows(opened.model, contacts)
        steps = int(opened.lengths[trials].max())
        self.stats.world_steps += size * block_padded(steps)
        self.stats.trial_steps += int(opened.lengths[trials].sum())
        with collection_paused():
            return opened.start(
                np.resize(trials, size), steps, contacts, self.stats.constraints_per_world
            )

    def _finish(self, opened: _BatchRun, trials: np.ndarray, chunk) -> list:
        """Records a chunk that has stepped to its end; the chunk to run again, if any."""
        sensors, overflow = chunk.result()
        opened.out[trials] = sensors[: len(trials)]
        opened.running -= 1
        lost = (overflow[: len(trials)] & CAPACITY_OVERFLOW) != 0
        retry = []
        if lost.any() and self.stats.overflow_retries < CAPACITY_RETRIES:
            self.stats.overflow_retries += 1
            self.stats.contacts_per_world *= 2  # the buffers stay doubled
            opened.running += 1
            retry = [(opened, trials[lost])]  # only those trials run again
        elif lost.any():
            opened.out[trials[lost]] = np.nan
            self.stats.overflowed_trials += int(lost.sum())
        if not opened.running:
            opened.done(opened.key, opened.out)
        return retry

    @property
    def pads_objects(self) -> bool:
        """Whether trials of different objects (see ``mjcf.padded``) can share a batch."""
        return self.impl == "warp"

    def _model(self, batch: Batch) -> mujoco.MjModel:
        """The one model the batch's trials are simulated on (per-world values aside), as the
        implementation takes it."""
        source = self._source(batch)
        return warp_model(source) if self.impl == "warp" else source

    def _source(self, batch: Batch) -> mujoco.MjModel:
        """The model all the batch's trials share: its padded scene's, or its one model.

        Raises:
            MjxUnavailableError: trials of several models that this implementation cannot
                batch.
        """
        if batch.shared is not None:
            if not self.pads_objects:
                raise MjxUnavailableError(
                    "trials of several objects, or with mass/friction jitter, share a batch "
                    "only under MuJoCo Warp: --mjx-impl warp, or the cpu backend"
                )
            return batch.shared.model
        model = batch.models[0]
        if any(m is not model for m in batch.models):
            raise MjxUnavailableError(
                "the mjx backend runs one model per batch unless its trials come padded to one "
                "structure (mjcf.padded); mass/friction jitter needs that, or the cpu backend"
            )
        return model


class _Feed:
    """The queue of ``(key, batch)`` jobs, whether it has ended, and the seconds spent waiting
    on it (time not spent simulating)."""

    def __init__(self, jobs: queue.Queue) -> None:
        self.jobs, self.more, self.idle = jobs, True, 0.0

    def take(self, wait: bool):
        """The next job; None when none is there yet (``wait`` false) or the queue has ended."""
        if not self.more:
            return None
        asked = time.perf_counter()
        try:
            job = self.jobs.get(block=wait)
        except queue.Empty:
            return None
        finally:
            if wait:
                self.idle += time.perf_counter() - asked
        self.more = job is not None
        return job


class _BatchRun:
    """A batch in flight: its chunks' starter and the sensors of those that have finished."""

    def __init__(self, key, batch: Batch, model, start, done, multiple: int, pow2: bool) -> None:
        self.key, self.batch, self.model, self.start, self.done = key, batch, model, start, done
        self.multiple, self.pow2 = multiple, pow2
        self.lengths = np.array([len(c) for c in batch.controls])
        self.out = np.empty((len(batch.controls), batch.checkpoints.shape[1], model.nsensordata))
        self.running = 0

    def finish(self, row: int, sensors: np.ndarray) -> None:
        """Trial ``row`` has run (the pool's trials end one by one)."""
        self.out[row] = sensors
        self.running -= 1
        if not self.running:
            self.done(self.key, self.out)

    def chunks(self, size: int) -> list[np.ndarray]:
        """The batch's trials in order of length, ``size`` at a time."""
        order = np.argsort(self.lengths, kind="stable")
        chunks = [order[start : start + size] for start in range(0, len(order), size)]
        self.running = len(chunks)
        return chunks


class _Finished:
    """A chunk already stepped to its end (the JAX path runs a chunk in one call)."""

    def __init__(self, result: tuple[np.ndarray, np.ndarray]) -> None:
        self._result = result

    def advance(self) -> bool:
        return False

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        return self._result
