"""Seconds per pipeline stage (render, plan, IK, physics, ...), as the run manifest reports them."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field


@dataclass
class Milestones:
    """Wall seconds from the start of a run's trials to the first time it reached each of its
    milestones (workers spawned, backend made, first and last trials planned, physics done):
    where the wall went that the stages' summed seconds do not tell."""

    start: float = field(default_factory=time.perf_counter)
    seconds: dict[str, float] = field(default_factory=dict)

    def reach(self, name: str) -> None:
        """Notes ``name`` as reached now, unless it was reached before."""
        self.seconds.setdefault(name, round(time.perf_counter() - self.start, 3))


@dataclass
class Timer:
    """Seconds spent per stage of the pipeline, what the backend reported, the objects the
    run went on without (each with the reason it could not be built), the rows it resumed
    from an earlier, stopped run of its config (their seconds are not counted here) and the
    run's milestones (shared by the points run together)."""

    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    milestones: Milestones = field(default_factory=Milestones)
    backend: dict = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    resumed: int = 0
    _inner: list[float] = field(default_factory=list, repr=False)  # per open stage

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Times the block as ``name``; a stage opened inside it counts as its own, not as this
        one (the planner's reachability IK is IK, not planning)."""
        start = time.perf_counter()
        self._inner.append(0.0)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - start
            self.seconds[name] += elapsed - self._inner.pop()
            if self._inner:
                self._inner[-1] += elapsed
