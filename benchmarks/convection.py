"""Thermal convection to steady state: Nusselt numbers and vrms against resolution (paper Section 4.3).

Runs ``convection-fk`` (Frank-Kamenetskii viscosity, eta0/eta1 = 1e2) and
``convection-fk-1e4`` (1e4) at 51, 101 and 201 nodes a side until the
steady-state stop of the runner fires (the model file's ``steady_tolerance`` /
``steady_window``, or ``--tolerance`` / ``--window``), the model's end time, a
step cap, or a wall-clock budget per run. Prints a table of the means and
standard deviations of Nu_top, Nu_bottom and vrms over the last 20 % of the
steps (marker models carry a step-to-step noise of a few 1e-3 in Nu, so these
are the numbers to compare) and checks that the two finest resolutions that
converged (steady stop or end time) differ by less than 2 % in Nu_top and vrms.

``--model blankenbach-1a`` / ``1b`` / ``1c`` / ``2a`` run the Blankenbach et al. (1989)
steady cases instead (nondimensional; 1a, 1b, 1c isoviscous at Ra = 1e4, 1e5, 1e6, 2a at
Ra = 1e4 with eta = exp(-ln(1000) T)) and compare with the published best estimates
(1a: Nu = 4.884409, vrms = 42.864947; 2a: Nu = 10.0660, vrms = 480.4334;
fdmm.verification.steady_convection.CASES). ``--from-grid`` starts them from the grid's
own steady state at the same nodes (the energy equation advected on the grid), so that
the marker run only adjusts to its own.

Each run keeps its output folder ``OUT/<model>-<nodes>/`` (diagnostics.csv,
snapshots, checkpoints every ``--checkpoint-every`` steps, result.json) and
continues from its latest checkpoint when run again, so a long run can be spread
over sessions; ``--report`` only tabulates the folders. The table is written to
``OUT/<model>.csv`` and ``OUT/<model>.json``.

Examples::

    python benchmarks/convection.py --nodes 51 --max-hours 0.75     # measure the cost first
    python benchmarks/convection.py --contrasts 1e2 1e4 --nodes 51 101 201 --max-hours 2
    python benchmarks/convection.py --model blankenbach-1a --nodes 21 41 61 --end-time 1.0
    python benchmarks/convection.py --nodes 51 101 --from-coarser      # 101 starts from 51's state
    python benchmarks/convection.py --model blankenbach-2a --nodes 65 129 --from-grid --window 1000 --tolerance 1e-3
    python benchmarks/convection.py --contrasts 1e2 --nodes 51 101 --report \
        --average-from 51="200 Myr" 101="760 Myr"                      # time averages of finished runs

``--average-from`` adds time averages (weighted by time, from the given model time to the
last row) with batch-means standard errors (fdmm/time_average.py), for runs that are
time-dependent, and says whether the two finest resolutions agree within two combined
errors (a report, not a pass/fail check).

Exit status: 0 when every check that could be made passed, 1 when one failed.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from fdmm.config import YEAR, load_model, parse_time, rayleigh_number
from fdmm.output import read_csv
from fdmm.runner import Runner
from fdmm.steady import SteadyStateDetector
from fdmm.stepping import Model
from fdmm.subgrid import increment_to_markers, temperature_at_markers, wall_temperatures
from fdmm.time_average import time_average
from fdmm.verification.steady_convection import CASES, steady_convection

#: The Blankenbach et al. (1989) cases, built-in model -> the grid-alone case of
#: fdmm.verification.steady_convection (its best estimates, Nu and vrms in kappa / H, and the
#: arguments its steady solve needs).
GRID_CASES = {f"blankenbach-{case}": case for case in ("1a", "1b", "1c", "2a")}
BLANKENBACH = {name: CASES[case][0] for name, case in GRID_CASES.items()}
#: The built-in model for each viscosity contrast (others: convection-fk with eta1 overridden).
CONTRAST_MODELS = {1e2: "convection-fk", 1e4: "convection-fk-1e4"}
#: Relative difference allowed between the two finest resolutions.
AGREEMENT = 0.02
#: Relative difference from Blankenbach et al.'s values allowed at the finest converged resolution.
BLANKENBACH_TOLERANCE = 0.01


def _overrides(args, n: int, contrast: float | None) -> list[str]:
    out = [f"domain.nx={n}", f"domain.ny={n}", f"time.steps={args.max_steps}", f"output.every={10 ** 9}",
           "output.paraview=false", f"output.png={'true' if args.png else 'false'}",
           f"output.checkpoint_every={args.checkpoint_every}"]
    if args.model == "convection-fk" and contrast not in CONTRAST_MODELS:
        out.append(f"materials.mantle.viscosity.eta1={1e21 / contrast!r}")
    if args.tolerance is not None:
        out.append(f"time.steady_tolerance={args.tolerance}")
    if args.window is not None:
        out.append(f"time.steady_window={args.window}")
    if args.end_time is not None:
        out.append(f"time.end_time={args.end_time}")
    return out


def _average_from(args, n: int) -> float | None:
    """The start of the averaging window for ``n`` nodes (``--average-from``; model time, seconds in SI)."""
    chosen = None
    for item in args.average_from or []:
        nodes, sep, when = item.rpartition("=")
        if not sep or int(nodes) == n:
            chosen = when
    if chosen is None:
        return None
    try:
        return float(chosen)
    except ValueError:
        return parse_time(chosen)


def _latest_checkpoint(folder: Path) -> Path | None:
    cks = sorted(folder.glob("checkpoint_*.npz"))
    return cks[-1] if cks else None


def _coarser_checkpoint(args, name: str, n: int) -> Path | None:
    """Latest checkpoint of the finest run folder ``OUT/<name>-<m>``, ``m < n``, that has one (None if none)."""
    sizes = []
    for folder in Path(args.out).glob(f"{name}-*"):
        suffix = folder.name[len(name) + 1:]
        if suffix.isdigit() and int(suffix) < n:
            sizes.append(int(suffix))
    for m in sorted(sizes, reverse=True):
        ck = _latest_checkpoint(Path(args.out) / f"{name}-{m}")
        if ck is not None:
            return ck
    return None


def seed_from_grid(model: Model, name: str) -> None:
    """Give a Blankenbach model's markers the grid's own steady temperature at its nodes.

    The steady state of the same grid with the energy equation's advection on the grid
    (:func:`fdmm.verification.steady_convection.steady_convection`, central faces) is a few
    seconds' Picard solve; starting there leaves the marker run only the adjustment to its
    own steady state (about 0.02 diffusion times for 2a), where a start from case 1a's state
    spends 20,000 steps at 65 nodes on the transient.
    """
    grid = model.grid
    box = (grid.x0, grid.x1, grid.y0, grid.y1)
    if name not in GRID_CASES or grid.nx != grid.ny or box != (0.0, 1.0, 0.0, 1.0):
        raise ValueError(f"--from-grid needs a Blankenbach model ({', '.join(GRID_CASES)}) on the unit box with "
                         f"as many nodes a side, got {name!r} on {grid.nx} x {grid.ny} nodes over {box}")
    state = steady_convection(grid.nx, **CASES[GRID_CASES[name]][1])
    walls = wall_temperatures(model.energy.bcs, grid)
    markers, interp = model.markers, model.interpolator
    T = temperature_at_markers(state.T, grid, markers.x, markers.y, walls)
    # The grid's view of markers interpolated from a field is that field smoothed (in the boundary
    # layers, by several per cent of Nu at 11 nodes); the correction sweeps of [markers]
    # increment_correction take the defect to the markers, as for every energy step's change.
    defect = state.T - interp.to_grid(markers, T, grid, "centres")
    markers.fields["T"][:] = T + increment_to_markers(defect, markers, grid, interp,
                                                      model.config.markers.increment_correction)[0]


def run_case(args, name: str, n: int, contrast: float | None) -> dict:
    """Run (or continue) one model at ``n`` nodes a side; return its table row (:func:`summarise`)."""
    folder = Path(args.out) / f"{name}-{n}"
    overrides = _overrides(args, n, contrast)
    if args.fresh and folder.is_dir():
        for old in [*folder.glob("checkpoint_*.npz"), *folder.glob("snapshot_*.png"), folder / "diagnostics.csv",
                    folder / "result.json"]:
            old.unlink(missing_ok=True)
    ck = _latest_checkpoint(folder)
    coarse = _coarser_checkpoint(args, name, n) if ck is None and args.from_coarser else None
    if ck is not None:
        runner = Runner.from_checkpoint(ck, folder, overrides)
    elif coarse is not None:
        # Start from the coarser run's latest state (the markers carry it), re-seeded to
        # markers.per_cell; the table then holds this resolution's steps only.
        runner = Runner.from_checkpoint(coarse, folder, overrides, history=False,
                                        refill_to=load_model(name).markers.per_cell)
        print(f"{name} at {n} nodes starts from {coarse} (step {runner.model.step})", file=sys.stderr, flush=True)
    else:  # no checkpoint: anew
        model = Model(load_model(name, overrides=overrides))
        if args.from_grid:
            seed_from_grid(model, name)
            print(f"{name} at {n} nodes starts from the grid's own steady state", file=sys.stderr, flush=True)
        runner = Runner(model, folder, overwrite=True)
    model = runner.model
    cfg = model.config
    t_wall = time.perf_counter()
    budget = args.max_hours * 3600.0
    reason = "max steps"
    while model.step < cfg.time.steps:
        if runner.steady is not None and runner.steady.steady:
            reason = "steady"  # a restart of a run that had stopped at its steady state
            break
        if cfg.time.end_time is not None and model.time >= cfg.time.end_time * (1 - 1e-12):
            reason = "end time"
            break
        summary = runner.run(steps=args.chunk, quiet=True)
        if summary.steady:
            reason = "steady"
            break
        if summary.interrupted:
            reason = "interrupted"
            break
        if time.perf_counter() - t_wall > budget:
            reason = "wall-clock budget"
            break
    if not runner.rows:
        raise RuntimeError(f"{name} at {n} nodes: no steps were taken")
    row = summarise(runner.rows, cfg, name, n, contrast, reason, _average_from(args, n))
    row["wall_s_this_call"] = time.perf_counter() - t_wall
    with open(folder / "result.json", "w", encoding="utf-8") as fh:
        json.dump(row, fh, indent=1)
    return row


def summarise(rows: list, cfg, name: str, n: int, contrast: float | None, reason: str,
              average_from: float | None = None) -> dict:
    """The table row of a run from its diagnostics rows.

    Last-step values, and mean, standard deviation and spread (max - min over the
    mean) of the last 20 % of the steps: in a marker model Nu carries a
    step-to-step noise of a few 1e-3 (docs/thermal.md), so the tail means are
    the numbers to compare, steady or not. With ``average_from`` (model time,
    seconds in SI), also the time averages from then to the last row with their
    batch-means standard errors (:func:`fdmm.time_average.time_average`): the
    numbers to compare for a time-dependent run.
    """
    si = cfg.units.si
    vscale = 100.0 * YEAR if si else 1.0  # m/s -> cm/yr
    tscale = 1e6 * YEAR if si else 1.0  # s -> Myr
    last = rows[-1]
    tail = rows[int(0.8 * len(rows)):]
    cost = sum(sum(float(r.get(k, 0) or 0) for k in ("t_properties", "t_to_grid", "t_solve", "t_energy",
                                                       "t_to_markers", "t_advect", "t_population"))
               for r in rows) / len(rows)

    def series(key, scale=1.0):
        return np.array([float(r[key]) for r in tail]) * scale

    out = {"model": name, "contrast": contrast, "nodes": n, "rayleigh_top": rayleigh_number(cfg),
           "steps": int(float(last["step"])), "time": float(last["time"]) / tscale,
           "time_unit": "Myr" if si else "H^2/kappa", "tail_from_time": float(tail[0]["time"]) / tscale,
           "steady": reason == "steady", "stopped_by": reason,
           "steady_change": float(last.get("steady_change") or math.inf),
           "nu_top": float(last["nu_top"]), "nu_bottom": float(last["nu_bottom"]),
           "vrms": float(last["vrms"]) * vscale, "vrms_unit": "cm/yr" if si else "kappa/H"}
    for key, scale in (("nu_top", 1.0), ("nu_bottom", 1.0), ("vrms", vscale)):
        v = series(key, scale)
        out[f"{key}_tail_mean"] = float(v.mean())
        out[f"{key}_tail_std"] = float(v.std())
        out[f"{key}_tail_spread"] = float((v.max() - v.min()) / abs(v.mean()))
    if average_from is not None:
        times = np.array([float(r["time"]) for r in rows])
        out["average_from"], out["average_to"] = average_from / tscale, times[-1] / tscale
        for key, scale in (("nu_top", 1.0), ("nu_bottom", 1.0), ("vrms", vscale)):
            a = time_average(times, [float(r[key]) * scale for r in rows], start=average_from)
            out[f"{key}_avg"], out[f"{key}_avg_se"] = a.mean, a.stderr
            out[f"{key}_avg_batch_corr"], out[f"{key}_avg_reliable"] = a.batch_correlation, a.reliable
        out["average_rows"] = a.samples
    out["repeats_per_step"] = float(np.mean([float(r["repeats"]) for r in rows]))
    out["dt_over_courant"] = float(np.median([float(r["dt"]) / float(r["dt_courant"]) for r in rows
                                              if r.get("dt_courant") not in (None, "")] or [math.nan]))
    out["step_cost_s"] = cost
    return out


def report_case(args, name: str, n: int, contrast: float | None) -> dict | None:
    """The table row of an existing run folder, without running (None if there is none)."""
    folder = Path(args.out) / f"{name}-{n}"
    if not (folder / "diagnostics.csv").exists():
        return None
    rows = read_csv(folder / "diagnostics.csv")
    cfg = load_model(str(folder / "model.toml"))
    reason = "unknown"
    if (folder / "result.json").exists():
        with open(folder / "result.json", encoding="utf-8") as fh:
            reason = json.load(fh)["stopped_by"]
    else:
        det = SteadyStateDetector.from_config(cfg.time)
        if det is not None and det.prime(rows):
            reason = "steady"
        elif cfg.time.end_time is not None and float(rows[-1]["time"]) >= cfg.time.end_time * (1 - 1e-12):
            reason = "end time"
        else:
            reason = "budget / steps"
    return summarise(rows, cfg, name, n, contrast, reason, _average_from(args, n))


def _fmt_table(results: list[dict]) -> str:
    """Tail means +- standard deviations (last 20 % of the steps) of Nu_top, Nu_bottom and vrms."""
    head = (f"{'model':<18} {'nodes':>5} {'steps':>7} {'time':>9} {'stopped by':>17} {'<Nu_top>':>16} "
            f"{'<Nu_bottom>':>16} {'<vrms>':>19} {'s/step':>7}")
    lines = [head, "-" * len(head)]
    for r in results:
        pm = [f"{r[f'{k}_tail_mean']:.4g} +- {r[f'{k}_tail_std']:.2g}" for k in ("nu_top", "nu_bottom", "vrms")]
        lines.append(f"{r['model']:<18} {r['nodes']:>5} {r['steps']:>7} {r['time']:>9.4g} {r['stopped_by']:>17} "
                     f"{pm[0]:>16} {pm[1]:>16} {pm[2]:>19} {r['step_cost_s']:>7.3f}")
    return "\n".join(lines)


def _fmt_averages(results: list[dict]) -> str:
    """The time averages (``--average-from``) with their standard errors; empty without them."""
    averaged = [r for r in results if "average_from" in r]
    lines = []
    if averaged:
        u = averaged[0]["time_unit"]
        lines += [f"time averages with batch-means standard errors (10 batches; * = batch means correlated, "
                      f"the error a lower bound)",
                  f"{'model':<18} {'nodes':>5} {'window (' + u + ')':>22} {'rows':>7} {'<Nu_top>':>18} "
                  f"{'<Nu_bottom>':>18} {'<vrms>':>20}"]
        for r in averaged:
            cells = [f"{r[f'{k}_avg']:.4g} +- {r[f'{k}_avg_se']:.2g}{'' if r[f'{k}_avg_reliable'] else '*'}"
                     for k in ("nu_top", "nu_bottom", "vrms")]
            window = f"{r['average_from']:.4g}-{r['average_to']:.4g}"
            lines.append(f"{r['model']:<18} {r['nodes']:>5} {window:>22} {r['average_rows']:>7} {cells[0]:>18} "
                         f"{cells[1]:>18} {cells[2]:>20}")
    return "\n".join(lines)


def _average_agreement(rs: list[dict], label: str) -> list[str]:
    """Whether the time averages of the two finest resolutions agree within two combined standard errors."""
    averaged = sorted((r for r in rs if "average_from" in r), key=lambda r: r["nodes"])
    if len(averaged) < 2:
        return []
    a, b = averaged[-2:]
    said = []
    for key in ("nu_top", "nu_bottom", "vrms"):
        d, se = b[f"{key}_avg"] - a[f"{key}_avg"], math.hypot(a[f"{key}_avg_se"], b[f"{key}_avg_se"])
        agree = abs(d) <= 2 * se
        said.append(f"{key} {a[f'{key}_avg']:.4g} vs {b[f'{key}_avg']:.4g}: difference {d:+.3g} = "
                    f"{d / se if se > 0 else math.inf:+.1f} combined errors ({'agree' if agree else 'differ'})")
    return [f"{label}: time averages, {a['nodes']} vs {b['nodes']} nodes: " + "; ".join(said)]


def checks(results: list[dict], model: str) -> tuple[list[str], bool]:
    """The agreement checks; returns the report lines and whether every possible check passed."""
    lines, ok = [], True
    if model in BLANKENBACH:
        ref = BLANKENBACH[model]
        for r in results:
            e_nu = r["nu_top_tail_mean"] / ref["nu"] - 1
            e_nb = r["nu_bottom_tail_mean"] / ref["nu"] - 1
            e_v = r["vrms_tail_mean"] / ref["vrms"] - 1
            lines.append(f"{model} {r['nodes']:>4} nodes ({r['stopped_by']}): <Nu_top> "
                         f"{r['nu_top_tail_mean']:.4f} ({100 * e_nu:+.2f} %), <Nu_bottom> {r['nu_bottom_tail_mean']:.4f} "
                         f"({100 * e_nb:+.2f} %), <vrms> {r['vrms_tail_mean']:.3f} ({100 * e_v:+.2f} %) vs "
                         f"Blankenbach et al. {ref['nu']}, {ref['vrms']}")
        done = sorted((r for r in results if r["stopped_by"] in ("steady", "end time")), key=lambda r: r["nodes"])
        if done:
            f = done[-1]
            e = max(abs(f["nu_top_tail_mean"] / ref["nu"] - 1), abs(f["vrms_tail_mean"] / ref["vrms"] - 1))
            passed = e < BLANKENBACH_TOLERANCE
            ok &= passed
            lines.append(f"{model}: {'PASS' if passed else 'FAIL'} - finest converged run ({f['nodes']} nodes) "
                         f"within {100 * e:.2f} % of Blankenbach et al.; limit {100 * BLANKENBACH_TOLERANCE:g} %")
    groups: dict = {}
    for r in results:
        groups.setdefault((r["model"], r["contrast"]), []).append(r)
    for (name, contrast), rs in groups.items():
        # Converged runs: stopped at a steady state or ran to the end time (statistically steady tails).
        steady = sorted((r for r in rs if r["stopped_by"] in ("steady", "end time")), key=lambda r: r["nodes"])
        label = f"{name}" + (f" (eta0/eta1 = {contrast:g})" if contrast else "")
        lines += _average_agreement(rs, label)
        if len(steady) < 2:
            finest = sorted(rs, key=lambda r: r["nodes"])[-2:]
            if len(finest) == 2:
                a, b = finest
                d_nu = abs(a["nu_top_tail_mean"] - b["nu_top_tail_mean"]) / abs(b["nu_top_tail_mean"])
                d_v = abs(a["vrms_tail_mean"] - b["vrms_tail_mean"]) / abs(b["vrms_tail_mean"])
                lines.append(f"{label}: NOT CHECKED - fewer than two resolutions reached a steady state or the end "
                             f"time; "
                             f"tail means of {a['nodes']} vs {b['nodes']} nodes differ by {100 * d_nu:.1f} % (Nu), "
                             f"{100 * d_v:.1f} % (vrms)")
            else:
                lines.append(f"{label}: NOT CHECKED - fewer than two resolutions run")
            continue
        a, b = steady[-2:]
        d_nu = abs(a["nu_top_tail_mean"] - b["nu_top_tail_mean"]) / abs(b["nu_top_tail_mean"])
        d_v = abs(a["vrms_tail_mean"] - b["vrms_tail_mean"]) / abs(b["vrms_tail_mean"])
        passed = d_nu < AGREEMENT and d_v < AGREEMENT
        ok &= passed
        lines.append(f"{label}: {'PASS' if passed else 'FAIL'} - {a['nodes']} vs {b['nodes']} nodes differ by "
                     f"{100 * d_nu:.2f} % (Nu), {100 * d_v:.2f} % (vrms); limit {100 * AGREEMENT:g} %")
    return lines, ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--model", default="convection-fk", choices=["convection-fk", *BLANKENBACH])
    ap.add_argument("--contrasts", type=float, nargs="+", default=[1e2, 1e4], help="eta0/eta1 (convection-fk)")
    ap.add_argument("--nodes", type=int, nargs="+", default=[51, 101, 201])
    ap.add_argument("--max-steps", type=int, default=200_000)
    ap.add_argument("--max-hours", type=float, default=2.0, help="wall-clock budget per run (this call)")
    ap.add_argument("--end-time", default=None, help='model end time, e.g. "2000 Myr" (default: the model\'s)')
    ap.add_argument("--tolerance", type=float, default=None,
                    help="steady-state tolerance (default: the model file's time.steady_tolerance)")
    ap.add_argument("--window", type=int, default=None,
                    help="steady-state window in steps (default: the model file's time.steady_window)")
    ap.add_argument("--chunk", type=int, default=500, help="steps between wall-clock checks")
    ap.add_argument("--checkpoint-every", type=int, default=1000)
    ap.add_argument("--png", action="store_true", help="write snapshots (start and every chunk)")
    ap.add_argument("--fresh", action="store_true",
                    help="start again: delete the run folders' checkpoints, snapshots and diagnostics first")
    ap.add_argument("--report", action="store_true", help="only tabulate the existing run folders (no running)")
    ap.add_argument("--from-coarser", action="store_true",
                    help="start a resolution without a checkpoint of its own from the latest checkpoint of the "
                         "next coarser one (regridded, re-seeded to markers.per_cell): skips most of the spin-up")
    ap.add_argument("--from-grid", action="store_true",
                    help="Blankenbach models: start a resolution without a checkpoint of its own on markers that "
                         "carry the grid's own steady state at those nodes (fdmm.verification.steady_convection)")
    ap.add_argument("--average-from", nargs="+", default=None, metavar="[NODES=]TIME",
                    help='time averages from this model time to the end, e.g. "200 Myr" (all runs) or '
                         '101="760 Myr" (one resolution): means with batch-means standard errors and whether '
                         'the two finest resolutions agree within two combined errors')
    ap.add_argument("--out", default="out/convection")
    args = ap.parse_args(argv)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    cases = ([(args.model, None)] if args.model in BLANKENBACH else
             [(CONTRAST_MODELS.get(c, "convection-fk"), c) for c in args.contrasts])
    results = []
    for name, contrast in cases:
        for n in args.nodes:
            if args.report:
                r = report_case(args, name, n, contrast)
                if r is None:
                    print(f"{name} at {n} x {n} nodes: no run folder in {args.out}", file=sys.stderr)
                    continue
            else:
                print(f"running {name} at {n} x {n} nodes ...", file=sys.stderr, flush=True)
                r = run_case(args, name, n, contrast)
                print(_fmt_table([r]).splitlines()[-1], file=sys.stderr, flush=True)
            results.append(r)
    if not results:
        return 1
    stem = Path(args.out) / args.model
    with open(f"{stem}.json", "w", encoding="utf-8") as fh:
        json.dump(results, fh, indent=1)
    with open(f"{stem}.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(results[0]))
        w.writeheader()
        w.writerows(results)
    print(_fmt_table(results))
    if _fmt_averages(results):
        print("\n" + _fmt_averages(results))
    lines, ok = checks(results, args.model)
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
