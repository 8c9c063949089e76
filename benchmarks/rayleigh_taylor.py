"""van Keken et al. (1997) isoviscous Rayleigh-Taylor instability: the first vrms peak against resolution.

The built-in model ``van-keken-1997`` (a light layer of density 0 below a dense one, equal
viscosities, no-slip top and bottom; time in the benchmark's units) at each resolution, scheme
and marker count asked for. The run goes until vrms has fallen 5 %
below its largest value so far (past the first peak); the peak's time and value come from the
parabola through the largest sample and its two neighbours.

vrms in ``diagnostics.csv`` is the flow of the step, solved for the state at the step's start,
so it belongs to ``time - dt`` (the row's ``time`` is the end of the step): pairing it with
``time`` would put the peak one step late (0.38 % of t = 213 at 65 nodes, ``courant = 0.5``).

Reference: van Keken et al. (1997), the values the issue quotes: vrms = 3.089e-3 at t = 208.99.
The codes of that paper give 3.0916e-3 to 3.1022e-3 at t = 207.05 to 211.1 at their finest grids
(and 3.092e-3 at 208.4-208.5 for the spline code), so a comparison finer than about 0.3 % in
value and 1 % in time compares with one code's discretisation error as much as with the flow.

Run: ``python benchmarks/rayleigh_taylor.py [--nodes 65 129] [--schemes mic ...] [--per-cell 16]``
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from fdmm.config import load_model
from fdmm.stepping import Model

#: The first vrms peak the issue quotes (van Keken et al. 1997): value and time.
REFERENCE = (3.089e-3, 208.99)
#: Targets: relative error of value and time at these nodes.
TARGETS = {65: 0.01, 129: 0.002}

def peak(times: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """Time and value of the maximum of the parabola through the largest sample and its neighbours."""
    k = int(np.argmax(values))
    if k == 0 or k == len(values) - 1:
        return float(times[k]), float(values[k])
    t, v = times[k - 1:k + 2], values[k - 1:k + 2]
    a, b, c = np.polyfit(t - t[1], v, 2)
    if a >= 0:
        return float(t[1]), float(v[1])
    s = -b / (2 * a)
    return float(t[1] + s), float(c - b * b / (4 * a))


def run(nodes: int, scheme: str, per_cell: int, courant: float, max_dt: float, layout: str) -> dict:
    """One run past the first peak; its peak, steps and wall time."""
    name, _, spec = scheme.partition(":")
    overrides = [f"domain.nx={nodes}", f"domain.ny={nodes}", f"interpolator.name={name}",
                 f"markers.per_cell={per_cell}", f"markers.layout={layout}", f"time.courant={courant}",
                 f"time.max_dt={max_dt}", "time.end_time=1000", "output.png=false", "output.paraview=false",
                 *(f"interpolator.{item.strip()}" for item in spec.split(",") if item)]
    model = Model(load_model("van-keken-1997", overrides=overrides))
    times, vrms = [], []
    start = time.perf_counter()
    while True:
        row = model.advance().row
        times.append(row["time"] - row["dt"])  # the flow solved at the step's start
        vrms.append(row["vrms"])
        if len(vrms) > 3 and vrms[-1] < 0.95 * max(vrms) and times[-1] > 100:
            break
        if model.time > 1000:
            raise RuntimeError(f"{scheme} at {nodes} nodes: no vrms peak before t = 1000")
    t_peak, v_peak = peak(np.array(times), np.array(vrms))
    return {"nodes": nodes, "scheme": scheme, "per_cell": per_cell, "t": t_peak, "vrms": v_peak,
            "steps": model.step, "wall_s": time.perf_counter() - start}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, nargs="+", default=[65, 129])
    ap.add_argument("--schemes", nargs="+", default=["mic"],
                    help='interpolators, with parameters as NAME:key=value,...: "mic:stencil=1-cell,weighting=quadrant"')
    ap.add_argument("--per-cell", type=int, default=16)
    ap.add_argument("--layout", default="regular", choices=["regular", "jittered", "random"])
    ap.add_argument("--courant", type=float, default=0.25)
    ap.add_argument("--max-dt", type=float, default=0.5, help="largest step (the slow start needs a cap)")
    args = ap.parse_args(argv)
    v_ref, t_ref = REFERENCE
    print(f"{'scheme':<36} {'nodes':>5} {'per cell':>8} {'steps':>6} {'t peak':>9} {'err':>8} {'vrms peak':>11} "
          f"{'err':>8} {'wall':>7}  target")
    ok = True
    for scheme in args.schemes:
        for n in args.nodes:
            r = run(n, scheme, args.per_cell, args.courant, args.max_dt, args.layout)
            et, ev = r["t"] / t_ref - 1, r["vrms"] / v_ref - 1
            target = TARGETS.get(n)
            verdict = "" if target is None else ("PASS" if max(abs(et), abs(ev)) <= target else "FAIL")
            ok &= verdict != "FAIL"
            print(f"{scheme:<36} {n:>5} {r['per_cell']:>8} {r['steps']:>6} {r['t']:>9.2f} {100 * et:>+7.2f}% "
                  f"{r['vrms']:>11.5e} {100 * ev:>+7.2f}% {r['wall_s']:>6.0f}s  "
                  f"{verdict} {'' if target is None else f'(<= {100 * target:g} %)'}", flush=True)
    print(f"reference: vrms {v_ref} at t = {t_ref} (van Keken et al. 1997)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
