"""Time averages with batch-means standard errors (fdmm.time_average)."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from fdmm.time_average import time_average


def test_the_average_is_weighted_by_time_not_by_rows():
    # 2 + sin over ten whole periods, sampled densely where the sine is high (short steps while
    # the flow is fast): the mean of the rows is biased, the time average is not
    u = np.linspace(0.0, 1.0, 20001)
    t = 10.0 * (u - 0.8 * np.sin(2 * np.pi * 10 * u) / (2 * np.pi * 10))  # dt/du small where cos is large
    v = 2.0 + np.cos(2 * np.pi * t)
    avg = time_average(t, v)
    assert abs(avg.mean - 2.0) < 1e-4
    assert abs(float(v.mean()) - 2.0) > 0.1  # what an unweighted mean of the rows gives here
    assert avg.stderr < 1e-3 and avg.samples == t.size


def test_a_window_between_rows_is_integrated_exactly_for_a_linear_signal():
    t = np.cumsum(np.random.default_rng(1).uniform(0.5, 1.5, 400))
    v = 3.0 * t - 1.0
    avg = time_average(t, v, start=t[10] + 0.3, end=t[-5] - 0.2, batches=4)
    assert avg.mean == pytest.approx(3.0 * 0.5 * (avg.start + avg.end) - 1.0, rel=1e-12)


def test_the_standard_error_covers_the_true_mean_of_a_correlated_process():
    # AR(1) with phi = 0.98 (correlation length ~100 rows; the naive error is 10x too small), 200 windows
    rng = np.random.default_rng(7)
    phi, n, runs = 0.98, 20000, 200
    x = lfilter([1.0], [1.0, -phi], rng.standard_normal((runs, n)), axis=1)
    t = np.arange(n, dtype=float)
    z = []
    for row in x:
        a = time_average(t, row)
        z.append(a.mean / a.stderr)
        naive = row.std() / math.sqrt(n)
        assert a.stderr > 4 * naive
    z = np.array(z)
    assert 0.8 < z.std() < 1.35  # a t-distribution with 9 degrees of freedom has 1.13
    assert np.mean(np.abs(z) < 2.26) > 0.9  # its 95 % quantile


def test_batches_shorter_than_the_correlation_time_are_flagged():
    t = np.linspace(0.0, 1.0, 5000)
    slow = np.sin(2 * np.pi * 0.3 * t)  # a third of a period in the window: one long excursion
    assert not time_average(t, slow).reliable
    fast = np.random.default_rng(3).standard_normal(t.size)
    assert time_average(t, fast).reliable


def test_agreement_within_errors():
    t = np.arange(2000, dtype=float)
    rng = np.random.default_rng(5)
    a = time_average(t, 10.0 + rng.standard_normal(t.size))
    b = time_average(t, 10.0 + rng.standard_normal(t.size))
    c = time_average(t, 10.5 + rng.standard_normal(t.size))
    assert a.agrees_with(b) and b.agrees_with(a)
    assert not a.agrees_with(c)  # 0.5 against errors of ~0.02
    assert a.relative_stderr == pytest.approx(a.stderr / a.mean)


@pytest.mark.parametrize("times,values,kwargs,message", [
    ([0, 1, 1, 2], [1, 2, 3, 4], {}, "strictly increasing"),
    ([0, 1, 2], [1, 2], {}, "same length"),
    (np.arange(40.0), np.r_[np.ones(39), np.nan], {}, "finite"),
    (np.arange(40.0), np.ones(40), {"start": -1.0}, r"window \[start, end\]"),
    (np.arange(40.0), np.ones(40), {"start": 20.0, "end": 20.0}, "non-empty"),
    (np.arange(40.0), np.ones(40), {"batches": 1}, "batches"),
    (np.arange(40.0), np.ones(40), {"start": 30.0}, "at least two per batch"),
])
def test_bad_input_is_refused(times, values, kwargs, message):
    with pytest.raises(ValueError, match=message):
        time_average(times, values, **kwargs)
