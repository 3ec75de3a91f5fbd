"""LZF decompression (Marc Lehmann's liblzf format), for PCD's ``DATA binary_compressed``.

The format is a sequence of runs, each opened by a control byte ``c``: below 32, a literal run
of ``c + 1`` bytes follows; otherwise a back-reference of ``(c >> 5) + 2`` bytes (7 in the top
bits: one more length byte is added) starting ``((c & 31) << 8) + next + 1`` bytes back, which
may overlap the bytes it produces.
"""

from __future__ import annotations


def decompress(data: bytes, size: int) -> bytes:
    """The ``size`` bytes ``data`` expands to.

    Raises:
        ValueError: the stream is truncated, refers before its start, or has another size.
    """
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        control = data[i]
        i += 1
        if control < 32:
            run = control + 1
            if i + run > n:
                raise ValueError("LZF literal run past the end of the data")
            out += data[i : i + run]
            i += run
            continue
        length = control >> 5
        if length == 7:
            length += data[i]
            i += 1
        length += 2
        start = len(out) - ((control & 31) << 8) - data[i] - 1
        i += 1
        if start < 0:
            raise ValueError("LZF back-reference before the start of the output")
        distance = len(out) - start
        if length <= distance:
            out += out[start : start + length]
        else:  # the reference overlaps what it writes: a pattern of ``distance`` bytes repeats
            pattern = out[start:]
            out += (pattern * (length // distance + 1))[:length]
    if len(out) != size:
        raise ValueError(f"LZF data expands to {len(out)} bytes, not {size}")
    return bytes(out)
