"""What the mjx backend did in a run, for the manifest: its implementation, device, compilations,
buffers and precision."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class MjxStats:
    """What the backend did: compilations per batch shape, the implementation and its buffers."""

    impl: str = ""
    device: str = ""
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
    # far] of all pools, about every TIMELINE_SECONDS and at the end: where a run's wall went
    # (feeding, draining) and the steps a second between two entries
    timeline: list[list[float]] = field(default_factory=list)
    fed_seconds: float | None = None  # pool: seconds into the physics when the last batch came
    fed_world_steps: int | None = None  # pool: the world steps stepped by then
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
