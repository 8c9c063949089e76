"""Errors and observed orders of the grid-defined verification cases (the tables in docs/stokes.md).

Run: ``python benchmarks/convergence.py [--sizes 51 101 201 401] [--sampling harmonic point]``.
Prints Markdown tables: L1 / L2 / Linf errors per field and resolution, and the fitted
orders (slope of log error against log h over all listed resolutions).
"""

from __future__ import annotations

import argparse

from fdmm.verification.fd import observed_orders, run_case

CASES = [("solcx", {}), ("solkz", {}), ("solvi", {"radius": 0.2}), ("solvi", {"radius": 0.5})]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[51, 101, 201, 401])
    ap.add_argument("--sampling", nargs="+", default=["harmonic", "point"])
    args = ap.parse_args()
    for sampling in args.sampling:
        print(f"\n### Viscosity sampling: {sampling}\n")
        print("| case | field | norm | " + " | ".join(str(n) for n in args.sizes) + " | order |")
        print("|---|---|---|" + "---|" * len(args.sizes) + "---|")
        for name, params in CASES:
            rows = [run_case(name, n, sampling=sampling, **params)[0] for n in args.sizes]
            label = name + (f" R={params['radius']}" if params else "")
            for field in ("vx", "vy", "p"):
                for norm in ("L1", "L2", "Linf"):
                    e = [r["errors"][field][norm] for r in rows]
                    print(f"| {label} | {field} | {norm} | " + " | ".join(f"{v:.2e}" for v in e)
                          + f" | {observed_orders(args.sizes, e):.2f} |")
            res = max(r["residual"] for r in rows)
            print(f"| {label} | | residual max | {res:.1e} |" + " |" * (len(args.sizes) - 1) + " |")


if __name__ == "__main__":
    main()
