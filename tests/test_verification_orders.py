"""Observed convergence orders of the staggered Stokes solver on the analytic benchmarks.

Orders are fitted slopes of log(L1 error) against log(h) over the listed resolutions.
Bounds are the measured orders (docs/stokes.md, "Grid-defined properties") minus a
margin; where the issue's minimum (SolKz velocity 1.8 / pressure 1.5, SolCx 0.9,
SolVI velocity 0.8 / pressure 0.5) is higher than measured-minus-margin it is kept.
"""

import pytest

from fdmm.verification.fd import observed_orders, run_case

# (case, params, sampling, resolutions, {field: minimum order})
ORDERS = [
    # Point sampling: the viscosity step cuts the stencils, first order (measured 0.95-0.97 / 0.94).
    ("solcx", {}, "point", (21, 41, 81), {"vx": 0.9, "vy": 0.9, "p": 0.9}),
    # Smooth viscosity: second order (measured 1.91 / 1.88 / 1.99).
    ("solkz", {}, "point", (21, 41, 81), {"vx": 1.8, "vy": 1.8, "p": 1.9}),
    # Control-volume harmonic mean: the step is resolved at second order (measured 1.96 / 1.95 / 1.99).
    ("solcx", {}, "harmonic", (21, 41, 81), {"vx": 1.85, "vy": 1.85, "p": 1.9}),
    ("solkz", {}, "harmonic", (21, 41, 81), {"vx": 1.85, "vy": 1.85, "p": 1.9}),
    # Staircased circle: velocity second order, pressure spikes at the interface (measured 1.95 / 0.73).
    ("solvi", {"radius": 0.2}, "harmonic", (41, 61, 81, 121, 161), {"vx": 1.7, "vy": 1.7, "p": 0.6}),
]


@pytest.mark.parametrize("case,params,sampling,ns,minimum", ORDERS,
                         ids=[f"{c}-{s}" for c, _, s, _, _ in ORDERS])
def test_observed_order(case, params, sampling, ns, minimum):
    results = [run_case(case, n, sampling=sampling, **params)[0] for n in ns]
    for r in results:
        assert r["residual"] < 1e-10, r["residual"]
    for field, bound in minimum.items():
        errors = [r["errors"][field]["L1"] for r in results]
        order = observed_orders(ns, errors)
        assert order >= bound, f"{case}/{sampling} {field}: order {order:.2f} < {bound}, errors {errors}"


def test_solvi_radius_half_converges():
    ns = (41, 81, 161)
    results = [run_case("solvi", n, radius=0.5)[0] for n in ns]
    assert observed_orders(ns, [r["errors"]["vx"]["L1"] for r in results]) >= 1.5
    assert observed_orders(ns, [r["errors"]["p"]["L1"] for r in results]) >= 0.5
