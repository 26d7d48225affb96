"""Statistics on hand-made data: CIs, the paired bootstrap, McNemar's exact test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from fleetlight.experiments.stats import mcnemar, mcnemar_counts, mean_ci, paired_bootstrap


def test_mean_ci_matches_the_t_interval() -> None:
    x = np.array([2.0, 4.0, 4.0, 5.0, 7.0, 9.0])
    r = mean_ci(x)
    lo, hi = sps.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=sps.sem(x))
    assert r.mean == pytest.approx(x.mean())
    assert (r.low, r.high) == pytest.approx((lo, hi))
    assert r.n == 6


def test_mean_ci_of_constant_data_has_zero_width() -> None:
    r = mean_ci([100.0] * 5)
    assert r.low == r.high == 100.0


def test_mean_ci_of_one_value_has_no_interval() -> None:
    r = mean_ci([3.0])
    assert r.mean == 3.0
    assert math.isnan(r.low)
    assert math.isnan(r.high)


def test_paired_bootstrap_contains_the_true_difference() -> None:
    rng = np.random.default_rng(42)
    base = rng.normal(80.0, 10.0, 200)  # per-trial scores shared by both systems (pairing)
    true_diff = 5.0
    a = base + true_diff + rng.normal(0.0, 2.0, 200)
    b = base + rng.normal(0.0, 2.0, 200)
    r = paired_bootstrap(a, b, resamples=5000, seed=1)
    assert r.low < true_diff < r.high
    assert r.excludes_zero
    # Pairing removes the shared variation: the interval is far narrower than the spread.
    assert r.high - r.low < 2.0


def test_paired_bootstrap_is_reproducible_and_finds_no_difference_in_equal_data() -> None:
    a = np.array([1.0, 0.5, 1.0, 0.0, 1.0])
    r1 = paired_bootstrap(a, a.copy(), seed=3)
    r2 = paired_bootstrap(a, a.copy(), seed=3)
    assert r1 == r2
    assert r1.mean_diff == r1.low == r1.high == 0.0
    assert not r1.excludes_zero


def test_paired_bootstrap_rejects_unequal_lengths() -> None:
    with pytest.raises(ValueError, match="equal lengths"):
        paired_bootstrap([1.0, 2.0], [1.0])


def test_mcnemar_exact_p_on_a_known_table() -> None:
    # 10 pairs only A succeeded, 2 only B: p = 2 * P(X <= 2 | Bin(12, 1/2)) = 158 / 4096.
    r = mcnemar_counts(10, 2, both=30, neither=5)
    assert r.p_value == pytest.approx(158 / 4096)
    assert r.n_pairs == 47


def test_mcnemar_without_discordant_pairs_is_one() -> None:
    assert mcnemar_counts(0, 0, both=8).p_value == 1.0


def test_mcnemar_from_paired_booleans_counts_the_table() -> None:
    a = np.array([True, True, True, False, False, True])
    b = np.array([True, False, False, False, True, True])
    r = mcnemar(a, b)
    assert (r.only_a, r.only_b, r.both, r.neither) == (2, 1, 2, 1)
    assert r.p_value == pytest.approx(1.0)
