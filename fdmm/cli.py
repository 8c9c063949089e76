"""The ``fdmm`` command line.

``fdmm verify [CASE ...]``
    Solve the registered verification cases (SolCx, SolKz, SolVI, ...), print the error
    table and write a velocity/pressure figure per case.
``fdmm run [MODEL]``
    Run a time-dependent model file (default: the built-in falling block).
``fdmm interpolators [--json]``
    List the registered marker <-> grid schemes.
``fdmm report [--out DIR] [--quick]``
    Run the verification matrix and write an HTML / Markdown report with its data.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from pathlib import Path

from fdmm import __version__, threads


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 3:
        raise argparse.ArgumentTypeError(f"need at least 3 nodes, got {v}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return v


def _count(least: int):
    """An argparse type: a whole number >= ``least``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < least:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {v}")
        return v
    return parse


def _format_table(results: list[dict]) -> str:
    head = f"{'case':<7} {'nx':>5} {'ny':>5}  {'field':<3} {'L1':>11} {'L2':>11} {'Linf':>11}   {'residual':>9}  {'solve s':>7}"
    lines = [head, "-" * len(head)]
    for r in results:
        for i, name in enumerate(("vx", "vy", "p")):
            e = r["errors"][name]
            prefix = f"{r['case']:<7} {r['nx']:>5} {r['ny']:>5}" if i == 0 else " " * 19
            tail = f"   {r['residual']:9.1e}  {r['timings']['solve_s']:7.2f}" if i == 0 else ""
            lines.append(f"{prefix}  {name:<3} {e['L1']:11.3e} {e['L2']:11.3e} {e['Linf']:11.3e}{tail}")
    return "\n".join(lines)


def _verify_figure(args: argparse.Namespace, case, result: dict, sol, params: dict) -> str:
    """Write the velocity / pressure figure of one ``fdmm verify`` run; returns its path."""
    from fdmm.verification.fd import exact_on_grid
    from fdmm.verification.plots import plot_verification

    exact = exact_on_grid(case, sol.grid, case.params(**params))
    exact["p"] = exact["p"] - exact["p"].mean()
    e = result["errors"]
    how = (f"{result['interpolator']}, {result['markers_per_cell']} markers per cell" if result["interpolator"]
           else f"grid-defined ({result['sampling']})")
    caption = (f"{case.name} ({case.description}), {sol.grid.nx} x {sol.grid.ny} nodes, {how}; "
               f"L1 errors vx {e['vx']['L1']:.2e}, vy {e['vy']['L1']:.2e}, p {e['p']['L1']:.2e}")
    out = Path(args.out) / f"verify_{case.name}.png"
    plot_verification(out, case.name, sol.grid, sol, exact, caption)
    return str(out)


def _cmd_verify(args: argparse.Namespace) -> int:
    from fdmm.verification import cases
    from fdmm.verification.fd import run_case

    names = args.case or cases.available()
    for n in names:
        cases.get(n)  # unknown names fail before any work
    threads.configure((args.nx - 1) * ((args.ny or args.nx) - 1))
    results = []
    for name in names:
        case = cases.get(name)
        takes_radius = "radius" in case.defaults
        params = {"radius": args.radius} if takes_radius else {}
        if args.radius is not None and not takes_radius and args.case:
            raise CLIError(f"--radius applies to {_with_param('radius')} only, not {case.name}")
        result, sol = run_case(case.name, args.nx, args.ny, backend=args.backend, sampling=args.sampling,
                               interpolator=args.interpolator, markers_per_cell=args.markers_per_cell,
                               seed=args.seed, layout=args.layout, averaging=args.averaging, **params)
        results.append(result)
        if not args.no_figures and not args.json:
            result["figure"] = _verify_figure(args, case, result, sol, params)
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 and args.case else results, indent=2))
    else:
        print(_format_table(results))
        for r in results:
            if "figure" in r:
                print(f"figure: {r['figure']}")
    return 0


def _with_param(param: str) -> str:
    """The registered cases that take parameter ``param``, comma-separated."""
    from fdmm.verification import cases

    return ", ".join(n for n in cases.available() if param in cases.get(n).defaults)


def _end_time(text: str) -> float:
    """``--end-time``: a bare number is model time (seconds, or nondimensional time); else ``"20 Myr"``."""
    from fdmm.config import parse_time

    try:
        value = float(text)
    except ValueError:
        value = parse_time(text)
    if not math.isfinite(value) or value < 0:
        raise CLIError(f"--end-time must be a finite model time >= 0, got {text!r}")
    return value


def _cmd_run(args: argparse.Namespace) -> int:
    from fdmm.config import builtin_models, load_model
    from fdmm.runner import Runner
    from fdmm.stepping import Model

    if args.list:
        for name, path in sorted(builtin_models().items()):
            desc = load_model(str(path)).model.description
            print(f"{name:<24} {desc}")
            print(f"{'':<24} {path}")
        return 0
    if args.steps is not None and args.steps < 0:
        raise CLIError(f"--steps must be a whole number >= 0, got {args.steps}")
    if args.out is not None and not args.out.strip():
        raise CLIError("--out must name a folder")
    if args.refill is not None and (args.restart is None or args.refill < 1):
        raise CLIError(f"--refill must be a whole number >= 1, got {args.refill}" if args.restart is not None
                       else "--refill applies to a restart on another grid (--restart with a new domain)")
    end_time = _end_time(args.end_time) if args.end_time is not None else None
    if args.restart is not None:
        if not args.restart.strip():
            raise CLIError("--restart must name a checkpoint file (checkpoint_<step>.npz)")
        if args.model:
            raise CLIError("give either MODEL or --restart, not both (a checkpoint carries its model)")
        _check_restart(args.restart, args.set, args.refill)
        runner = Runner.from_checkpoint(args.restart, args.out, args.set, refill_to=args.refill,
                                        overwrite=args.overwrite)
        if runner.regrid_report is not None:
            g, lo = runner.model.grid, runner.model.min_per_cell
            filled = f"filled to {args.refill} a cell once; " if args.refill is not None else ""
            print(f"restart on a new grid ({g.nx} x {g.ny} nodes): population control added "
                  f"{runner.regrid_report.added} and removed {runner.regrid_report.removed} markers "
                  f"({filled}markers.min_per_cell = {lo} from here on)")
    else:
        cfg = load_model(args.model or "falling-block", overrides=args.set or None)
        out = args.out or cfg.output.directory or "out"
        runner = Runner(Model(cfg), out, overwrite=args.overwrite)
    summary = runner.run(steps=args.steps, end_time=end_time, quiet=args.quiet)
    m = runner.model
    units = m.config.units
    scale, unit = (units.time_scale, f" {units.time}") if units.si else (1.0, "")
    state = "interrupted" if summary.interrupted else "finished"
    pvd = "fields.pvd / markers.pvd" + (" / surface.pvd" if m.free_surface is not None else "")
    print(f"{m.config.model.name}: {state} at step {summary.steps}, t = {summary.time / scale:.6g}{unit} "
          f"({summary.reason}); output in {summary.out}/ (open {pvd} in ParaView); "
          f"checkpoint {summary.last_checkpoint.name if summary.last_checkpoint else '-'}")
    share = summary.output_s / summary.wall_s if summary.wall_s > 0 else 0.0
    print(f"run {summary.wall_s:.2f} s, of which outputs {summary.output_s:.2f} s ({share:.0%}; the background "
          f"writer took {summary.writer_s:.2f} s beside the steps); Stokes solver {m.stokes.linear.name}; "
          f"{m.threads.describe()}")
    return 128 + (summary.signal or signal.SIGINT) if summary.interrupted else 0  # 130 Ctrl-C, 143 SIGTERM


def _check_restart(path: str, overrides: list[str], refill: int | None = None) -> None:
    """Refuse a restart whose model (with ``--set``) needs a marker temperature the checkpoint lacks.

    A checkpoint of a model without temperature has markers that have moved since t = 0; the
    model's initial temperature describes t = 0, so giving it to the moved markers would be a
    temperature that no run ever had. Such a model is started anew instead. A ``--refill`` on
    the checkpoint's own grid is refused too: such a restart is never refilled (it continues bit
    for bit).
    """
    from fdmm.checkpoint import checkpoint_model
    from fdmm.config import ConfigError, load_model
    from fdmm.materials import MaterialTable

    toml, fields = checkpoint_model(path)
    try:
        cfg = load_model(toml, overrides=overrides or None)
    except ConfigError as exc:
        raise ConfigError(exc.errors, f"of checkpoint {path!r}") from None
    if refill is not None and cfg.domain == load_model(toml).domain:
        raise CLIError(f"--refill {refill}: the restart is on the checkpoint's own grid, which is never refilled "
                       "(it continues bit for bit); --refill goes with a new domain (--set domain.nx=...)")
    needs = bool(cfg.physics.energy) or MaterialTable.from_config(cfg).needs_temperature()
    if needs and "T" not in fields:
        why = "physics.energy = true" if cfg.physics.energy else "a temperature-dependent material law"
        raise CLIError(f"checkpoint {path!r} is of a model without temperature (its markers carry no T), and "
                       f"{why} needs one: the model's initial temperature holds at t = 0, not for markers "
                       f"that have moved since; start a new run with the setting instead of restarting")


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    from fdmm.verification import fe
    from fdmm.verification.crosscheck import crosscheck

    ok, reason = fe.available(args.fe)
    if not ok:
        raise CLIError(f"finite-element backend {args.fe!r} is not available: {reason}")
    from fdmm.verification import cases

    params = {"radius": args.radius} if args.radius is not None else {}
    if args.radius is not None and "radius" not in cases.get(args.case).defaults:
        raise CLIError(f"--radius applies to {_with_param('radius')} only, not {args.case}")
    r = crosscheck(args.case, args.fe, args.nx, args.ne, None if not args.non_conforming else False, **params)
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"{r['case']}: FD {r['nx']} x {r['nx']} nodes vs FE Q2P-1 ({r['fe']}) {r['ne']} x {r['ne']} cells"
          f" ({'conforming' if r['conforming'] else 'non-conforming'} mesh)")
    print(f"{'':<12} {'field':<5} {'L1':>11} {'L2':>11} {'Linf':>11}")
    for label, key in (("FE-analytic", "errors"), ("FD-analytic", "fd_errors"), ("FD-FE", "fd_vs_fe")):
        for i, f in enumerate(("vx", "vy", "p")):
            e = r[key][f]
            print(f"{label if i == 0 else '':<12} {f:<5} {e['L1']:11.3e} {e['L2']:11.3e} {e['Linf']:11.3e}")
    return 0


def _cmd_interpolators(args: argparse.Namespace) -> int:
    from fdmm import interpolators

    info = interpolators.describe()
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        width = max(len(d["name"]) for d in info)
        for d in info:
            print(f"{d['name']:<{width}}  {d['description']}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    import time

    from fdmm.verification.report import config as vr
    from fdmm.verification.report.compute import compute
    from fdmm.verification.report.figures import make_figures
    from fdmm.verification.report.render import write_index
    from fdmm.verification.report.storage import write_data

    overrides = {}
    if args.resolutions:
        overrides["resolutions"] = tuple(args.resolutions)
    if args.interpolators:
        overrides["interpolators"] = tuple(args.interpolators)
    if args.cases:
        vr.case_variants(args.cases)  # unknown names fail before any work
        overrides["cases"] = tuple(args.cases)
    if args.markers_per_cell is not None:
        overrides["markers_per_cell"] = args.markers_per_cell
    if args.fe is not None:
        overrides["fe_backends"] = tuple(b for b in args.fe if b != "none")
    cfg = vr.ReportConfig.quick(**overrides) if args.quick else vr.ReportConfig.full(**overrides)
    out = Path(args.out)
    t0 = time.perf_counter()
    print(f"fdmm report ({cfg.label}): resolutions {', '.join(map(str, cfg.resolutions))}; output in {out}/",
          flush=True)
    data = compute(cfg, progress=lambda msg: print(msg, flush=True))
    figures = make_figures(data, out)
    data.numbers["timings"]["report (total)"] = time.perf_counter() - t0
    html_path, md_path = write_index(data, figures, out)
    write_data(data, out)
    failures = data.failures
    print(f"wrote {html_path} and {md_path} ({len(figures)} figures, data in {out / 'data'}/) "
          f"in {time.perf_counter() - t0:.1f} s; {len(failures)} failure(s)")
    for f in failures:
        print(f"  FAILED [{f['part']}] {f['what']}: {f['error']}", file=sys.stderr)
    return 1 if failures else 0


def _add_verify(sub) -> None:
    from fdmm.verification import cases

    v = sub.add_parser("verify", help="solve the analytic benchmarks and report errors",
                       description="Solve the registered verification cases on the staggered grid and compare "
                       "with their analytic solutions (errors at each variable's own staggered points).")
    v.add_argument("case", nargs="*", help=f"{', '.join(cases.available())} (default: all)")
    v.add_argument("--nx", type=_positive_int, default=101, help="basic nodes in x (default 101)")
    v.add_argument("--ny", type=_positive_int, default=None, help="basic nodes in y (default: nx)")
    v.add_argument("--radius", type=_positive_float, default=None,
                   help=f"inclusion radius of the cases that have one ({_with_param('radius')})")
    v.add_argument("--sampling", default="harmonic", choices=["harmonic", "arithmetic", "geometric", "point"],
                   help="how viscosity is put on the grid: control-volume mean (default harmonic) or point values")
    v.add_argument("--interpolator", default=None,
                   help="carry the properties on markers and move them to the grid with this scheme, NAME or "
                   "NAME:key=value,... (see fdmm interpolators; e.g. mic:stencil=1-cell,weighting=quadrant); "
                   "default: define them directly on the grid")
    v.add_argument("--markers-per-cell", type=_count(1), default=16, help="markers in each cell, in total (default 16)")
    v.add_argument("--seed", type=_count(0), default=0, help="marker seeding seed (default 0)")
    v.add_argument("--layout", default="random", choices=["regular", "jittered", "random"],
                   help="marker layout (default random)")
    v.add_argument("--averaging", default="harmonic", choices=["arithmetic", "harmonic", "geometric"],
                   help="viscosity averaging from markers (default harmonic)")
    v.add_argument("--backend", default="auto", help="linear solver backend (default: fastest installed)")
    _add_threads(v)
    v.add_argument("--json", action="store_true", help="print one JSON object (a list for several cases)")
    v.add_argument("--out", default="out", help="folder for the figures (default: out)")
    v.add_argument("--no-figures", action="store_true", help="do not write figures")
    v.set_defaults(func=_cmd_verify)


def _add_run(sub) -> None:
    r = sub.add_parser("run", help="run a time-dependent model from a model file",
                       description="Run a model file (default: the built-in falling block). Outputs: ParaView "
                       "files, PNG snapshots, diagnostics.csv and checkpoints in --out.")
    r.add_argument("model", nargs="?", help="a model file or a built-in model name (see --list)")
    r.add_argument("--out", default=None, help="output folder (default: out)")
    r.add_argument("--steps", type=int, default=None,
                   help="take this many steps now (on a restart: this many more), instead of the model's time.steps")
    r.add_argument("--end-time", default=None,
                   help="stop at this model time: '20 Myr', or a bare number in model time units "
                        "(seconds in SI, nondimensional time in Rayleigh-number models)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a model-file value, e.g. --set domain.nx=101 (repeatable)")
    r.add_argument("--restart", default=None, metavar="CHECKPOINT",
                   help="continue from a checkpoint file (with --set, also on another grid: docs/running.md)")
    r.add_argument("--refill", type=int, default=None, metavar="N",
                   help="on a restart on another grid: fill every cell to N markers once before the first step "
                        "(default markers.min_per_cell); later steps keep the model's limits")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--overwrite", action="store_true",
                   help="replace another run's outputs in the output folder (default: refuse the folder)")
    r.add_argument("--list", action="store_true", help="list the built-in models and exit")
    _add_threads(r)
    r.set_defaults(func=_cmd_run)


def _add_threads(parser) -> None:
    parser.add_argument("--threads", type=_count(1), default=None,
                        help="threads of the marker kernels and the solver (default: 1 on small grids, else one "
                             "per core; FDMM_THREADS sets it too; docs/performance.md)")


def _add_crosscheck(sub) -> None:
    from fdmm.verification import cases, fe

    c = sub.add_parser("crosscheck", help="compare FD with an independent finite-element solution",
                       description="Solve a benchmark with the FD solver and with a Q2P-1 finite-element solver "
                       "(scikit-fem, or DOLFINx through Debian's system Python) and report both against the "
                       "analytic solution and against each other at the FD points.")
    c.add_argument("case", choices=[n for n in cases.available() if cases.get(n).fe is not None])
    c.add_argument("--fe", choices=list(fe.BACKENDS), default="skfem")
    c.add_argument("--nx", type=_positive_int, default=101, help="FD basic nodes per side (default 101)")
    c.add_argument("--ne", type=int, default=None, help="FE cells per side (default (nx - 1) / 2)")
    c.add_argument("--radius", type=_positive_float, default=None, help="inclusion radius (SolVI)")
    c.add_argument("--non-conforming", action="store_true", help="do not fit the FE mesh to the interface")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=_cmd_crosscheck)


def _add_report(sub) -> None:
    from fdmm.verification import fe
    from fdmm.verification.report.config import case_variants

    rp = sub.add_parser("report", help="run the verification matrix and write an HTML/Markdown report",
                        description="Run every verification case x interpolator x resolution (and the "
                        "finite-element solvers, the falling block's first step, a thermal model if one is "
                        "shipped); store the numbers as CSV/JSON and write DIR/index.html and DIR/index.md "
                        "with tables, error maps and profiles (docs/report.md).")
    rp.add_argument("--out", default="report", help="report folder (default: report)")
    rp.add_argument("--quick", action="store_true",
                    help="coarse matrix for CI (21/41/81 nodes, mic, sph-cubic, mls, 9 markers per cell; "
                    "a few minutes at most on two cores)")
    rp.add_argument("--resolutions", type=_positive_int, nargs="+", default=None,
                    help="FD nodes per side (default: 51 101 201; --quick: 21 41 81)")
    rp.add_argument("--interpolators", nargs="+", default=None, metavar="SCHEME",
                    help="marker schemes, NAME or NAME:key=value[,key=value] (default: every registered "
                    "scheme; --quick: mic sph-cubic mls)")
    rp.add_argument("--cases", nargs="+", default=None, metavar="CASE",
                    help=f"case variants or registry names (default: all: {' '.join(v.key for v in case_variants())})")
    rp.add_argument("--markers-per-cell", type=_count(1), default=None,
                    help="markers per cell (default 25, about 1 million at 201 nodes; --quick: 9)")
    rp.add_argument("--fe", nargs="+", default=None, choices=[*fe.BACKENDS, "none"],
                    help="finite-element backends (default: skfem fenicsx, each where available; none: skip FE)")
    rp.set_defaults(func=_cmd_report)


def _add_interpolators(sub) -> None:
    i = sub.add_parser("interpolators", help="list the marker <-> grid interpolation schemes")
    i.add_argument("--json", action="store_true", help="name, description and default parameters as JSON")
    i.set_defaults(func=_cmd_interpolators)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``fdmm`` command.

    Returns
    -------
    argparse.ArgumentParser
        One sub-command parser per command; case choices come from the case registry.
    """
    parser = argparse.ArgumentParser(prog="fdmm", description="Hybrid finite-difference / meshless-marker "
                                     "geodynamic modelling")
    parser.add_argument("--version", action="version", version=f"fdmm {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of a failure")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in (_add_verify, _add_run, _add_crosscheck, _add_report, _add_interpolators):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``fdmm`` console script.

    Under ``mpiexec -n N`` rank 0 runs the command and the other ranks serve its distributed
    solves (:func:`fdmm.parallel.run`).
    """
    from fdmm import parallel
    from fdmm.linalg import petsc_ranks

    return parallel.run(lambda: _main(argv), prepare=petsc_ranks.initialise)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        threads.request(getattr(args, "threads", None))
        if args.command == "run":  # every field and solution is checked for non-finite values, which raise
            with _np_errstate():
                return args.func(args)
        return args.func(args)
    except BrokenPipeError:  # output piped into a reader that stopped early (``fdmm run --list | head``)
        sys.stderr.close()  # nothing more can be said; keep Python from reporting the closed pipe at exit
        return 1
    except (CLIError, ValueError, RuntimeError, OSError, MemoryError, ArithmeticError) as exc:
        if args.debug:
            raise
        print(f"fdmm: {_describe_failure(exc)}", file=sys.stderr)
        return 2 if isinstance(exc, (CLIError, ValueError)) else 1


def _np_errstate():
    """numpy's floating-point warnings off: a run's checks turn a non-finite value into one error line."""
    import numpy as np

    return np.errstate(all="ignore")


def _describe_failure(exc: Exception) -> str:
    """One line for a failure: input errors name the field and the allowed values, solver failures say why,
    file-system errors name the path."""
    if isinstance(exc, (CLIError, ValueError)):
        return f"error: {exc}"
    if isinstance(exc, MemoryError):
        return (f"error: out of memory ({exc or 'an allocation failed'}); use a coarser grid or fewer markers "
                f"per cell (run again with --debug for the traceback)")
    if isinstance(exc, OSError):
        where = f": {exc.filename}" if exc.filename else ""
        return f"error: {exc.strerror or exc}{where} (run again with --debug for the traceback)"
    if isinstance(exc, ArithmeticError):
        return f"solver error: a computation failed ({exc.args[-1] if exc.args else type(exc).__name__}); is an input " \
               f"far outside its usual range? (run again with --debug for the traceback)"
    return f"solver error: {exc}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
