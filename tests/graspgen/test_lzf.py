"""LZF decompression on streams written by hand from the format's definition."""

from __future__ import annotations

import pytest

from graspgen.lzf import decompress


def test_a_literal_run():
    assert decompress(b"\x04hello", 5) == b"hello"


def test_a_back_reference_that_does_not_overlap():
    # "abcd", then 4 bytes from 4 back: control (4 - 2) << 5 | 0, offset byte 3 (= 4 - 1).
    assert decompress(b"\x03abcd" + bytes([2 << 5, 3]), 8) == b"abcdabcd"


def test_an_overlapping_reference_repeats_its_pattern():
    # "ab", then 7 bytes from 2 back: length 7 - 2 = 5 in the control's top bits.
    assert decompress(b"\x01ab" + bytes([5 << 5, 1]), 9) == b"ababababa"


def test_a_long_reference_takes_a_length_byte():
    # "x", then 20 bytes from 1 back: 7 in the top bits, 20 - 2 - 7 = 11 in the next byte.
    assert decompress(b"\x00x" + bytes([7 << 5, 11, 0]), 21) == b"x" * 21


def test_a_far_reference_uses_the_control_bits_for_the_offset():
    literal = bytes(range(32)) * 10  # 320 bytes in 10 literal runs of 32
    stream = b"".join(b"\x1f" + literal[i : i + 32] for i in range(0, 320, 32))
    # 3 bytes from 300 back: offset 299 = (1 << 8) + 43.
    stream += bytes([(1 << 5) | 1, 43])
    assert decompress(stream, 323) == literal + literal[20:23]


@pytest.mark.parametrize(
    ("stream", "size", "message"),
    [
        (b"\x05abc", 6, "past the end"),
        (b"\x00a" + bytes([1 << 5, 5]), 4, "before the start"),
        (b"\x02abc", 4, "expands to 3 bytes, not 4"),
    ],
)
def test_corrupt_streams_are_refused(stream, size, message):
    with pytest.raises(ValueError, match=message):
        decompress(stream, size)
