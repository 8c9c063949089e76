"""Falling block (paper Section 4.1): time step with mic vs sph-cubic, and sinking-velocity convergence.

For the 1e21 and 1e27 block viscosities, at 51, 101 and 201 nodes a side with the same
markers (16 per cell, jittered, same seed), solve the first Stokes problem with each
interpolator and print the Courant time step, its relative difference between the
schemes (the paper reports 1e-4), and the block's sinking velocity (mean vy of the
block's markers), whose convergence with resolution is the second check.

Run: ``python benchmarks/falling_block.py [--sizes 51 101 201] [--schemes mic sph-cubic]``
"""

from __future__ import annotations

import argparse

from fdmm.config.units import YEAR
from fdmm.verification.report.timedep import falling_block_first_step


def first_step(model_name: str, n: int, scheme: str, per_cell: int, averaging: str):
    """``(dt, sinking velocity, seconds)`` of the first step (the report's own measurement)."""
    out = falling_block_first_step(model_name, n, scheme, per_cell, averaging)
    return out["dt_s"], out["v_sink_m_s"], out["wall_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[51, 101, 201])
    ap.add_argument("--schemes", nargs="+", default=["mic", "sph-cubic"])
    ap.add_argument("--per-cell", type=int, default=16)
    ap.add_argument("--averaging", default="arithmetic")
    args = ap.parse_args()
    for model_name in ("falling-block", "falling-block-1e27"):
        print(f"\n{model_name} ({args.averaging} viscosity averaging, {args.per_cell} markers per cell)")
        print(f"{'nodes':>6} " + " ".join(f"{s + ' dt (yr)':>18} {s + ' v (cm/yr)':>18}" for s in args.schemes)
              + f" {'rel. dt difference':>20}")
        for n in args.sizes:
            res = {s: first_step(model_name, n, s, args.per_cell, args.averaging) for s in args.schemes}
            dts = [res[s][0] for s in args.schemes]
            rel = abs(dts[-1] - dts[0]) / dts[0]
            print(f"{n:>6} " + " ".join(f"{res[s][0] / YEAR:>18.6g} {-res[s][1] * YEAR * 100:>18.6g}"
                                         for s in args.schemes) + f" {rel:>20.3e}")


if __name__ == "__main__":
    main()
