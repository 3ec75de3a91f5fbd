"""MJX backend: the cpu backend's inputs and outputs, thousands of trials at once on MJX.

Only the sensors at each trial's checkpoints are kept, so memory does not grow with the trial
length. Three ways to step trials: by default on a GPU under MuJoCo Warp, one pool of worlds per
model structure, each world taking the next trial when its own ends (``warp_pool``); else in chunks
of one batch's trials sorted by length (``mjx_chunks``), stepped natively by MuJoCo Warp
(``warp_native``, graph mode ``native``: the step captured once as a CUDA graph, up to
``streams`` chunks side by side) or under JAX (``mjx_jax``: ``jax.vmap`` over trials,
``jax.lax.scan`` over steps, the last chunk padded to a power of two, few shapes to compile,
JAX's persistent compilation cache across runs). ``impl="warp"`` (MuJoCo Warp) is used on a GPU
when installed, else ``impl="jax"``.
"""

from __future__ import annotations

import queue
import sys
import time
from collections import Counter
from collections.abc import Callable

import mujoco
import numpy as np
from tqdm import tqdm

from eval.backends.batch import Batch, BatchRun, Feed, alone
from eval.backends.mjx_chunks import ChunkedBatch, ChunkLoop, Finished
from eval.backends.mjx_device import (
    CAPACITY_RETRIES,
    default_impl,
    enable_compilation_cache,
    quick_thread_switches,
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
WIDTH_STEPS = 64  # a pool's widths are multiples of its widest / WIDTH_STEPS
POOL_FEED = 256  # trials a batch handed to a pool (it takes them as they are planned)
TIMELINE_SECONDS = 1.0  # the pool's timeline in the manifest: an entry about this often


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
        if on_cpu:  # its progress bar would stand still for minutes, as if hung
            tqdm.write(
                "graspeval: mjx on a CPU is for checking the GPU path: a tenth of a second a "
                "step, ten minutes or more a trial on a few cores (--backend cpu for results)",
                file=sys.stderr,
            )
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

        Physics starts with the first batch and keeps pace with the batches as they come: in a
        pool of worlds, or up to ``streams`` chunks side by side (``mjx_chunks``)."""
        if self.pool:
            return self._run_pool(jobs, done)
        return ChunkLoop(self._open, self.stats, self.chunk, self.streams).run(jobs, done)

    def _run_pool(self, jobs: queue.Queue, done: Callable[[object, np.ndarray], None]) -> float:
        """``run_queue`` on pools of worlds (``warp_pool``), one a model structure: each batch's
        trials join their pool as the batch comes, and every pool steps a block in turn.

        A batch is taken only while fewer trials than the widest pool wait for worlds: enough
        for the pools to grow to their width, and the batches not taken stay queued, where a
        stopped run drops them (``eval.execution.local``). Python switches threads quickly
        meanwhile (``quick_thread_switches``)."""
        with quick_thread_switches():
            return self._step_pools(jobs, done)

    def _step_pools(self, jobs: queue.Queue, done: Callable[[object, np.ndarray], None]) -> float:
        """``_run_pool``'s loop."""
        pools: dict[int, tuple[mujoco.MjModel, WorldPool]] = {}
        feed, start, taking = Feed(jobs), time.perf_counter(), 0.0
        while feed.more or any(pool.busy for _, pool in pools.values()):
            wait = not any(pool.busy for _, pool in pools.values())
            began = time.perf_counter()
            while sum(len(pool.waiting) for _, pool in pools.values()) < self.pool and (
                job := feed.take(wait)
            ):
                wait = False
                key, batch = job
                source = self._source(batch)  # checked per batch, copied once per pool
                opened = BatchRun(key, batch, done)
                opened.running = len(batch.controls)
                if not opened.running:
                    done(key, opened.out)
                    continue
                if id(source) not in pools:
                    pools[id(source)] = source, self._pool(self._model(batch), batch)
                pools[id(source)][1].add(opened, range(opened.running))
            taking += time.perf_counter() - began
            if not feed.more and self.stats.fed_seconds is None:
                self.stats.fed_seconds = round(time.perf_counter() - start, 3)
                self.stats.fed_world_steps = self.stats.world_steps
                parts = sum((pool.host_seconds for _, pool in pools.values()), Counter())
                self.stats.note_feed_host(self.stats.fed_seconds, taking, parts)
            for _, pool in pools.values():
                if pool.busy:
                    pool.advance()
            self._sample(start, [pool for _, pool in pools.values()])
        self._sample(start, [pool for _, pool in pools.values()], last=True)
        blocks = sorted(
            (queued - start, seconds)
            for _, pool in pools.values()
            for queued, seconds in zip(pool.block_times, pool.staging.gpu_seconds(), strict=True)
        )
        self.stats.add_gpu_seconds(blocks)
        return time.perf_counter() - start - feed.idle

    def _sample(self, start: float, pools: list[WorldPool], last: bool = False) -> None:
        """Adds the pools' worlds, trials and world steps so far to the timeline,
        ``TIMELINE_SECONDS`` after the entry before (``last``: whenever)."""
        now = time.perf_counter() - start
        timeline = self.stats.timeline
        if not last and timeline and now - timeline[-1][0] < TIMELINE_SECONDS:
            return
        counts = [sum(p.width for p in pools), sum(p.running for p in pools)]
        waiting = sum(len(p.waiting) for p in pools)
        timeline.append([round(now, 3), *counts, waiting, self.stats.world_steps])

    def _pool(self, model: mujoco.MjModel, batch: Batch) -> WorldPool:
        """A pool of worlds for the model structure of ``batch``."""
        fields = tuple(batch.shared.values[0]) if batch.shared is not None else ()
        return WorldPool(
            model,
            fields,
            self._device(),
            self.stats,
            max_width=self.pool,
            quantum=max(1, self.pool // WIDTH_STEPS),
            capacity_retries=CAPACITY_RETRIES,
        )

    def _devices(self) -> list:
        """JAX's devices, the first noted in the statistics (graph mode native runs there)."""
        import jax

        devices = jax.devices()
        self.stats.device, self.stats.device_kind = str(devices[0]), devices[0].device_kind
        self.stats.deterministic = not (self.impl == "warp" and devices[0].platform == "gpu")
        return devices

    def _device(self) -> str:
        """The Warp device of graph mode native: the first GPU, or the CPU."""
        self.stats.graph_mode = "native"
        return "cuda:0" if self._devices()[0].platform == "gpu" else "cpu"

    def _open(self, key, batch: Batch, done) -> ChunkedBatch:
        model = self._model(batch)
        if self.graph_mode == "native":
            start = NativeWarp(model, batch, self._device(), field_rows=self.chunk).start
            multiple, pow2 = 1, False
        else:
            devices = self._devices()
            simulate = self._jax.chunks(model, batch, devices)
            start = lambda *args: Finished(simulate(*args))  # noqa: E731
            multiple, pow2 = len(devices), True  # every device gets the same share
        return ChunkedBatch(key, batch, model, start, done, multiple, pow2)

    @property
    def pads_objects(self) -> bool:
        """Whether trials of different objects (see ``mjcf.padded``) can share a batch."""
        return self.impl == "warp"

    @property
    def mesh_slots(self) -> bool:
        """Whether padded structures may point their hull geoms at each world's meshes: MuJoCo
        Warp takes a mesh id per world, MJX's JAX path does not."""
        return self.impl == "warp" and self.graph_mode == "native"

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
            if "geom_dataid" in batch.shared.values[0] and not self.mesh_slots:
                raise MjxUnavailableError(
                    "objects padded with per-world meshes (mjcf.padded, mesh_slots) run only "
                    "in MuJoCo Warp's native graph mode: --mjx-impl warp --mjx-graph-mode native"
                )
            return batch.shared.model
        model = batch.models[0]
        if any(m is not model for m in batch.models):
            raise MjxUnavailableError(
                "the mjx backend runs one model per batch unless its trials come padded to one "
                "structure (mjcf.padded); mass/friction jitter needs that, or the cpu backend"
            )
        return model
