"""The steady-state stop on noisy diagnostics (fdmm.steady): it fires on a steady mean whose step-to-step
noise exceeds the tolerance, and not during a drift or a transient larger than that noise.

The synthetic series imitate what a marker model's Nu and vrms do (docs/thermal.md: Blankenbach 1a at
33 x 33 nodes, Nu spreading by 1e-2 per step and correlated over ~20 steps, vrms by 6e-3 and over ~60):
AR(1) noise around a constant, a linear drift, a decaying transient, a decaying oscillation.
"""

import math
import re

import numpy as np
import pytest

from fdmm.config import builtin_models, load_model, rayleigh_number
from fdmm.output import read_csv
from fdmm.runner import Runner
from fdmm.steady import STATIONARY_RATIO, SteadyStateDetector, window_change, window_stats
from fdmm.stepping import Model

TOL, W = 2e-3, 200


def ar1(rng, n, sigma, phi):
    """``n`` values of AR(1) noise with standard deviation ``sigma`` and lag-1 correlation ``phi``."""
    e, s = np.empty(n), sigma * math.sqrt(1.0 - phi * phi)
    x = sigma * rng.standard_normal()
    for i in range(n):
        e[i] = x
        x = phi * x + s * rng.standard_normal()
    return e


def noisy(seed, n):
    """Nu and vrms around 4.88 and 42.6: relative noise 1e-2 (lag-1 correlation 0.9) and 5e-3 (0.95)."""
    rng = np.random.default_rng(seed)
    return {"nu_top": 4.88 * (1 + ar1(rng, n, 1e-2, 0.9)), "vrms": 42.6 * (1 + ar1(rng, n, 5e-3, 0.95))}


def mean_error(sigma, phi, window=W):
    """The standard error of a ``window``-step mean of AR(1) noise (large-window limit)."""
    return sigma * math.sqrt((1 + phi) / ((1 - phi) * window))


def first_steady(series, tol=TOL, window=W):
    """The step (1-based) at which the detector first says steady, or None; and the detector."""
    det = SteadyStateDetector(tol, window, quantities=tuple(series))
    n = len(next(iter(series.values())))
    for i in range(n):
        if det.update({q: v[i] for q, v in series.items()} | {"step": i + 1, "time": 0.01 * (i + 1)}):
            return i + 1, det
    return None, det


def plain_first_steady(series, tol=TOL, window=W):
    """The old test, ``max_q change < tol`` held for ``window`` steps (no noise allowance)."""
    held, n = 0, len(next(iter(series.values())))
    for i in range(2 * window, n + 1):
        held = held + 1 if max(window_change(v[i - 2 * window:i], window) for v in series.values()) < tol else 0
        if held >= window:
            return i
    return None


@pytest.mark.parametrize("seed", range(5))
def test_noisy_constant_fires_within_a_bounded_number_of_steps(seed):
    series = noisy(seed, 1600)
    step, det = first_steady(series)
    # earliest possible: 3 w - 1 = 599 (the noise counts from 4 w = 800 on); measured on seeds 0-19: 903-1325
    assert step is not None and 3 * W - 1 <= step <= 1600
    for q, true, sigma, phi in (("nu_top", 4.88, 1e-2, 0.9), ("vrms", 42.6, 5e-3, 0.95)):
        s = det.stats[q]
        assert s.noise > TOL  # the step-to-step spread exceeds the tolerance ...
        assert abs(s.mean / true - 1) < 4 * mean_error(sigma, phi)  # ... the steady value is the mean within its error
        pooled = math.hypot(s.se, s.previous_se) / math.sqrt(2) / true  # 5 degrees of freedom
        assert mean_error(sigma, phi) / 3 < pooled < 3 * mean_error(sigma, phi)
    assert det.stats["nu_top"].correlation > 3  # correlated noise: batch means, not single steps
    # the test without the noise allowance does not hold for w steps on the same series
    assert plain_first_steady(noisy(seed, 1600)) is None


@pytest.mark.parametrize("seed", range(3))
def test_noise_above_the_tolerance_still_fires_on_the_mean(seed):
    rng = np.random.default_rng(100 + seed)
    nu = 4.88 * (1 + 20 * TOL * rng.standard_normal(2400))  # white noise, 4 % per step
    step, det = first_steady({"nu_top": nu})
    assert step is not None and step <= 1600
    s = det.stats["nu_top"]
    assert s.noise == pytest.approx(20 * TOL, rel=0.2) and s.correlation < 4
    # the standard error of a w-step mean of white noise is sigma / sqrt(w)
    pooled = math.hypot(s.se, s.previous_se) / math.sqrt(2) / 4.88
    assert mean_error(20 * TOL, 0.0) / 3 < pooled < 3 * mean_error(20 * TOL, 0.0)
    assert abs(s.mean / 4.88 - 1) < 4 * mean_error(20 * TOL, 0.0)


@pytest.mark.parametrize("rate", [0.03, 0.006])
@pytest.mark.parametrize("seed", range(4))
def test_noisy_linear_drift_does_not_fire(seed, rate):
    # 3 % per window: more than the two windows' noise allowance (~1e-2); 0.6 % per window, three times
    # the tolerance: less than it, but the straight line through four windows' batch means resolves it
    # (without that trend test the stop fired on every seed 0-9, at steps 1083-3804)
    n = np.arange(4000)
    series = {q: v * (1 + rate * n / W) for q, v in noisy(seed, 4000).items()}
    step, det = first_steady(series)
    assert step is None
    assert det.stats["nu_top"].baseline == 4 * W
    # without noise a drift just above the tolerance is refused as before
    smooth = {"nu_top": 4.88 * (1 + 1.5 * TOL * n / W)}
    assert first_steady(smooth)[0] is None


@pytest.mark.parametrize("seed", range(3))
def test_decaying_transient_fires_only_after_it(seed):
    n = np.arange(5000)
    transient = 0.2 * np.exp(-n / 300.0)
    series = {q: v * (1 + transient) for q, v in noisy(seed, 5000).items()}
    step, _ = first_steady(series)
    assert step is not None
    # the noise-free transient changes the window means by more than 2 % (twice the noise allowance,
    # ~1.1e-2) up to step 1020; the stop must then hold for w steps
    clean = [window_change(1 + transient[:i], W) for i in range(2 * W, 5000)]
    big = 2 * W + max(i for i, c in enumerate(clean) if c > 2e-2)
    assert step > big + W
    assert step < 5000


@pytest.mark.parametrize("seed", range(3))
def test_decaying_oscillation_is_not_noise(seed):
    # the overturns at the start of a convection run: a 30 % oscillation (period 120 steps) decaying over
    # 150 steps. Its variance falls by e^(8/3) = 14 per window: not stationary, so it earns no allowance
    # (counted as noise, the stop fires at step 599, amid a 5 % oscillation).
    n = np.arange(4000)
    osc = 0.3 * np.exp(-n / 150.0) * np.sin(2 * np.pi * n / 120.0)
    series = {q: v * (1 + osc) for q, v in noisy(seed, 4000).items()}
    step, _ = first_steady(series)
    # the oscillation falls below the 1 % noise at step 150 ln 30 = 510; held for w steps
    assert step is not None and step > 510 + W


def test_window_statistics():
    rng = np.random.default_rng(7)
    # the standard error of a window mean of AR(1) noise: sigma sqrt((1 + phi) / ((1 - phi) w))
    w, phi, sigma = 2000, 0.9, 0.01
    ses = [window_stats(1 + ar1(rng, 2 * w, sigma, phi), w).se for _ in range(20)]
    expected = mean_error(sigma, phi, w)
    assert math.sqrt(np.mean(np.square(ses))) == pytest.approx(expected, rel=0.25)
    # a quadratic trend is not noise; a constant has none
    x = np.linspace(0.0, 1.0, 400)
    s = window_stats(3.0 + x + 0.5 * x * x, 200)
    assert s.noise < 1e-12 and s.allowance < 1e-12 and s.change > 0.1
    s = window_stats([2.5] * 400, 200)
    assert (s.change, s.noise, s.se, s.allowance) == (0.0, 0.0, 0.0, 0.0)
    # noise that drops tenfold between the windows is not stationary: no allowance
    step_down = 1 + np.concatenate([0.1 * rng.standard_normal(200), 0.01 * rng.standard_normal(200)])
    s = window_stats(step_down, 200)
    assert s.variance_ratio > STATIONARY_RATIO and s.allowance == 0.0 and s.se > 0
    # windows shorter than 8 steps: the plain change
    s = window_stats([1.0, 2.0, 1.0, 1.1, 0.9, 1.0], 3)
    assert s.allowance == 0.0 and s.change == pytest.approx(window_change([1.0, 2.0, 1.0, 1.1, 0.9, 1.0], 3))
    assert window_stats([1.0] * 5, 3) is None and window_stats([1.0, math.nan] * 3, 3) is None


def test_report_gives_means_errors_change_and_noise():
    step, det = first_steady(noisy(0, 1600))
    text = det.report()
    assert text.startswith(f"windows of {W} steps (steps {step - 2 * W + 1}-{step}, t ")
    s = det.stats["nu_top"]
    m = re.search(r"nu_top (\S+) \+- (\S+) \(previous (\S+) \+- (\S+)\), change (\S+) < (\S+) \+ (\S+), "
                  r"trend (\S+) < (\S+) \+ (\S+) per window over (\d+) steps, "
                  r"noise (\S+) per step \(~(\d+) steps correlated\)", text)
    assert m, text
    vals = [float(g) for g in m.groups()]
    np.testing.assert_allclose(vals, [s.mean, s.se, s.previous, s.previous_se, s.signed_change, TOL, s.allowance,
                                      s.trend, TOL, s.trend_allowance, s.baseline, s.noise, round(s.correlation)],
                               rtol=0.05)
    assert 2 * W <= s.baseline <= 4 * W
    assert "vrms" in text
    assert SteadyStateDetector(TOL, W).report() == f"fewer than 2 x {W} steps seen: not tested"


# ------------------------------------------------------------------ built-in models and a real run
@pytest.mark.parametrize("name, ra", [("blankenbach-1b", 1e5), ("blankenbach-1c", 1e6)])
def test_blankenbach_1b_1c_are_1a_at_higher_rayleigh_numbers(name, ra):
    assert name in builtin_models()
    a, b = load_model("blankenbach-1a"), load_model(name)
    assert rayleigh_number(b) == pytest.approx(ra, rel=1e-14) and b.physics.rayleigh == ra
    same = ("materials", "boundary", "initial_temperature", "interpolator", "units")
    assert all(a.to_dict()[k] == b.to_dict()[k] for k in same)
    assert b.time.steady_tolerance is not None and b.time.steady_window >= 200
    model = Model(load_model(name, overrides=["domain.nx=13", "domain.ny=13", "markers.per_cell=9"]))
    for _ in range(2):
        row = model.advance().row
    assert np.isfinite(model.markers.fields["T"]).all() and row["vrms"] > 0 and math.isfinite(row["nu_top"])


def test_real_run_stops_with_the_noise_in_its_message(tmp_path):
    # blankenbach-1a at 17 x 17 nodes, 9 markers per cell: the overturn ends by t ~ 0.2 (~500 steps); Nu then
    # spreads by 2e-2 per step, a hundred times the tolerance of 2e-4; w = 100 still stops it (~600 steps, 8 s).
    cfg = load_model("blankenbach-1a", overrides=[
        "domain.nx=17", "domain.ny=17", "markers.per_cell=9", "time.end_time=1.0", "time.steady_tolerance=2e-4",
        "time.steady_window=100", "output.png=false", "output.paraview=false", "output.every=1000"])
    summary = Runner(Model(cfg), tmp_path).run(quiet=True)
    assert summary.steady and summary.time < 1.0
    assert re.search(r"steady state reached .*nu_top \S+ \+- \S+ \(previous .*noise \S+ per step", summary.reason)
    rows = read_csv(tmp_path / "diagnostics.csv")
    nu = np.array([float(r["nu_top"]) for r in rows[-100:]])
    assert nu.mean() == pytest.approx(4.884409, rel=0.05)


def test_a_case_restarted_from_another_ones_steady_state_is_not_steady_at_once(tmp_path):
    # the cookbook (docs/thermal.md): blankenbach-1a's steady state starts case 1b (Ra = 1e5). The detector is
    # primed with 1a's rows, steady at the restart; 1b's first rows jump (vrms x ~5) and it waits for them.
    small = ["domain.nx=13", "domain.ny=13", "markers.per_cell=9", "output.png=false", "output.paraview=false",
             "time.steady_tolerance=0.05", "time.steady_window=8", "time.end_time=1.0"]
    first = Runner(Model(load_model("blankenbach-1a", overrides=small)), tmp_path / "1a").run(quiet=True)
    assert first.steady
    runner = Runner.from_checkpoint(first.last_checkpoint, tmp_path / "1b", ["physics.rayleigh=1e5"])
    assert runner.steady.steady and runner.model.config.physics.gravity == (0.0, -1e9)
    summary = runner.run(steps=8, quiet=True)
    assert not summary.steady and summary.steps == first.steps + 8
    rows = read_csv(tmp_path / "1b" / "diagnostics.csv")
    assert len(rows) == first.steps + 8 and float(rows[-1]["vrms"]) > 2 * float(rows[first.steps - 1]["vrms"])


@pytest.mark.parametrize("n, window, steady", [(1200, 50, True), (600, 50, False), (1500, 200, True),
                                               (1000, 200, False), (120, 200, False)])
def test_prime_gives_the_verdict_of_feeding_every_row(n, window, steady):
    """A restart primes the detector with its earlier rows: same steady flag, statistics and change as
    testing each row, at every later step too (a noisy constant whose test passes and fails in turn)."""
    rows = [dict(zip(("nu_top", "vrms"), v)) for v in zip(*noisy(3, 3000).values())]
    full, primed = SteadyStateDetector(TOL, window), SteadyStateDetector(TOL, window)
    for r in rows[:n]:
        full.update(r)
    assert full.steady is steady  # the case the parameters name
    assert primed.prime(rows[:n]) is steady
    assert primed.change == full.change and primed.stats == full.stats
    assert primed.held == min(full.held, window)
    for r in rows[n:]:
        assert primed.update(r) is full.update(r)
        assert primed.change == full.change


def test_prime_tests_only_the_last_window(monkeypatch):
    """Priming N rows makes one test per row of the last window, not N (it was quadratic in N)."""
    import fdmm.steady as steady
    calls = []
    real = steady.window_stats
    monkeypatch.setattr(steady, "window_stats", lambda h, w: calls.append(1) or real(h, w))
    rows = [dict(zip(("nu_top", "vrms"), v)) for v in zip(*noisy(4, 5000).values())]
    det = SteadyStateDetector(TOL, 100)
    det.prime(rows)
    assert len(calls) == 2 * 100  # two quantities on each of the last 100 rows
    assert det.stats and set(det.stats) == {"nu_top", "vrms"}
