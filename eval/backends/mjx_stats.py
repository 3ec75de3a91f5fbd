"""What the mjx backend did in a run, for the manifest: its implementation, device, compilations,
buffers and precision."""

from __future__ import annotations

import bisect
import itertools
from dataclasses import asdict, dataclass, field


@dataclass
class MjxStats:
    """What the backend did: compilations per batch shape, the implementation and its buffers."""

    impl: str = ""
    device: str = ""
    device_kind: str = ""  # the device's model, as JAX names it ("NVIDIA H100 80GB HBM3", "cpu")
    compiles: int = 0
    shapes: list[tuple[int, int]] = field(default_factory=list)
    world_steps: int = 0  # physics steps of all worlds, padding included
    trial_steps: int = 0  # physics steps the trials asked for
    gpu_seconds: float = 0.0  # pool: seconds the GPU spent on blocks of steps (CUDA events)
    pool_widths: list[int] = field(default_factory=list)  # pool: the widths it stepped, in turn
    pool_sets: list[int] = field(default_factory=list)  # pool: the worlds of each set allocated
    rebuild_seconds: float = 0.0  # pool: host seconds spent building sets of worlds
    rewiden_seconds: float = 0.0  # pool: host seconds spent changing the worlds stepped in a set
    # pool: [seconds into the physics, worlds, trials running, trials waiting, world steps so
    # far, GPU seconds of the blocks queued so far] of all pools, about every TIMELINE_SECONDS
    # and at the end: where a run's wall went (feeding, draining), the steps a second and the
    # GPU's busy share between two entries
    timeline: list[list[float]] = field(default_factory=list)
    fed_seconds: float | None = None  # pool: seconds into the physics when the last batch came
    fed_world_steps: int | None = None  # pool: the world steps stepped by then
    # pool: the host's seconds by then, by what the pool's loop was doing (its rest: the loop's
    # own bookkeeping); with the GPU's share of them, whether the feeding was the host's or the
    # GPU's pace
    feed_host_seconds: dict[str, float] = field(default_factory=dict)
    precision: str = "float32"
    deterministic: bool = True
    contacts_per_world: int = 0
    constraints_per_world: int = 0
    overflow_retries: int = 0
    overflowed_trials: int = 0
    graph_mode: str = ""

    def note_feed_host(self, seconds: float, taking: float, parts: dict[str, float]) -> None:
        """``feed_host_seconds``: of the ``seconds`` until the last batch came, ``taking`` spent
        taking batches and ``parts`` in the pools' parts (``WorldPool.host_seconds``)."""
        split = {
            part: round(value, 3) for part, value in {"taking batches": taking, **parts}.items()
        }
        # the rest from the rounded parts, so that they add up to ``seconds`` as the manifest
        # says them (seven parts each rounded apart could miss it by 3.5 ms)
        split["the loop's rest"] = round(seconds - sum(split.values()), 3)
        self.feed_host_seconds = split

    def add_gpu_seconds(self, blocks: list[tuple[float, float]]) -> None:
        """Adds the GPU seconds of ``blocks`` ((seconds into the physics it was queued, its GPU
        seconds), in order) to ``gpu_seconds`` and, summed up to each entry's time, to the
        timeline."""
        queued = [at for at, _ in blocks]
        so_far = list(itertools.accumulate((seconds for _, seconds in blocks), initial=0.0))
        for entry in self.timeline:
            entry.append(round(so_far[bisect.bisect_right(queued, entry[0])], 3))
        self.gpu_seconds += so_far[-1]

    def record(self) -> dict:
        """The manifest's ``backend`` entry."""
        record = asdict(self)
        if self.trial_steps:
            record["world_steps_per_trial_step"] = round(self.world_steps / self.trial_steps, 4)
        if self.timeline and self.fed_seconds is not None:
            record |= self._pool_summary()
        if self.impl == "warp":
            record["note"] = (
                "MuJoCo Warp on a GPU sums contact forces with atomics: reruns may differ in the "
                "last bits, so outcomes near a threshold can flip between runs"
            )
        return record

    def _pool_summary(self) -> dict:
        """The pool's whole run in a few figures: its seconds (from its start to its last
        trial's end), world steps a second over them, the GPU's busy share, and its drain (the
        seconds and world steps after the last batch came)."""
        seconds = self.timeline[-1][0]
        return {
            "pool_seconds": seconds,
            "world_steps_per_second": round(self.world_steps / seconds) if seconds else None,
            "gpu_busy": round(self.gpu_seconds / seconds, 3) if seconds else None,
            "drain_seconds": round(seconds - self.fed_seconds, 3),
            "drain_world_steps": self.world_steps - (self.fed_world_steps or 0),
        }
