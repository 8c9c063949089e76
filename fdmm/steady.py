"""Steady-state detection on the per-step diagnostics (the ``[time] steady_tolerance`` stop).

A run is taken to be steady when every monitored quantity ``q`` (by default the
Nusselt numbers at the top and the bottom and the rms velocity) has the same mean
over the last ``w = window`` steps as over the ``w`` steps before them, to the
relative ``tolerance``, or to the tolerance plus what the noise of ``q`` lets two
such means differ by, provided a longer baseline shows no trend either:

.. math::

    c_q = \\frac{|\\bar q_2 - \\bar q_1|}{|\\bar q_2|} < \\text{tol}
    \\quad\\text{or}\\quad
    \\Big(c_q < \\text{tol} + z \\frac{\\sqrt{s_1^2 + s_2^2}}{|\\bar q_2|}
    \\ \\text{and}\\ |\\tau_q| < \\text{tol} + z\\, \\sigma_\\tau\\Big),
    \\qquad z = 2.

``q_1``, ``q_2`` are the previous and the last window, ``s_1``, ``s_2`` the standard
errors of their means, ``tau_q`` the relative change per window of the straight line
through the batch means of the last four windows and ``sigma_tau`` its standard
error. This must hold for every quantity for ``w`` consecutive steps (a window
cannot pass an oscillation at the moment its means cross), after at least
``3 w - 1`` steps; the noise term counts from ``4 w`` steps on.

The noise is measured on the values themselves: a quadratic in the step number
fitted to the ``2 w`` values of the two windows is removed (a transient or a drift
is not noise), each window is cut into four quarters, and ``s_k^2`` is the sum of
its squared quarter means of the residuals over ``4 (4 - 3/2)`` (batch means: a
quarter is long enough to carry the correlation of marker noise from step to step,
which the spread of single steps would miss). ``sigma_tau`` follows from the same
batch-mean variance, ``4 (s_1^2 + s_2^2) / 2``, over the spread of the sixteen
batch centres: the noise now, not the scatter about the line (which the end of a
transient early in the baseline would inflate). The noise term counts only when the
noise is stationary, the residual variances of the two windows agreeing within a
factor of :data:`STATIONARY_RATIO` (the decaying overturns at the start of a
convection run are large but not noise), and once ``4 w`` steps have been seen;
windows shorter than :data:`NOISE_MIN_WINDOW` steps get the plain ``c_q < tol``.

So the stop does not fire while ``q`` changes by more than the tolerance plus two
standard errors from one window to the next, nor while a straight line through four
windows rises or falls by more than the tolerance plus two of its errors per window,
and it does fire on a steady mean whose step-to-step spread exceeds the tolerance.
Measured on Blankenbach case 1a at 33 x 33 nodes (docs/thermal.md): Nu spreads by
9e-3 per step, correlated over some 20 steps, so a 200-step mean carries 2e-3 to
3e-3 of noise; ``c_q < 2e-3`` alone never held for 200 steps to t = 1, the test
above fires at t = 0.30.

Quantities absent from a row (no Nusselt number without fixed top and bottom
temperatures) are not monitored. The criterion is per step, not per unit time:
choose the window to span a few overturns; ``nu_top ~ nu_bottom`` (the energy
balance) is the second check of a steady state. :meth:`SteadyStateDetector.report`
gives the window means, their standard errors, the change, the trend and the noise.

Nothing here reads files or prints; the runner (:mod:`fdmm.runner`) feeds rows in.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

#: Default monitored diagnostics (columns of ``diagnostics.csv``).
DEFAULT_QUANTITIES: tuple[str, ...] = ("nu_top", "nu_bottom", "vrms")
#: Standard errors of the difference of the window means allowed on top of the tolerance.
Z_SCORE = 2.0
#: Largest ratio of the two windows' residual variances for the noise to count (stationary noise).
STATIONARY_RATIO = 4.0
#: Shortest window whose noise is measured (four quarters of at least two steps).
NOISE_MIN_WINDOW = 8
#: Batches per window for the standard error of a window mean.
BATCHES = 4
#: Windows of the trend fit that confirms a change passed within the noise.
BASELINE_WINDOWS = 4


def window_change(values: Iterable[float], window: int) -> float:
    """``|mean(last w) - mean(previous w)| / |mean(last w)|`` of a sequence.

    Parameters
    ----------
    values : iterable of float
        At least ``2 * window`` values; only the last ``2 * window`` are used.
    window : int
        ``w`` (>= 1).

    Returns
    -------
    float
        ``inf`` for too few or non-finite values, or a zero last mean with a non-zero change.
    """
    v = [float(x) for x in values][-2 * window:]
    if window < 1 or len(v) < 2 * window or not all(math.isfinite(x) for x in v):
        return math.inf
    new = math.fsum(v[window:]) / window
    old = math.fsum(v[:window]) / window
    if new == 0.0:
        return 0.0 if old == 0.0 else math.inf
    return abs(new - old) / abs(new)


@dataclass(frozen=True)
class WindowStats:
    """One quantity over the last two windows (:func:`window_stats`).

    Attributes
    ----------
    mean, previous : float
        Means of the last and of the previous window.
    se, previous_se : float
        Standard errors of those means (0 where the noise is not measured).
    change : float
        ``|mean - previous| / |mean|``.
    noise : float
        Relative step-to-step spread: rms of the residuals about the quadratic trend over ``|mean|``.
    variance_ratio : float
        Larger over smaller residual variance of the two windows (1 for equal noise).
    allowance : float
        ``Z_SCORE * sqrt(se^2 + previous_se^2) / |mean|`` when the noise is stationary and the whole
        baseline (``BASELINE_WINDOWS * w`` steps) has been seen, else 0.
    correlation : float
        Steps per independent value, ``w se^2 / (residual variance)`` (1 for white noise; nan without noise).
    trend, trend_se : float
        Relative change per window of the straight line through the batch means of the last
        ``baseline`` steps, and its standard error (0 and inf where the noise is not measured).
    baseline : int
        Steps of the trend fit (``2 w`` to ``BASELINE_WINDOWS * w``).
    """

    mean: float
    previous: float
    se: float
    previous_se: float
    change: float
    noise: float
    variance_ratio: float
    allowance: float
    correlation: float
    trend: float = 0.0
    trend_se: float = math.inf
    baseline: int = 0

    @property
    def signed_change(self) -> float:
        """``(mean - previous) / |mean|``: the trend over one window, with its sign."""
        return math.copysign(self.change, self.mean - self.previous)

    @property
    def trend_allowance(self) -> float:
        """``Z_SCORE * trend_se``: what the noise lets the trend per window be."""
        return Z_SCORE * self.trend_se

    def passes(self, tolerance: float) -> bool:
        """``change < tolerance``, or within the noise: ``change < tolerance + allowance`` and
        ``|trend| < tolerance + trend_allowance``."""
        if self.change < tolerance:
            return True
        return self.change < tolerance + self.allowance and abs(self.trend) < tolerance + self.trend_allowance


def _relative(x: float, scale: float) -> float:
    """``x / |scale|``: 0 for ``x = 0``, ``inf`` for a zero scale otherwise."""
    if x == 0.0:
        return 0.0
    return x / abs(scale) if scale != 0.0 else math.inf


@functools.lru_cache(maxsize=8)
def _quadratic(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The basis ``1, x, x^2`` of ``n`` steps (``x`` in [-1, 1]) and its least-squares pseudo-inverse."""
    x = np.linspace(-1.0, 1.0, n)
    basis = np.stack([np.ones(n), x, x * x], axis=1)
    return basis, np.linalg.pinv(basis)


def _residuals(v: np.ndarray) -> np.ndarray:
    """``v`` less its least-squares quadratic in the step number."""
    basis, pinv = _quadratic(len(v))
    d = v - v.mean()
    return d - basis @ (pinv @ d)


@functools.lru_cache(maxsize=16)
def _batches(window: int, windows: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Start indices and sizes of the :data:`BATCHES` batches of each of ``windows`` consecutive windows."""
    edges = (np.arange(BATCHES) * window) // BATCHES
    sizes = np.diff(np.append(edges, window))
    return np.concatenate([edges + k * window for k in range(windows)]), np.tile(sizes, windows)


def _trend(v: np.ndarray, window: int) -> tuple[float, float, int]:
    """Slope per window of the line through the batch means of the last whole windows of ``v``.

    Returns ``(slope, sum of the squared batch centres about their mean, in windows^2, steps used)``:
    with batch means of variance ``s_B^2`` the slope's standard error is ``s_B / sqrt(sxx)``.
    """
    k = min(len(v) // window, BASELINE_WINDOWS)
    v = v[len(v) - k * window:]
    starts, sizes = _batches(window, k)
    means = np.add.reduceat(v, starts) / sizes
    x = (starts + 0.5 * (sizes - 1)) / window  # batch centres, in windows
    x = x - x.mean()
    sxx = float(x @ x)
    return float(x @ (means - means.mean())) / sxx, sxx, k * window


def window_stats(values: Iterable[float], window: int) -> WindowStats | None:
    """The steady-state statistics of a quantity's last values (module docstring).

    Parameters
    ----------
    values : iterable of float
        At least ``2 * window`` values: the last ``2 * window`` are the two windows, the last
        ``BASELINE_WINDOWS * window`` (or as many whole windows as there are) the trend's baseline.
    window : int
        ``w`` (>= 1). Windows shorter than :data:`NOISE_MIN_WINDOW` get no noise estimate.

    Returns
    -------
    WindowStats or None
        ``None`` for too few or non-finite values.
    """
    everything = np.asarray(list(values), dtype=float)[-BASELINE_WINDOWS * window:] if window >= 1 else np.empty(0)
    v = everything[len(everything) - 2 * window:]
    if window < 1 or len(v) < 2 * window or not np.isfinite(everything).all():
        return None
    old, new = float(v[:window].sum()) / window, float(v[window:].sum()) / window
    change = (0.0 if old == 0.0 else math.inf) if new == 0.0 else abs(new - old) / abs(new)
    if window < NOISE_MIN_WINDOW:
        return WindowStats(new, old, 0.0, 0.0, change, 0.0, 1.0, 0.0, math.nan)
    r = _residuals(v)
    dof = BATCHES - 1.5  # the quadratic removes three of the eight batch means' degrees of freedom
    starts, sizes = _batches(window, 2)
    batch = (np.add.reduceat(r, starts) / sizes) ** 2
    se = [math.sqrt(float(batch[k * BATCHES:(k + 1) * BATCHES].sum()) / (BATCHES * dof)) for k in (0, 1)]
    var = [float(r[:window] @ r[:window]) / window, float(r[window:] @ r[window:]) / window]
    lo, hi = min(var), max(var)
    ratio = hi / lo if lo > 0 else (1.0 if hi == 0 else math.inf)
    mean_var, pooled = 0.5 * (var[0] + var[1]), 0.5 * (se[0] ** 2 + se[1] ** 2)
    corr = window * pooled / mean_var if mean_var > 0 else math.nan
    # the trend's error from the batch-mean variance of the last two windows (BATCHES se^2): the noise
    # now, not the scatter about the line, which a transient early in the baseline would inflate
    slope, sxx, baseline = _trend(everything, window)
    trend, trend_se = _relative(slope, new), _relative(math.sqrt(BATCHES * pooled / sxx), new)
    # noise is allowed for once it is stationary and the whole baseline has been seen
    counted = ratio <= STATIONARY_RATIO and baseline == BASELINE_WINDOWS * window
    allowance = Z_SCORE * _relative(math.sqrt(2 * pooled), new) if counted else 0.0
    return WindowStats(new, old, se[1], se[0], change, _relative(math.sqrt(mean_var), new), ratio, allowance, corr,
                       trend, trend_se, baseline)


@dataclass
class SteadyStateDetector:
    """Feeds on diagnostics rows; says when the monitored quantities stopped changing.

    Parameters
    ----------
    tolerance : float
        Largest relative change (> 0) of the window means, beyond their noise, that counts as steady.
    window : int
        Steps per window (>= 1): the means of the last ``window`` steps and of the
        ``window`` before them are compared.
    quantities : tuple of str
        Row keys to monitor; absent or ``None`` values are skipped.

    Attributes
    ----------
    change : float
        The largest relative change of the window means after the last :meth:`update`
        (``inf`` until ``2 * window`` steps have been seen).
    steady : bool
        Whether the last :meth:`update` found the run steady.
    held : int
        Consecutive updates on which every quantity passed (steady once it reaches ``window``).
    stats : dict
        :class:`WindowStats` of each monitored quantity after the last :meth:`update`.
    means : dict
        Mean of each monitored quantity over the last ``window`` steps (the steady values).

    Examples
    --------
    >>> det = SteadyStateDetector(1e-3, window=2)
    >>> [det.update({"vrms": v}) for v in (1.0, 1.5, 1.6, 1.6, 1.6, 1.6, 1.6)]
    [False, False, False, False, False, False, True]
    """

    tolerance: float
    window: int = 10
    quantities: tuple[str, ...] = DEFAULT_QUANTITIES
    change: float = field(default=math.inf, init=False)
    steady: bool = field(default=False, init=False)
    held: int = field(default=0, init=False)
    stats: dict = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        tol = float(self.tolerance)
        if not (math.isfinite(tol) and tol > 0):
            raise ValueError(f"steady-state tolerance must be a positive number, got {self.tolerance!r}")
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 1:
            raise ValueError(f"steady-state window must be an integer >= 1, got {self.window!r}")
        self.tolerance = tol
        self.quantities = tuple(self.quantities)
        if not self.quantities:
            raise ValueError("steady-state detection needs at least one quantity to monitor")
        self._history: dict[str, deque] = {q: deque(maxlen=BASELINE_WINDOWS * self.window)
                                           for q in self.quantities}
        self._times: deque = deque(maxlen=2 * self.window)  # (step, time) of the rows, for the report

    @classmethod
    def from_config(cls, time_config) -> "SteadyStateDetector | None":
        """The detector of a model's ``[time]`` section, or ``None`` when ``steady_tolerance`` is unset."""
        if time_config.steady_tolerance is None:
            return None
        return cls(time_config.steady_tolerance, time_config.steady_window)

    def update(self, row: Mapping[str, object]) -> bool:
        """Add one step's diagnostics and return whether the run is now steady.

        Parameters
        ----------
        row : mapping
            One diagnostics row (``Model.advance(...).row``); numbers or numeric strings.

        Returns
        -------
        bool
        """
        self._record(row)
        seen = {q: h for q, h in self._history.items() if len(h) > 0}
        # Before two windows exist window_stats gives None: skip it rather than copy the history.
        ready = all(len(h) >= 2 * self.window for h in seen.values())
        stats = {q: window_stats(h, self.window) for q, h in seen.items()} if ready else {}
        if not stats or any(s is None for s in stats.values()):
            self.stats, self.change, passed = {}, math.inf, False
        else:
            self.stats = stats
            self.change = max(s.change for s in stats.values())
            passed = all(s.passes(self.tolerance) for s in stats.values())
        self.held = self.held + 1 if passed else 0
        self.steady = self.held >= self.window
        return self.steady

    @property
    def means(self) -> dict[str, float]:
        """Mean of each monitored quantity over the last ``window`` steps (those seen so far)."""
        return {q: math.fsum(list(h)[-self.window:]) / len(list(h)[-self.window:])
                for q, h in self._history.items() if len(h) > 0}

    @property
    def noise(self) -> float:
        """The largest relative step-to-step spread of the monitored quantities (nan before two windows)."""
        return max((s.noise for s in self.stats.values()), default=math.nan)

    def _record(self, row: Mapping[str, object]) -> None:
        """Add one row's values to the history, without testing them."""
        for q in self.quantities:
            v = row.get(q)
            if v is None or v == "":
                continue
            self._history[q].append(float(v))
        self._times.append((row.get("step"), row.get("time")))

    def prime(self, rows: Iterable[Mapping[str, object]]) -> bool:
        """Feed earlier rows (a restarted run) and return :attr:`steady`.

        Only the last ``window`` rows are tested, as :meth:`update` would test them; the
        earlier rows only fill the history. The verdict, then and at every later step,
        depends on nothing else (it needs the last ``window`` tests to have passed), so
        :attr:`steady`, :attr:`stats` and :attr:`change` are those of feeding every row to
        :meth:`update`, and :attr:`held` counts from the first tested row. Testing every
        row cost ``O(rows x window)``: minutes for a run of 50,000 steps restarted with a
        window of thousands of steps.
        """
        rows = list(rows)
        cut = max(len(rows) - self.window, 0)
        for r in rows[:cut]:
            self._record(r)
        for r in rows[cut:]:
            self.update(r)
        return self.steady

    def report(self) -> str:
        """The test in words: per quantity the window means +- standard errors, the change, the trend, the noise.

        Returns
        -------
        str
            E.g. ``"windows of 200 steps (steps 736-1135, t 0.179541-0.26983): nu_top 4.87345 +- 0.014
            (previous 4.87298 +- 0.0091), change +9.8e-05 < 2.0e-03 + 6.9e-03, trend ... per window over
            800 steps, noise 9.0e-03 per step (~15 steps correlated); ..."``
        """
        if not self.stats:
            return f"fewer than 2 x {self.window} steps seen: not tested"
        return f"{self._span()}: " + "; ".join(self._describe(q, s) for q, s in self.stats.items())

    def _describe(self, q: str, s: WindowStats) -> str:
        """One quantity's part of :meth:`report`."""
        tol = self.tolerance
        out = (f"{q} {s.mean:.6g} +- {s.se:.2g} (previous {s.previous:.6g} +- {s.previous_se:.2g}), "
               f"change {s.signed_change:+.1e} {'<' if s.change < tol + s.allowance else '>='} {tol:.1e} + "
               f"{s.allowance:.1e}")
        if math.isfinite(s.trend_se):
            ok = abs(s.trend) < tol + s.trend_allowance
            out += (f", trend {s.trend:+.1e} {'<' if ok else '>='} {tol:.1e} + {s.trend_allowance:.1e} per window "
                    f"over {s.baseline} steps")
        out += f", noise {s.noise:.1e} per step"
        if math.isfinite(s.correlation):
            out += f" (~{s.correlation:.0f} steps correlated)"
        if s.noise > 0 and s.variance_ratio > STATIONARY_RATIO:
            out += f", not stationary (variance ratio {s.variance_ratio:.1f}): not allowed for"
        elif s.noise > 0 and s.baseline < BASELINE_WINDOWS * self.window:
            out += f", allowed for from {BASELINE_WINDOWS} x {self.window} steps on"
        return out

    def _span(self) -> str:
        """``windows of w steps (steps a-b, t c-d)`` from the rows' ``step`` and ``time`` where they had them."""
        out = f"windows of {self.window} steps"
        first, last = self._times[0], self._times[-1]
        try:
            out += f" (steps {int(first[0])}-{int(last[0])}, t {float(first[1]):.6g}-{float(last[1]):.6g})"
        except (TypeError, ValueError):
            pass
        return out


__all__ = ["DEFAULT_QUANTITIES", "NOISE_MIN_WINDOW", "STATIONARY_RATIO", "SteadyStateDetector", "WindowStats",
           "Z_SCORE", "window_change", "window_stats"]
