"""Marker-carried verification: the paper's Section 3 for every interpolation scheme.

Run: ``python benchmarks/marker_verification.py [--sizes 51 101 201] [--schemes ...] [--cases ...]
[--per-cell 25] [--layout random] [--averaging harmonic] [--seed 0] [--json OUTFILE]``.

For each case (SolKz, SolCx, SolVI R = 0.2 and R = 0.5) and each resolution, the material
properties are carried on markers (``--per-cell`` in every cell, ``--layout``, ``--seed``),
moved to the grid by each scheme (viscosity with ``--averaging``, density arithmetic;
``verification.fd.marker_materials``), the Stokes problem is solved and the errors are
measured exactly as ``fdmm verify`` does (at each variable's own staggered points; L1 = mean
absolute error, L2 = RMS, Linf = maximum; pressure with both fields shifted to zero mean).
The grid-defined references (``sampling="harmonic"`` and ``"point"``) are solved beside them.

Prints Markdown tables: the L1 errors of vx, vy, p per scheme and resolution, the observed order
(fitted slope of log error against log h over all listed resolutions), the ratio to the
grid-defined (harmonic and point) error at 101 nodes (or the listed size closest to it), a
summary of the orders, and for SolVI the relative pressure error ``Linf(p) / max |p_exact|``
(the paper's 16 % at 201 x 201 with 1 M markers), also away from the inclusion.

Schemes are given as ``NAME`` or ``NAME:key=value[,key=value]`` (interpolator parameters, as in a
model file's ``[interpolator]`` section); the default is every registered scheme
(``interpolators.available()``) plus ``mic:stencil=1-cell`` and
``mic:stencil=1-cell,weighting=quadrant``. Cases: ``solcx``, ``solkz``,
``solvi-R`` with R the inclusion radius (default ``solvi-0.2`` and ``solvi-0.5``).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from fdmm import interpolators
from fdmm.interpolators.errors import EmptySupportError
from fdmm.verification.cases import CaseError, get as get_case
from fdmm.verification.fd import marker_materials, observed_orders, parse_interpolator, run_case

DEFAULT_CASES = ["solkz", "solcx", "solvi-0.2", "solvi-0.5"]
FIELDS = ("vx", "vy", "p")
GRID_SAMPLINGS = ("harmonic", "point")
CASE_TITLES = {"solcx": "SolCx", "solkz": "SolKz", "solvi": "SolVI"}
#: The paper's maximum relative SolVI pressure error (201 x 201 nodes, 1 M markers).
PAPER_REL = 0.16
#: Distance from the SolVI interface beyond which ``Linf_rel_far`` is taken.
FAR = 0.1


#: The 1-cell MIC variants added after ``mic`` to the default schemes: Duretz et al.'s stencil, and the
#: same stencil with the quadrants' area weights (equal shares across a grid-aligned jump; SolCx).
MIC_VARIANTS = ("mic:stencil=1-cell", "mic:stencil=1-cell,weighting=quadrant")


def default_schemes() -> list[str]:
    """Every registered scheme, with the :data:`MIC_VARIANTS` right after ``mic``."""
    out = []
    for name in interpolators.available():
        out.append(name)
        if name == "mic":
            out.extend(MIC_VARIANTS)
    return out


def parse_scheme(spec: str) -> tuple[str, dict | None]:
    """``"NAME[:k=v,...]"`` -> ``(name, params or None)``; the name must be registered."""
    try:
        name, params = parse_interpolator(spec)
    except CaseError as exc:
        raise SystemExit(str(exc)) from None
    interpolators.create(name, params)  # unknown names / parameters fail before any work
    return name, params


def parse_case(spec: str) -> tuple[str, dict]:
    """``solcx`` | ``solkz`` | ``solvi-R`` -> ``(case name, params)``."""
    name, _, radius = spec.lower().partition("-")
    get_case(name)
    if name == "solvi":
        return name, {"radius": float(radius) if radius else 0.2}
    if radius:
        raise SystemExit(f"case {spec!r}: only solvi takes a radius (solvi-R)")
    return name, {}


def case_label(name: str, params: dict) -> str:
    return CASE_TITLES[name] + (f" R = {params['radius']:g}" if "radius" in params else "")


def pressure_relative(name: str, sol, params: dict) -> dict:
    """Pressure error relative to ``max |p_exact|`` (zero-mean fields, cell centres; for SolVI the paper's measure).

    ``Linf_rel`` over all centres; ``Linf_rel_away`` over the centres farther than two cell
    diagonals from the interface, ``Linf_rel_far`` farther than ``FAR`` (a fixed distance);
    ``L1_rel`` the mean; ``share_above`` the fraction of centres whose error exceeds
    ``PAPER_REL`` (16 %) of ``max |p_exact|``.
    """
    case = get_case(name)
    p = case.params(**params)
    g = sol.grid
    X, Y = g.coords("centres")
    ex = np.asarray(case.exact(X, Y, **p)["p"], dtype=float)
    ex = ex - ex.mean()
    err = np.abs((sol.p - sol.p.mean()) - ex)
    scale = float(np.abs(ex).max())
    out = {"p_exact_max_abs": scale, "Linf_rel": float(err.max() / scale), "L1_rel": float(err.mean() / scale),
           "share_above": float(np.mean(err > PAPER_REL * scale))}
    if "radius" in p:
        d = np.abs(np.hypot(X, Y) - p["radius"])
        out["Linf_rel_away"] = float(err[d > 2.0 * np.hypot(g.dx, g.dy)].max() / scale)
        out["Linf_rel_far"] = float(err[d > FAR].max() / scale)
    return out


def run_one(name: str, params: dict, n: int, scheme: tuple[str, dict | None] | None, sampling: str | None,
            per_cell: int, layout: str, averaging: str, seed: int) -> dict:
    """One solve: grid-defined (``sampling``) or marker-carried (``scheme``)."""
    t0 = time.perf_counter()
    if scheme is None:
        result, sol = run_case(name, n, sampling=sampling, **params)
    else:
        case = get_case(name)
        grid = case.grid(n)
        retried = False
        try:
            mat, info = marker_materials(case, grid, scheme[0], per_cell, seed, layout, averaging,
                                         interpolator_params=scheme[1], **params)
        except EmptySupportError:
            # e.g. mic 1-cell with few random markers: a wall node's half box can be empty
            retried = True
            mat, info = marker_materials(case, grid, scheme[0], per_cell, seed, layout, averaging,
                                         interpolator_params={**(scheme[1] or {}), "empty": "nearest"}, **params)
        result, sol = run_case(name, n, materials=mat, **params)
        result["interpolator"] = info["interpolator"]
        result["interpolator_params"] = scheme[1]
        result["markers_per_cell"] = per_cell
        result["markers"] = info
        result["empty_nearest_retry"] = retried
        result["timings"]["materials_s"] = info["seed_s"] + info["to_grid_s"]
    result["wall_s"] = time.perf_counter() - t0
    result["pressure_relative"] = pressure_relative(name, sol, params)
    return result


def _fmt(v: float) -> str:
    return f"{v:.2e}"


def _ref_index(sizes: list[int]) -> int:
    return int(np.argmin([abs(n - 101) for n in sizes]))


def tables(study: dict) -> str:
    """The Markdown tables of a study (``study`` as written by :func:`run_study`)."""
    sizes = study["sizes"]
    iref = _ref_index(sizes)
    nref = sizes[iref]
    fit = len(sizes) >= 2
    lines = []
    orders = {}  # (case label, row label, field) -> order
    for c in study["cases"]:
        label = c["label"]
        rows = [(f"grid-defined ({s})", c["grid"][s]) for s in GRID_SAMPLINGS] + \
               [(s, c["markers"][s]) for s in study["schemes"]]
        for field in FIELDS:
            lines.append(f"\n#### {label}: L1 error of {field}\n")
            head = "| scheme | " + " | ".join(str(n) for n in sizes) + " |"
            sep = "|---|" + "---|" * len(sizes)
            if fit:
                head += " order |"
                sep += "---|"
            head += f" / harmonic at {nref} | / point at {nref} |"
            sep += "---|---|"
            lines += [head, sep]
            for row_label, runs in rows:
                e = [r["errors"][field]["L1"] for r in runs]
                line = f"| {row_label} | " + " | ".join(_fmt(v) for v in e) + " |"
                if fit:
                    o = observed_orders(sizes, e)
                    orders[(label, row_label, field)] = o
                    line += f" {o:.2f} |"
                rh = e[iref] / c["grid"]["harmonic"][iref]["errors"][field]["L1"]
                rp = e[iref] / c["grid"]["point"][iref]["errors"][field]["L1"]
                line += f" {rh:.2f} | {rp:.2f} |"
                lines.append(line)
    if fit:
        lines.append("\n#### Observed orders (L1, fitted over " + ", ".join(str(n) for n in sizes) + " nodes)\n")
        labels = [c["label"] for c in study["cases"]]
        lines.append("| scheme | " + " | ".join(f"{lab} v / p" for lab in labels) + " |")
        lines.append("|---|" + "---|" * len(labels))
        for row_label in [f"grid-defined ({s})" for s in GRID_SAMPLINGS] + study["schemes"]:
            cells = []
            for lab in labels:
                ov = 0.5 * (orders[(lab, row_label, "vx")] + orders[(lab, row_label, "vy")])
                cells.append(f"{ov:.2f} / {orders[(lab, row_label, 'p')]:.2f}")
            lines.append(f"| {row_label} | " + " | ".join(cells) + " |")
    for c in (c for c in study["cases"] if c["name"] == "solvi"):
        lines.append(f"\n#### {c['label']}: pressure error relative to max|p_exact|, Linf over all centres / "
                     f"centres more than two cell diagonals from the interface / more than {FAR:g} from it "
                     f"(share of centres above {100 * PAPER_REL:.0f} %)\n")
        lines.append("| scheme | " + " | ".join(str(n) for n in sizes) + " |")
        lines.append("|---|" + "---|" * len(sizes))
        for row_label, runs in [(f"grid-defined ({s})", c["grid"][s]) for s in GRID_SAMPLINGS] + \
                [(s, c["markers"][s]) for s in study["schemes"]]:
            cells = []
            for r in runs:
                pr = r["pressure_relative"]
                cells.append(f"{100 * pr['Linf_rel']:.0f} / {100 * pr['Linf_rel_away']:.0f} / "
                             f"{100 * pr['Linf_rel_far']:.1f} % ({100 * pr['share_above']:.1f} %)")
            lines.append(f"| {row_label} | " + " | ".join(cells) + " |")
    retried = [f"{c['label']} {s} at {r['nx']}" for c in study["cases"] for s in study["schemes"]
               for r in c["markers"][s] if r.get("empty_nearest_retry")]
    if retried:
        lines.append("\nEmpty supports filled from the nearest marker (empty = \"nearest\") in: "
                     + "; ".join(retried) + ".")
    lines.append("\nMarkers: " + ", ".join(f"{n} nodes: {study['marker_counts'][str(n)]:,}" for n in sizes)
                 + f" ({study['per_cell']} per cell, {study['layout']} layout, seed {study['seed']}, "
                 f"{study['averaging']} viscosity averaging). Wall time {study['wall_s']:.0f} s.")
    return "\n".join(lines)


def run_study(sizes, schemes, cases, per_cell=25, layout="random", averaging="harmonic", seed=0,
              progress=None) -> dict:
    """Solve everything; returns a JSON-serialisable dict (see :func:`tables`)."""
    t0 = time.perf_counter()
    parsed_schemes = {s: parse_scheme(s) for s in schemes}
    study = {"sizes": list(sizes), "schemes": list(schemes), "per_cell": per_cell, "layout": layout,
             "averaging": averaging, "seed": seed, "cases": [], "marker_counts": {},
             "python": platform.python_version(), "machine": platform.processor() or platform.machine()}
    for spec in cases:
        name, params = parse_case(spec)
        entry = {"spec": spec, "name": name, "params": params, "label": case_label(name, params),
                 "grid": {s: [] for s in GRID_SAMPLINGS}, "markers": {s: [] for s in schemes}}
        for n in sizes:
            for s in GRID_SAMPLINGS:
                entry["grid"][s].append(run_one(name, params, n, None, s, per_cell, layout, averaging, seed))
            for s in schemes:
                r = run_one(name, params, n, parsed_schemes[s], None, per_cell, layout, averaging, seed)
                entry["markers"][s].append(r)
                study["marker_counts"][str(n)] = r["markers"]["markers"]
                if progress:
                    progress(f"{entry['label']:<14} {n:>4} {s:<20} vx {r['errors']['vx']['L1']:.2e} "
                             f"p {r['errors']['p']['L1']:.2e}  {r['wall_s']:.2f} s")
        study["cases"].append(entry)
    study["wall_s"] = time.perf_counter() - t0
    return study


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[51, 101, 201], help="basic nodes per side")
    ap.add_argument("--schemes", nargs="+", default=None,
                    help="NAME or NAME:key=value,... (default: every registered scheme plus the 1-cell mic variants)")
    ap.add_argument("--cases", nargs="+", default=DEFAULT_CASES, help="solcx, solkz, solvi-R (default: %(default)s)")
    ap.add_argument("--per-cell", type=int, default=25, help="markers per cell (default 25)")
    ap.add_argument("--layout", default="random", choices=["regular", "jittered", "random"])
    ap.add_argument("--averaging", default="harmonic", choices=["arithmetic", "harmonic", "geometric"])
    ap.add_argument("--seed", type=int, default=0, help="marker seeding seed (default 0)")
    ap.add_argument("--json", default=None, metavar="OUTFILE", help="also write every number as JSON")
    ap.add_argument("--quiet", action="store_true", help="no progress lines (on stderr)")
    args = ap.parse_args(argv)
    schemes = args.schemes or default_schemes()
    progress = None if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    study = run_study(args.sizes, schemes, args.cases, args.per_cell, args.layout, args.averaging, args.seed,
                      progress)
    print(tables(study))
    if args.json:
        Path(args.json).write_text(json.dumps(study, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
