"""Time averages of a fluctuating diagnostic, with batch-means standard errors.

A run without a steady state (convection at the paper's Rayleigh numbers: plumes and drips,
Nu and vrms fluctuating by tens of per cent) is compared through the time average of a
quantity over a stated window and the standard error of that average. Two details matter:

* **Weighting by time.** The steps are of unequal length (the Courant step and the limit on
  the temperature change per step shorten them while the flow is fast), so the mean of the
  rows is biased towards the fast phases. The average here is the integral of the
  piecewise-linear interpolant through the rows ``(time, value)`` over ``[start, end]``
  divided by ``end - start``.
* **Correlation.** Successive values are correlated over an overturn or longer, so the
  spread of the rows divided by the square root of their number underestimates the error
  by the square root of the correlation length in steps. The window is cut into ``batches``
  equal spans of time; the batch means are nearly independent when each span is longer
  than the correlation time, and the standard error is their standard deviation over
  ``sqrt(batches)``. The lag-1 autocorrelation of the batch means tells whether they are:
  above ``2 / sqrt(batches)`` (what independent means exceed in about 2.5 % of windows) the
  spans are too short and the error is a lower bound (:attr:`TimeAverage.reliable`).

Two averages agree within their errors when their difference is at most ``z`` (2) combined
standard errors (:meth:`TimeAverage.agrees_with`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Batches of a window by default: enough for a standard error with nine degrees of freedom,
#: few enough that each spans several correlation times of a window of a few overturns.
BATCHES = 10


@dataclass(frozen=True)
class TimeAverage:
    """The time average of one quantity over ``[start, end]`` (:func:`time_average`).

    Attributes
    ----------
    mean : float
        The time-weighted average.
    stderr : float
        Its batch-means standard error.
    start, end : float
        The window (model time).
    batches : int
        Equal spans of time the window was cut into.
    samples : int
        Rows inside the window.
    batch_correlation : float
        Lag-1 autocorrelation of the batch means (``nan`` when they are all equal).
    """

    mean: float
    stderr: float
    start: float
    end: float
    batches: int
    samples: int
    batch_correlation: float

    @property
    def reliable(self) -> bool:
        """Whether the batch means look independent (lag-1 autocorrelation at most ``2 / sqrt(batches)``)."""
        return not self.batch_correlation > 2.0 / math.sqrt(self.batches)

    @property
    def relative_stderr(self) -> float:
        """``stderr / |mean|`` (``inf`` for a zero mean)."""
        return self.stderr / abs(self.mean) if self.mean != 0 else math.inf

    def agrees_with(self, other: "TimeAverage", z: float = 2.0) -> bool:
        """Whether ``|mean - other.mean| <= z sqrt(stderr^2 + other.stderr^2)``."""
        return abs(self.mean - other.mean) <= z * math.hypot(self.stderr, other.stderr)


def _integral(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The integral from ``times[0]`` to each of ``at`` of the piecewise-linear interpolant."""
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(times) * (values[1:] + values[:-1]))])
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    v_at = np.interp(at, times, values)
    return cumulative[k] + 0.5 * (at - times[k]) * (values[k] + v_at)


def time_average(times, values, start: float | None = None, end: float | None = None,
                 batches: int = BATCHES) -> TimeAverage:
    """The time-weighted average of ``values`` over ``[start, end]`` with its batch-means standard error.

    Parameters
    ----------
    times : array_like
        The rows' model times, strictly increasing (e.g. ``diagnostics.csv``'s ``time``).
    values : array_like
        The quantity at those times (e.g. ``nu_top``), finite.
    start, end : float, optional
        The window; default the first and the last time. Inside ``[times[0], times[-1]]``.
    batches : int
        Equal spans of time for the standard error (>= 2).

    Returns
    -------
    TimeAverage

    Raises
    ------
    ValueError
        Times not strictly increasing, values not finite, arrays of different lengths, a
        window outside the times or empty, fewer than 2 batches, or fewer than two rows per
        batch inside the window.
    """
    t = np.asarray(times, dtype=float).ravel()
    v = np.asarray(values, dtype=float).ravel()
    if t.shape != v.shape:
        raise ValueError(f"times and values must have the same length, got {t.size} and {v.size}")
    if t.size < 2 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
        raise ValueError("times must be at least two finite, strictly increasing values")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"values must be finite ({int(np.sum(~np.isfinite(v)))} are not)")
    if isinstance(batches, bool) or int(batches) != batches or batches < 2:
        raise ValueError(f"batches must be a whole number >= 2, got {batches!r}")
    batches = int(batches)
    lo = float(t[0]) if start is None else float(start)
    hi = float(t[-1]) if end is None else float(end)
    if not (t[0] <= lo < hi <= t[-1]):
        raise ValueError(f"the window [start, end] = [{lo:g}, {hi:g}] must be a non-empty part of the times "
                         f"[{t[0]:g}, {t[-1]:g}]")
    inside = int(np.sum((t >= lo) & (t <= hi)))
    if inside < 2 * batches:
        raise ValueError(f"the window [{lo:g}, {hi:g}] holds {inside} rows: at least two per batch "
                         f"({2 * batches}) are needed")
    edges = np.linspace(lo, hi, batches + 1)
    means = np.diff(_integral(t, v, edges)) / np.diff(edges)
    mean = float(means.mean())  # equal spans: the mean of the batch means is the window's average
    d = means - mean
    ss = float(d @ d)
    stderr = math.sqrt(ss / (batches - 1) / batches)
    corr = float(d[:-1] @ d[1:]) / ss if ss > 0 else math.nan
    return TimeAverage(mean, stderr, lo, hi, batches, inside, corr)
