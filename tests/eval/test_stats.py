"""Wilson intervals and Fisher's exact test against hand-computed values."""

from __future__ import annotations

import pytest

from eval.results.stats import fisher_p, mcnemar_p, wilson_interval


def test_wilson_interval_known_values():
    # z = 1.96: 0/10 -> [0, z^2 / (n + z^2)] = [0, 0.2775]; 5/10 -> 0.5 ± 0.2634
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize("n", [1, 3, 7, 75, 10020])
def test_no_or_every_success_bounds_the_interval_exactly(n):
    assert wilson_interval(0, n)[0] == 0.0 and wilson_interval(n, n)[1] == 1.0


def test_fisher_exact_known_value():
    # [[1, 9], [11, 3]]: the classic tea-tasting-sized table, two-sided p = 0.002759
    assert fisher_p(1, 10, 11, 14) == pytest.approx(0.002759, abs=1e-5)
    assert fisher_p(3, 10, 3, 10) == pytest.approx(1.0)


def test_mcnemar_exact_known_values():
    # 1 vs 9 discordant pairs: 2 * P(X <= 1), X ~ Bin(10, 1/2) = 2 * 11 / 1024
    assert mcnemar_p(1, 9) == pytest.approx(22 / 1024)
    assert mcnemar_p(9, 1) == pytest.approx(22 / 1024)
    assert mcnemar_p(3, 3) == 1.0  # 2 * 42 / 64 > 1: clipped
    assert mcnemar_p(0, 0) == 1.0  # no discordant pair: no evidence either way
    assert mcnemar_p(0, 6) == pytest.approx(2 / 64)


def test_a_rate_cell_gives_the_rate_its_wilson_interval_and_count():
    from eval.results import counted_cell, percent_cell, rate_entry

    # 1 of 4: Wilson's 95 % interval by hand is [0.0456, 0.6994]
    assert percent_cell(rate_entry(1, 4)) == "25.0% [5–70]"
    assert counted_cell(rate_entry(1, 4)) == "25.0% [5–70] (1/4)"
    assert counted_cell(None, 0.375) == "37.5%"  # no counts kept: the bare rate
