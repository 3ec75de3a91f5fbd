"""Host rows to the GPU and back without waiting for it: pinned buffers used in turn, events
that say when a copy has run, and GPU timing of the blocks of steps.

A copy from ordinary (pageable) host memory may make the host wait until the stream is idle,
which would leave the GPU without a next block while the host loads trials; a copy from pinned
memory is queued like a kernel. Allocating or freeing pinned memory synchronises the whole device
(the CUDA programming guide lists a page-locked allocation among the implicit synchronisations;
cudaFreeHost waits for the device), so the pinned buffers of downloads and index arrays are
lent and reused, never made per copy: an index array's until a later mark is waited for (its
copy has run), a download's until its reader gives it back. On a CPU every copy runs at once and
the events are void.
"""

from __future__ import annotations

import collections
import contextlib
import time

import numpy as np

SLOTS = 2  # pinned buffers per kind of row: one being copied, one being filled


class Staging:
    """The pinned buffers, events and kept-alive arrays of one CUDA stream (or of a CPU)."""

    rows_per_upload = 512  # trials loaded per upload: ~150 MB of pinned controls a buffer

    def __init__(self, device, stream) -> None:
        import warp as wp

        self._wp, self.device, self.stream = wp, device, stream
        self._pinned = device.is_cuda
        self._buffers: dict[str, collections.deque] = collections.defaultdict(collections.deque)
        self._kept: list[tuple[int, object]] = []
        # host buffers (pinned on a GPU) by dtype: free ones; those lent as copies' sources,
        # with the marks they were lent after; those lent to downloads, by address
        self._spare: dict[object, list] = collections.defaultdict(list)
        self._lent: list[tuple[int, object, object]] = []
        self._downloads: dict[int, tuple[object, object]] = {}
        self._marks = 0  # events recorded so far
        self._blocks: list[tuple[object, object] | None] = []  # (start, end) timing events
        self.wait_seconds = 0.0  # host seconds spent waiting for the GPU

    def upload(self, name: str, values: np.ndarray, dtype):
        """``values`` (n, columns) on the device as a (n, columns) array of ``dtype``."""
        wp = self._wp
        n, columns = values.shape
        size = max(1, n * columns)
        slots = self._buffers[name]
        if len(slots) < SLOTS or slots[0][0].size < size:
            host = self._spare_buffer(size, dtype)  # as the trials loaded at once vary: few
            slot = [host, wp.empty(host.size, dtype=dtype, device=self.device), None]
            if len(slots) == SLOTS:  # its host buffer a spare once its last copy has run
                old_host, old_device, _ = slots.popleft()
                self._lent.append((self._marks, dtype, old_host))
                self.keep(old_device)
        else:
            slot = slots.popleft()
            if slot[2] is not None:
                self._wait_for(slot[2])  # its host memory was read by the copy
        slot[0].numpy()[: n * columns] = values.reshape(-1)
        wp.copy(slot[1], slot[0], count=n * columns)
        slot[2] = self.stream.record_event() if self.stream is not None else None
        slots.append(slot)
        return wp.array(ptr=slot[1].ptr, dtype=dtype, shape=(n, columns), device=self.device)

    def download(self, rows, worlds):
        """Rows ``worlds`` (a device index array) of the flat array ``rows``, copied into
        pinned host memory: read it after ``wait`` on a later ``mark``, then ``give_back``."""
        from eval.backends.warp_worlds import move_rows

        wp = self._wp
        n, columns = worlds.shape[0], rows.shape[1]
        compact = wp.empty((n, columns), dtype=rows.dtype, device=self.device)
        move_rows(rows, worlds, compact, self.indices(np.arange(n)))
        buffer = self._spare_buffer(n * columns, rows.dtype)
        host = buffer[: n * columns].reshape((n, columns))
        self._downloads[host.ptr] = rows.dtype, buffer
        wp.copy(host, compact)
        self.keep(compact)
        return host

    def give_back(self, *downloads) -> None:
        """Takes back the host buffers of ``downloads`` once they are read."""
        for host in downloads:
            dtype, buffer = self._downloads.pop(host.ptr)
            self._spare[dtype].append(buffer)

    def indices(self, values) -> object:
        """``values`` as a device array of ints, kept alive until the kernels that read it ran
        (copied from a lent host buffer: a copy from pageable memory may wait for the GPU)."""
        wp = self._wp
        values = np.asarray(values, dtype=np.int32).reshape(-1)
        buffer = self._spare_buffer(len(values), wp.int32)
        self._lent.append((self._marks, wp.int32, buffer))
        host = buffer[: len(values)]
        host.numpy()[:] = values
        array = wp.empty(len(values), dtype=int, device=self.device)
        wp.copy(array, host)
        self.keep(array)
        return array

    def _spare_buffer(self, size: int, dtype):
        """A host buffer of at least ``size`` elements of ``dtype`` (pinned on a GPU): the
        smallest spare one that fits, else a new one (a power of two of elements, so that few
        sizes serve every copy)."""
        spare = self._spare[dtype]
        fits = [buffer for buffer in spare if buffer.size >= size]
        if fits:
            buffer = min(fits, key=lambda b: b.size)
            spare.remove(buffer)
            return buffer
        return self._wp.empty(_rounded_up(size), dtype=dtype, device="cpu", pinned=self._pinned)

    def keep(self, thing) -> None:
        """Holds ``thing`` (device memory queued work may still read) until a later ``wait``."""
        self._kept.append((self._marks, thing))

    def mark(self):
        """An event after everything queued so far (None on a CPU)."""
        self._marks += 1
        event = self.stream.record_event() if self.stream is not None else None
        return self._marks, event

    def wait(self, mark) -> None:
        """Waits for the work queued before ``mark``; frees what it kept and takes back the
        host buffers of the copies queued before it."""
        number, event = mark
        if event is not None:
            self._wait_for(event)
        self._kept = [(n, thing) for n, thing in self._kept if n >= number]
        lent = self._lent
        self._lent = [(n, dtype, buffer) for n, dtype, buffer in lent if n >= number]
        for n, dtype, buffer in lent:
            if n < number:
                self._spare[dtype].append(buffer)

    def _wait_for(self, event) -> None:
        began = time.perf_counter()
        self._wp.synchronize_event(event)
        self.wait_seconds += time.perf_counter() - began

    @contextlib.contextmanager
    def timed(self):
        """Times the work queued inside on the GPU (``gpu_seconds``)."""
        if self.stream is None:
            self._blocks.append(None)  # untimed: no events on a CPU
            yield
            return
        start = self._wp.Event(self.device, enable_timing=True)
        end = self._wp.Event(self.device, enable_timing=True)
        self.stream.record_event(start)
        yield
        self.stream.record_event(end)
        self._blocks.append((start, end))

    def gpu_seconds(self) -> list[float]:
        """Seconds each block of timed work ran on the GPU, in order (waits for them)."""
        elapsed = self._wp.get_event_elapsed_time
        return [0.0 if pair is None else elapsed(*pair) / 1000 for pair in self._blocks]


def _rounded_up(size: int) -> int:
    """The power of two at or above ``size`` (at least 1)."""
    return 1 << max(0, size - 1).bit_length()
