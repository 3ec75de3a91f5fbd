"""How planned trials are grouped into backend batches."""

from __future__ import annotations

from eval.execution.local import take_full_batches


def test_only_full_batches_are_taken_and_the_rest_waits():
    ready = list(range(37))
    batches = take_full_batches(ready, 16)
    assert batches == [list(range(16)), list(range(16, 32))]
    assert ready == [32, 33, 34, 35, 36]
    assert take_full_batches(ready, 16) == [] and len(ready) == 5
