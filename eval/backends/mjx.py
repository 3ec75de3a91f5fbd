"""MJX backend: the cpu backend's inputs and outputs, thousands of trials at once on MJX.

Only the sensors at each trial's checkpoints are kept, so memory does not grow with the trial
length; batches are chunked by trial length to a few sizes (``chunk``, or a power of two for the
last chunk, padded). Two ways to step a chunk: under JAX (``mjx_jax``: ``jax.vmap`` over trials,
``jax.lax.scan`` over steps, jitted once per batch shape, JAX's persistent compilation cache
across runs), or for MuJoCo Warp natively (``warp_native``, graph mode ``native``: the step
captured once as a CUDA graph). ``impl="warp"`` (MuJoCo Warp) is used on a GPU when installed,
else ``impl="jax"``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from eval.backends import Batch
from eval.backends.mjx_device import (
    block_padded,
    collection_paused,
    constraint_rows,
    default_impl,
    enable_compilation_cache,
    warp_installed,
    warp_model,
)
from eval.backends.mjx_jax import JaxSteps
from eval.backends.warp_native import NativeWarp
from eval.config import RunConfigError


class MjxUnavailableError(RunConfigError):
    """JAX or MJX is missing, or the batch cannot run on MJX; the message says what to do."""


# MuJoCo Warp's capacity bits (OverflowType): a world that sets one lost contacts or constraints.
# Contact overflow is set in every world (their contacts share one buffer), constraint rows per
# world. The solver-iteration bits (1 << 9, 1 << 10) are not capacity: the result stays valid.
CAPACITY_OVERFLOW = (1 << 9) - 1
CAPACITY_RETRIES = 3  # doublings of the warp buffers before an overflowing trial is given up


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
    """Runs batches on every local JAX device, the trials split evenly between them (graph
    mode ``native``: on the first GPU only).

    A chunk of trials is stepped in blocks of ``BLOCK_STEPS`` (a jitted scan, or a replayed
    CUDA graph), the state staying on the device between blocks, so one compilation serves
    every trial length and object of one model structure.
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
        if graph_mode == "native" and self.impl != "warp":
            raise MjxUnavailableError("mjx graph mode native is MuJoCo Warp's: --mjx-impl warp")
        if self.impl == "warp" and on_cpu and graph_mode not in (None, "auto", "none", "native"):
            raise MjxUnavailableError(
                f"mjx graph mode {graph_mode} captures CUDA graphs: it needs a GPU (here: auto "
                "or none)"
            )
        self.chunk = chunk
        self.graph_mode = graph_mode
        self.stats = MjxStats(impl=self.impl, contacts_per_world=contacts_per_world)
        self._jax = JaxSteps(self.impl, graph_mode, self.stats)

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
        if self.graph_mode == "native":
            self.stats.graph_mode = "native"
            simulate = NativeWarp(
                model, batch, "cuda:0" if devices[0].platform == "gpu" else "cpu"
            ).run
        else:
            simulate = self._jax.chunks(model, batch, devices)
        out = np.empty((n, batch.checkpoints.shape[1], model.nsensordata))
        chunks = [order[start : start + self.chunk] for start in range(0, n, self.chunk)]
        while chunks:
            trials = chunks.pop(0)
            size = min(self.chunk, 1 << (len(trials) - 1).bit_length())
            size += -size % len(devices)  # every device gets the same share of a chunk
            rows = np.resize(trials, size)  # padded with repeated trials
            contacts = self.stats.contacts_per_world
            self.stats.constraints_per_world = constraint_rows(model, contacts)
            steps = lengths[trials].max()
            with collection_paused():
                sensors, overflow = simulate(
                    rows, steps, contacts, self.stats.constraints_per_world
                )
            self.stats.world_steps += size * block_padded(steps)
            out[trials] = sensors[: len(trials)]
            lost = (overflow[: len(trials)] & CAPACITY_OVERFLOW) != 0
            if not lost.any():
                continue
            if self.stats.overflow_retries < CAPACITY_RETRIES:  # buffers stay doubled
                self.stats.overflow_retries += 1
                self.stats.contacts_per_world *= 2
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
