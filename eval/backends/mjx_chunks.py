"""The mjx backend's chunk path: each batch's trials in chunks of ``chunk`` worlds, sorted by
length so a chunk steps only as long as its own longest trial, up to ``streams`` chunks side by
side; a chunk whose contacts outgrew the buffers runs again on doubled buffers.

A chunk is started by the implementation (``warp_native.NativeWarp.start``: a ``ChunkRun``
stepped block by block; or the JAX path, which steps it whole in one call: ``Finished``), and
stepped with ``advance()`` until it returns false; ``result()`` then gives its sensors and
overflow flags.
"""

from __future__ import annotations

import collections
import queue
import time
from collections.abc import Callable

import numpy as np

from eval.backends.batch import Batch, BatchRun, Feed
from eval.backends.mjx_device import (
    CAPACITY_OVERFLOW,
    CAPACITY_RETRIES,
    block_padded,
    collection_paused,
    constraint_rows,
)
from eval.backends.mjx_stats import MjxStats


class ChunkedBatch(BatchRun):
    """A batch in flight on the chunk path: its chunks' starter and its trials' lengths.

    Args:
        model: the model the chunks are stepped on, as the implementation takes it.
        start: ``start(rows, steps, contacts, constraint_rows)``: a chunk of ``rows`` begun.
        multiple: chunk sizes are multiples of it (the JAX devices sharing a chunk).
        pow2: whether a short chunk is padded to a power of two (few shapes to compile).
    """

    def __init__(
        self, key, batch: Batch, model, start: Callable, done, multiple: int, pow2: bool
    ) -> None:
        super().__init__(key, batch, done)
        self.model, self.start, self.multiple, self.pow2 = model, start, multiple, pow2
        self.lengths = np.array([len(c) for c in batch.controls])

    def chunks(self, size: int) -> list[np.ndarray]:
        """The batch's trials in order of length, ``size`` at a time."""
        order = np.argsort(self.lengths, kind="stable")
        chunks = [order[start : start + size] for start in range(0, len(order), size)]
        self.running = len(chunks)
        return chunks


class Finished:
    """A chunk already stepped to its end (the JAX path runs a chunk in one call)."""

    def __init__(self, result: tuple[np.ndarray, np.ndarray]) -> None:
        self._result = result

    def advance(self) -> bool:
        return False

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        return self._result


class ChunkLoop:
    """Steps the batches of a queue in chunks, ``streams`` of them side by side.

    Args:
        open_batch: ``open_batch(key, batch, done)``: the ``ChunkedBatch`` of a job.
        stats: the backend's statistics, updated as the chunks run.
        chunk: the widest chunk (worlds).
        streams: chunks stepped side by side.
    """

    def __init__(
        self,
        open_batch: Callable[[object, Batch, Callable], ChunkedBatch],
        stats: MjxStats,
        chunk: int,
        streams: int,
    ) -> None:
        self.open_batch, self.stats, self.chunk, self.streams = open_batch, stats, chunk, streams

    def run(self, jobs: queue.Queue, done: Callable[[object, np.ndarray], None]) -> float:
        """``MjxBackend.run_queue`` on chunks: a batch that arrives joins the chunks in flight
        at their next block of steps. Returns the seconds spent simulating."""
        active: list[tuple[ChunkedBatch, np.ndarray, object]] = []
        waiting: collections.deque[tuple[ChunkedBatch, np.ndarray]] = collections.deque()
        feed, start = Feed(jobs), time.perf_counter()
        while feed.more or active or waiting:
            while len(active) + len(waiting) < self.streams and (
                job := feed.take(wait=not (active or waiting))
            ):
                opened = self.open_batch(*job, done)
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

    def _start(self, opened: ChunkedBatch, trials: np.ndarray):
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

    def _finish(self, opened: ChunkedBatch, trials: np.ndarray, chunk) -> list:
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
