"""Welch's one-tailed t-test, implemented from the formulas, equals scipy's."""

import numpy as np
import pytest
from scipy import stats as sps

from reach.stats import welch_one_tailed

CASES = [
    (np.array([14.1, 14.9, 13.8, 15.2, 14.4]), np.array([15.0, 16.1, 15.4, 14.9, 16.0])),
    (np.random.default_rng(0).normal(14.5, 4.9, 40), np.random.default_rng(1).normal(15.1, 4.4, 55)),
    (np.random.default_rng(2).normal(10.0, 0.5, 7), np.random.default_rng(3).normal(9.0, 6.0, 300)),  # a worse
    (np.array([1.0, 2.0]), np.array([1.5, 2.5, 3.5])),  # smallest sizes
    (np.random.default_rng(4).normal(3.0, 1.0, 13), np.random.default_rng(4).normal(3.0, 1.0, 13) + 1e-3),
]


@pytest.mark.parametrize("a,b", CASES)
def test_matches_scipy(a, b):
    t, p = welch_one_tailed(a, b)
    ref = sps.ttest_ind(a, b, equal_var=False, alternative="less")
    assert t == pytest.approx(ref.statistic, abs=1e-10, rel=1e-10)
    assert p == pytest.approx(ref.pvalue, abs=1e-10)


def test_nans_dropped():
    a, b = CASES[1]
    a_nan = np.concatenate([a, [np.nan, np.inf]])
    b_nan = np.concatenate([[np.nan], b])
    assert welch_one_tailed(a_nan, b_nan) == pytest.approx(welch_one_tailed(a, b), abs=1e-12)


def test_direction():
    a, b = CASES[0]
    _, p_less = welch_one_tailed(a, b)
    _, p_more = welch_one_tailed(b, a)
    assert p_less < 0.05 and p_less + p_more == pytest.approx(1.0)


@pytest.mark.parametrize("a,b", [([1.0], [1.0, 2.0]), ([1.0, np.nan, np.nan], [1.0, 2.0]), ([1.0, 2.0], [])])
def test_too_few_samples(a, b):
    with pytest.raises(ValueError, match="at least 2 finite samples"):
        welch_one_tailed(a, b)


def test_not_1d():
    with pytest.raises(ValueError, match="1-D"):
        welch_one_tailed(np.ones((2, 2)), [1.0, 2.0])


def test_constant_samples():
    assert welch_one_tailed([1.0, 1.0], [2.0, 2.0, 2.0]) == (-np.inf, 0.0)
    t, p = welch_one_tailed([1.0, 1.0], [1.0, 1.0])
    assert np.isnan(t) and np.isnan(p)
