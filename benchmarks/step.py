"""Per-phase time of one model step at 201 x 201 nodes with 1 and 4 million markers.

Builds the falling block (1e27 variant) at 201 x 201 nodes with 25 and 100 markers per cell
(1.0 and 4.0 million markers), takes one warm-up step (JIT compilation, solver analysis) and
then times the next steps phase by phase, for ``mic`` and ``sph-cubic``. A thermal variant
(``--thermal``) adds the energy solve. Prints the phase times and checks the targets:

* all marker work (properties, to_grid of every field, to_markers, advection, population
  control) below the Stokes solve at 1 million markers with ``mic``, and below twice it
  with ``sph-cubic``;
* the energy solve below 25% of the Stokes solve (thermal models);
* the whole step (``Model.advance``, outputs off) at most 1.5x one refactorisation + solve of the
  step's own Stokes matrix, timed in the same run with the model's own factorisation (1.8x with
  ``--thermal``; 1.3x at 401 x 401 nodes). Beside it the floor: the ratio if everything but that
  refactorisation + solve and the marker work cost nothing (docs/performance.md).

Run: ``python benchmarks/step.py [--markers 25 100] [--schemes mic sph-cubic] [--steps 2] [--nodes 201]``
"""

from __future__ import annotations

import argparse
import time

from fdmm.config import load_model
from fdmm.stepping import Model

MARKER_PHASES = ("t_properties", "t_to_grid", "t_to_markers", "t_advect", "t_population")


def thermal_overrides():
    return ["physics.energy=true", "physics.radiogenic_heating=true", "physics.shear_heating=true",
            "physics.adiabatic_heating=true", "physics.adiabatic_form=hydrostatic"]


def measure(scheme: str, per_cell: int, n: int, steps: int, thermal: bool):
    raw = load_model("falling-block-1e27", overrides=[f"domain.nx={n}", f"domain.ny={n}",
                                                      f"markers.per_cell={per_cell}", "markers.layout=random"]
                     + (thermal_overrides() if thermal else [])).to_dict()
    raw["interpolator"] = {"name": scheme, "viscosity_averaging": "arithmetic"}
    model = Model(load_model(raw))
    model.advance()  # warm-up: JIT compilation and the solver's symbolic analysis
    rows, walls = [], []
    for _ in range(steps):
        t = time.perf_counter()
        result = model.advance()
        walls.append(time.perf_counter() - t)
        rows.append(result.row)
    phases = {k: min(r[k] for r in rows) for k in rows[0] if k.startswith("t_")}
    phases["step"] = min(walls)
    timings = result.solution.timings
    phases["assemble"] = timings["assemble_s"]
    phases["factor"] = timings.get("backend_factor", float("nan"))
    phases["refactor_solve"] = refactor_and_solve(model, result.fields, steps)
    return len(model.markers), phases


def refactor_and_solve(model: Model, fields, repeat: int) -> float:
    """Best time of one refactorisation + one solve of the step's own (equilibrated) Stokes matrix,
    with the model's own backend and analysis: the least any step with a direct solve can cost.
    The solve is the backend's checked one without refinement steps (``refine_tol=inf``): one
    application of the factors, as the issue's figure means."""
    system = model.stokes.assembler.assemble(fields.eta_s, fields.eta_n, fields.rho_vx, fields.rho_vy,
                                             model.config.physics.gravity, fields.fx, fields.fy)
    As, sc = system.equilibrated()
    linear, b = model.stokes.linear, sc * system.rhs
    best = float("inf")
    for _ in range(max(repeat, 2)):
        t = time.perf_counter()
        linear.refactorize(As)
        linear.solve(b, refine_tol=float("inf"))
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markers", type=int, nargs="+", default=[25, 100], help="markers per cell")
    ap.add_argument("--schemes", nargs="+", default=["mic", "sph-cubic"])
    ap.add_argument("--nodes", type=int, default=201)
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--thermal", action="store_true", help="solve the energy equation too")
    args = ap.parse_args()
    cols = ["t_properties", "t_to_grid", "t_solve", "assemble", "factor", "t_energy", "t_to_markers", "t_advect",
            "t_population", "step", "refactor_solve"]
    print(f"{args.nodes} x {args.nodes} nodes, falling-block-1e27{' + energy' if args.thermal else ''}, "
          f"best of {args.steps} steps after a warm-up (seconds)")
    print(f"{'scheme':<10} {'markers':>9} " + " ".join(f"{c.removeprefix('t_'):>11}" for c in cols)
          + f" {'marker work':>12} {'marker/solve':>13}")
    results = {}
    for per_cell in args.markers:
        for scheme in args.schemes:
            nm, t = measure(scheme, per_cell, args.nodes, args.steps, args.thermal)
            work = sum(t[k] for k in MARKER_PHASES)
            results[(scheme, per_cell)] = (nm, t, work)
            print(f"{scheme:<10} {nm:>9} " + " ".join(f"{t[c]:>11.3f}" for c in cols)
                  + f" {work:>12.3f} {work / t['t_solve']:>13.2f}")
    print("\ntargets")
    p1 = min(args.markers)
    for scheme, limit in (("mic", 1.0), ("sph-cubic", 2.0)):
        if (scheme, p1) in results:
            nm, t, work = results[(scheme, p1)]
            r = work / t["t_solve"]
            print(f"  {scheme} marker work / Stokes solve at {nm / 1e6:.1f}M markers: {r:.2f} -> "
                  f"{'PASS' if r < limit else 'FAIL'} (< {limit:g})")
    limit = 1.8 if args.thermal else (1.3 if args.nodes >= 401 else 1.5)
    for (scheme, pc), (nm, t, _) in results.items():
        r = t["step"] / t["refactor_solve"]
        print(f"  whole step / (refactorisation + solve) ({scheme}, {nm / 1e6:.1f}M): {t['step']:.3f} / "
              f"{t['refactor_solve']:.3f} s = {r:.2f} -> {'PASS' if r <= limit else 'FAIL'} (<= {limit:g})")
        floor = (t["refactor_solve"] + sum(t[k] for k in MARKER_PHASES)) / t["refactor_solve"]
        print(f"    floor with only the refactorisation + solve and the marker work left: {floor:.2f}")
    if args.thermal:
        for (scheme, pc), (nm, t, _) in results.items():
            r = t["t_energy"] / t["t_solve"]
            print(f"  energy / Stokes solve ({scheme}, {nm / 1e6:.1f}M): {r:.1%} -> {'PASS' if r < 0.25 else 'FAIL'} (< 25%)")


if __name__ == "__main__":
    main()
