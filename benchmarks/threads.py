"""One thread or one per core: the falling block's step time by grid size, and what the default chose.

For each grid size, builds the falling block (its own markers per cell) once per thread setting and
round (fresh models: PARDISO cannot change its thread count after its analysis), takes two warm-up
steps and times the next ones. Settings: one thread everywhere, one per core everywhere, and the
default (:func:`fdmm.threads.configure`), interleaved round by round so that a change in the machine's
load hits all three alike. Prints the median step times, their ratios to one thread, the default's
choice, and checks the target: at 33 x 33 and 65 x 65 nodes the default step is no slower than the
one-thread step (within 5 %, the spread of repeated medians here).

Run: ``python benchmarks/threads.py [--sizes 33 65 129 201 301] [--rounds 4] [--steps 4]``
"""

from __future__ import annotations

import argparse
import statistics
import time

from fdmm import threads
from fdmm.config import load_model
from fdmm.stepping import Model


def steps(n: int, count: int) -> tuple[list[float], threads.Choice]:
    """Median-ready step times of a fresh falling block at ``n`` x ``n`` nodes, and its thread choice."""
    model = Model(load_model("falling-block", overrides=[f"domain.nx={n}", f"domain.ny={n}"]))
    model.advance()
    model.advance()
    out = []
    for _ in range(count):
        t = time.perf_counter()
        model.advance()
        out.append(time.perf_counter() - t)
    return out, model.threads


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[33, 65, 129, 201, 301])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--steps", type=int, default=4, help="timed steps per model")
    args = ap.parse_args()
    cores = threads.cores()
    settings = {"1 thread": 1, f"{cores} threads": cores, "default": None}
    print(f"falling block, median step (ms) over {args.rounds} rounds x {args.steps} steps; {cores} cores")
    print(f"{'nodes':>6} " + " ".join(f"{k:>12}" for k in settings) + f" {'per core/1':>11} {'default/1':>10}  default chose")
    verdicts = []
    for n in args.sizes:
        times: dict[str, list[float]] = {k: [] for k in settings}
        chose = None
        for _ in range(args.rounds):
            for name, count in settings.items():
                threads.request(count)
                t, choice = steps(n, args.steps)
                times[name].extend(t)
                if count is None:
                    chose = choice
        threads.request(None)
        med = {k: statistics.median(v) for k, v in times.items()}
        one = med["1 thread"]
        print(f"{n:>6} " + " ".join(f"{med[k] * 1e3:>12.1f}" for k in settings)
              + f" {med[f'{cores} threads'] / one:>11.2f} {med['default'] / one:>10.2f}  {chose.describe()}")
        if n in (33, 65):
            verdicts.append((n, med["default"] / one))
    if verdicts:
        print("\ntargets")
    for n, r in verdicts:
        print(f"  {n} x {n}: default / one thread = {r:.2f} -> {'PASS' if r <= 1.05 else 'FAIL'} (<= 1.05)")


if __name__ == "__main__":
    main()
