"""The verification report's runner: computes every number and stores it as CSV / JSON.

``fdmm report`` (see ``docs/report.md``) runs the matrix

* every verification case in :data:`verification.cases.CASES` (each parameter set of
  :data:`CASE_VARIANTS`, e.g. SolVI with R = 0.2 and R = 0.5),
* x every marker <-> grid scheme (or a chosen subset), plus the grid-defined references
  (viscosity sampled directly on the grid: control-volume ``harmonic`` mean and ``point``
  values),
* x the FD resolutions,

and the Q2P-1 finite-element solvers of :mod:`verification.fe` on matching meshes, then the
time-dependent checks: the falling block's first Courant step with two interpolators and,
where the package ships a thermal model, a few steps of it.

Data flow::

    compute(ReportConfig) -> ReportData      (numbers: JSON-able dict; arrays: fields for figures)
    write_data(ReportData, out)              (CSV + report.json, atomic writes)
    verification.report_figures.make_figures (PNG)
    verification.report_html.write_index     (index.html + index.md)

Nothing here plots, prints or formats HTML. A computation that fails (raises, or gives a
non-finite error) is recorded in ``numbers["failures"]`` with its message and left out of
the tables; the report shows the failures in their own section.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from fdmm.io import write_json, write_text

#: Velocity and pressure, in table order.
FIELDS: tuple[str, ...] = ("vx", "vy", "p")
#: Error norms, in table order (L1 = mean absolute error, L2 = RMS, Linf = maximum).
NORMS: tuple[str, ...] = ("L1", "L2", "Linf")
#: Grid location of each field on the staggered grid.
LOCATIONS: dict[str, str] = {"vx": "vx", "vy": "vy", "p": "centres"}

#: Extra parameter sets reported for a registry case. A case of
#: :data:`verification.cases.CASES` that is not listed here is reported once, with its
#: defaults; one that is listed is reported once per parameter set.
CASE_VARIANTS: dict[str, tuple[dict, ...]] = {
    "solvi": ({"radius": 0.2}, {"radius": 0.5}),
}

#: Display names of the cases (a case missing here is shown under its registry name).
CASE_TITLES: dict[str, str] = {"solcx": "SolCx", "solkz": "SolKz", "solvi": "SolVI"}

#: Profile line per case: ``("y", c)`` is the horizontal line ``y = c``, ``("x", c)`` the
#: vertical line ``x = c``. SolCx: ``y = 0.25`` crosses the step at ``x = 0.5`` where all
#: three fields are non-zero (at ``y = 0.5`` ``vx`` and ``p`` vanish identically); SolKz:
#: ``x = 0.25`` runs up through the exponential viscosity; SolVI: the x axis through the
#: inclusion. A case missing here gets the horizontal line through the middle of its domain.
PROFILE_LINES: dict[str, tuple[str, float]] = {"solcx": ("y", 0.25), "solkz": ("x", 0.25), "solvi": ("y", 0.0)}

#: Built-in thermal models the report runs for a few steps, if the package ships one.
THERMAL_MODELS: tuple[str, ...] = ("convection-fk", "falling-block-thermal")
#: Built-in models of the falling-block time-step check (paper Section 4.1).
FALLING_BLOCK_MODELS: tuple[str, ...] = ("falling-block", "falling-block-1e27")

YEAR = 365.25 * 24 * 3600.0


# --------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class ReportConfig:
    """What the report runs.

    Attributes
    ----------
    label : str
        ``"quick"`` or ``"full"`` (shown in the report).
    resolutions : tuple of int
        FD basic nodes per side (the same in x and y).
    interpolators : tuple of str or None
        Marker schemes, ``NAME`` or ``NAME:key=value[,key=value]`` (interpolator
        parameters); ``None``: every registered scheme (``interpolators.available()``).
    samplings : tuple of str
        Grid-defined references (:func:`verification.cases.grid_materials`).
    markers_per_cell, layout, averaging, seed
        Marker set-up of the marker-carried runs (the same markers for every scheme at a
        given resolution).
    fe_backends : tuple of str
        Finite-element backends; one that is not available here is skipped with a note.
    fe_resolutions : tuple of int or None
        FE cells per side; default ``(nx - 1) // 2`` for each FD resolution (the same
        number of velocity nodes; SolCx's conforming mesh needs an even ``n``, so odd ones
        are raised by one).
    map_schemes : tuple of str
        Marker schemes drawn as FD error maps and profiles besides the grid-defined
        (harmonic) solution (those not in ``interpolators`` are skipped).
    map_points : int
        FE maps: the FE solution is sampled at the centres of a ``map_points`` squared lattice.
    profile_points : int
        Points along each profile line for the FE and analytic curves.
    cases : tuple of str or None
        Variant keys (:func:`case_variants`) to run; ``None``: all.
    falling_block_sizes, falling_block_schemes, falling_block_per_cell, falling_block_averaging
        The falling-block first-step check.
    thermal_steps : int
        Steps of the thermal model (0: skip).
    thermal_max_nodes : int or None
        Cap on the thermal model's nodes per side (``None``: the model file's resolution).
    """

    label: str = "full"
    resolutions: tuple[int, ...] = (51, 101, 201)
    interpolators: tuple[str, ...] | None = None
    samplings: tuple[str, ...] = ("harmonic", "point")
    markers_per_cell: int = 25
    layout: str = "random"
    averaging: str = "harmonic"
    seed: int = 0
    fe_backends: tuple[str, ...] = ("skfem", "fenicsx")
    fe_resolutions: tuple[int, ...] | None = None
    map_schemes: tuple[str, ...] = ("mic", "sph-cubic")
    map_points: int = 120
    profile_points: int = 401
    cases: tuple[str, ...] | None = None
    falling_block_sizes: tuple[int, ...] = (51, 101, 201)
    falling_block_schemes: tuple[str, ...] = ("mic", "sph-cubic")
    falling_block_per_cell: int = 16
    falling_block_averaging: str = "arithmetic"
    thermal_steps: int = 10
    thermal_max_nodes: int | None = None

    @classmethod
    def quick(cls, **overrides) -> "ReportConfig":
        """The ``--quick`` matrix (CI): 21/41/81 nodes, mic, sph-cubic and mls, 9 markers per cell,
        every case, FE at 10/20/40 cells, the falling block at 51 nodes, 3 thermal steps at <= 41 nodes."""
        base = dict(label="quick", resolutions=(21, 41, 81), interpolators=("mic", "sph-cubic", "mls"),
                    markers_per_cell=9, map_points=80, profile_points=201, falling_block_sizes=(51,),
                    thermal_steps=3, thermal_max_nodes=41)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def full(cls, **overrides) -> "ReportConfig":
        """The full matrix: 51/101/201 nodes (about 1 million markers at 201), every scheme."""
        return cls(**overrides)

    def to_dict(self) -> dict:
        """The configuration as a JSON-able dict."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


@dataclass(frozen=True)
class CaseVariant:
    """One reported parameter set of a registry case.

    Attributes
    ----------
    key : str
        File-name-safe identifier, e.g. ``"solvi-R0.2"``.
    case : str
        Registry name (:data:`verification.cases.CASES`).
    label : str
        Display name, e.g. ``"SolVI R = 0.2"``.
    params : dict
        The parameters that differ from the case's defaults.
    """

    key: str
    case: str
    label: str
    params: dict


_PARAM_SYMBOLS = {"radius": "R"}


def case_variants(names: Iterable[str] | None = None) -> list[CaseVariant]:
    """Every reported case variant, in registry order.

    Parameters
    ----------
    names : iterable of str, optional
        Keep only these variant keys (or registry names: all their variants).

    Returns
    -------
    list of CaseVariant
    """
    from fdmm.verification.cases import CASES

    out = []
    for name in CASES:
        title = CASE_TITLES.get(name, name)
        for params in CASE_VARIANTS.get(name, ({},)):
            if params:
                tag = "-".join(f"{_PARAM_SYMBOLS.get(k, k)}{v:g}" if isinstance(v, float) else f"{k}{v}"
                               for k, v in params.items())
                text = ", ".join(f"{_PARAM_SYMBOLS.get(k, k)} = {v:g}" if isinstance(v, (int, float))
                                 else f"{k} = {v}" for k, v in params.items())
                out.append(CaseVariant(f"{name}-{tag}", name, f"{title} {text}", dict(params)))
            else:
                out.append(CaseVariant(name, name, title, {}))
    if names is not None:
        wanted = set(names)
        known = {v.key for v in out} | {v.case for v in out}
        unknown = wanted - known
        if unknown:
            raise ValueError(f"unknown report case(s) {sorted(unknown)}; allowed: {', '.join(sorted(known))}")
        out = [v for v in out if v.key in wanted or v.case in wanted]
    return out


def parse_scheme(spec: str) -> tuple[str, dict]:
    """Split ``NAME`` or ``NAME:key=value[,key=value]`` into the name and its parameters.

    Parameters
    ----------
    spec : str
        A scheme specification, e.g. ``"mic:stencil=1-cell"``.

    Returns
    -------
    name : str
    params : dict
        Values converted to int or float where they parse as such.

    Raises
    ------
    ValueError
        A parameter that is not ``key=value``.
    """
    name, _, rest = spec.partition(":")
    params: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"interpolator parameter {item!r} in {spec!r} is not key=value")
        for conv in (int, float):
            try:
                params[key.strip()] = conv(value)
                break
            except ValueError:
                continue
        else:
            params[key.strip()] = value.strip()
    return name.strip(), params


def scheme_label(kind: str, scheme: str) -> str:
    """Row label of a FD run.

    Parameters
    ----------
    kind : {"grid", "markers"}
    scheme : str
        Sampling (grid) or scheme specification (markers).

    Returns
    -------
    str
        ``"grid-defined (harmonic)"``, ``"grid-defined (point)"``, ... or the scheme spec.
    """
    return f"grid-defined ({scheme})" if kind == "grid" else scheme


# --------------------------------------------------------------------------- results
@dataclass
class ReportData:
    """Everything :func:`compute` produced.

    Attributes
    ----------
    numbers : dict
        JSON-able: ``config``, ``meta``, ``cases`` (per variant: ``fd``, ``fd_orders``, ``fe``,
        ``fe_orders``, ``fd_vs_fe``, ``profile_line``, ``notes``), ``falling_block``,
        ``thermal`` (``models``: one entry per thermal model run, ``skipped``, ``missing``),
        ``failures``, ``notes``, ``timings``.
    arrays : dict
        Fields for the figures (not stored): per variant key ``maps`` (list of FD / FE map
        records) and ``profile`` (curves); ``thermal`` (per model: initial and final temperature).
    """

    numbers: dict
    arrays: dict = field(default_factory=dict)

    @property
    def failures(self) -> list[dict]:
        """The recorded failures (``part``, ``what``, ``error``)."""
        return self.numbers["failures"]


class _Recorder:
    """Collects failures and per-part wall times while the report runs."""

    def __init__(self, progress: Callable[[str], None] | None):
        self.failures: list[dict] = []
        self.timings: dict[str, float] = {}
        self.progress = progress or (lambda msg: None)

    def fail(self, part: str, what: str, exc: BaseException) -> None:
        text = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        self.failures.append({"part": part, "what": what, "error": text, "traceback": "".join(tb[-3:])})
        self.progress(f"  FAILED {part} {what}: {text}")


def _check_errors(errors: dict, what: str) -> dict:
    """Return ``errors`` as plain floats; raise ``FloatingPointError`` if any norm is not finite."""
    out = {f: {n: float(errors[f][n]) for n in NORMS} for f in FIELDS}
    bad = [f"{f} {n} = {out[f][n]}" for f in FIELDS for n in NORMS if not np.isfinite(out[f][n])]
    if bad:
        raise FloatingPointError(f"{what}: non-finite error norm(s): {', '.join(bad)}")
    return out


def fitted_orders(hs: list[float], errors: list[dict]) -> dict:
    """Observed orders: the least-squares slope of ``log(error)`` against ``log(h)`` per field and norm.

    Parameters
    ----------
    hs : list of float
        Mesh spacings.
    errors : list of dict
        ``{field: {norm: error}}`` for each spacing.

    Returns
    -------
    dict
        ``{field: {norm: order}}``.

    Raises
    ------
    FloatingPointError
        Fewer than two spacings, or an error that is zero or not finite (no slope).
    """
    if len(hs) < 2:
        raise FloatingPointError("an observed order needs at least two resolutions")
    lh = np.log(np.asarray(hs, dtype=float))
    out = {}
    for f in FIELDS:
        out[f] = {}
        for n in NORMS:
            e = np.array([err[f][n] for err in errors], dtype=float)
            if not np.all(np.isfinite(e)) or np.any(e <= 0):
                raise FloatingPointError(f"{f} {n}: errors {e.tolist()} have no log-log slope")
            out[f][n] = float(np.polyfit(lh, np.log(e), 1)[0])
    return out


# --------------------------------------------------------------------------- metadata
def _git(args: list[str], cwd: Path) -> str | None:
    try:
        r = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def run_metadata() -> dict:
    """Package versions, git commit, machine and Python of this run.

    Returns
    -------
    dict
        ``versions`` (numpy, scipy, numba, scikit-fem, matplotlib, fdmm, pypardiso where
        installed), ``git`` (``commit``, ``dirty``; ``None`` without git), ``machine``
        (platform, processor, CPU count, numba threads), ``python``, ``started`` (UTC, ISO 8601).
    """
    from importlib import metadata

    versions = {}
    for dist in ("numpy", "scipy", "numba", "scikit-fem", "matplotlib", "fdmm", "pypardiso"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    root = Path(__file__).resolve().parents[1]
    commit = _git(["rev-parse", "HEAD"], root)
    git = None
    if commit:
        status = _git(["status", "--porcelain", "--untracked-files=no"], root)
        git = {"commit": commit, "dirty": bool(status) if status is not None else None}
    try:
        import numba

        threads = int(numba.get_num_threads())
    except Exception:  # noqa: BLE001 -- metadata must never stop the report
        threads = None
    return {
        "versions": versions,
        "git": git,
        "machine": {"platform": platform.platform(), "machine": platform.machine(),
                    "processor": platform.processor() or None, "cpu_count": os.cpu_count(),
                    "numba_threads": threads},
        "python": sys.version.split()[0],
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


# --------------------------------------------------------------------------- FD part
def _exact_on_grid(case, grid, params) -> dict:
    out = {}
    for f, loc in LOCATIONS.items():
        X, Y = grid.coords(loc)
        out[f] = np.asarray(np.broadcast_to(case.exact(X, Y, **params)[f], X.shape), dtype=float)
    return out


def _fd_runs(variant: CaseVariant, cfg: ReportConfig, schemes: list[str], rec: _Recorder) -> tuple[list, dict]:
    """Every FD run of one variant; returns the records and the finest-resolution solutions to keep."""
    from fdmm.verification.cases import get_case, marker_materials, run_case

    case = get_case(variant.case)
    params = case.params(**variant.params)
    finest = max(cfg.resolutions)
    keep_schemes = {"grid:harmonic"} | {f"markers:{s}" for s in cfg.map_schemes}
    records, kept = [], {}
    runs = [("grid", s) for s in cfg.samplings] + [("markers", s) for s in schemes]
    for nx in cfg.resolutions:
        for kind, scheme in runs:
            what = f"{variant.label}, {scheme_label(kind, scheme)}, {nx} x {nx} nodes"
            try:
                t0 = time.perf_counter()
                info = None
                if kind == "grid":
                    res, sol = run_case(case.name, nx, sampling=scheme, **params)
                else:
                    name, iparams = parse_scheme(scheme)
                    grid = case.grid(nx)
                    mat, info = marker_materials(case, grid, name, cfg.markers_per_cell, cfg.seed, cfg.layout,
                                                 cfg.averaging, interpolator_params=iparams or None, **params)
                    res, sol = run_case(case.name, nx, materials=mat, **params)
                    res["timings"]["materials_s"] = info["seed_s"] + info["to_grid_s"]
                wall = time.perf_counter() - t0
                errors = _check_errors(res["errors"], what)
                if not np.isfinite(res["residual"]):
                    raise FloatingPointError(f"{what}: non-finite solver residual")
                records.append({
                    "variant": variant.key, "case": case.name, "kind": kind, "scheme": scheme,
                    "label": scheme_label(kind, scheme), "nx": int(res["nx"]), "ny": int(res["ny"]),
                    "h": float(sol.grid.dx),
                    "markers_per_cell": cfg.markers_per_cell if kind == "markers" else None,
                    "markers": int(info["markers"]) if info else None,
                    "errors": errors, "residual": float(res["residual"]), "backend": res["backend"],
                    "timings": {**{k: float(v) for k, v in res["timings"].items()}, "wall_s": wall},
                })
                key = f"{kind}:{scheme}"
                if nx == finest and key in keep_schemes:
                    kept[key] = sol
            except Exception as exc:  # noqa: BLE001 -- recorded and shown in the report
                rec.fail("fd", what, exc)
    return records, kept


def _orders_of(records: list, group_keys: tuple[str, ...], res_key: str, h_of: Callable[[dict], float],
               rec: _Recorder, part: str, label_of: Callable[[dict], str]) -> list:
    groups: dict[tuple, list] = {}
    for r in records:
        groups.setdefault(tuple(r[k] for k in group_keys), []).append(r)
    out = []
    for key, rows in groups.items():
        rows = sorted(rows, key=lambda r: r[res_key])
        what = f"{rows[0]['variant']}, {label_of(rows[0])}, observed orders"
        try:
            orders = fitted_orders([h_of(r) for r in rows], [r["errors"] for r in rows])
        except Exception as exc:  # noqa: BLE001
            rec.fail(part, what, exc)
            continue
        out.append({**dict(zip(group_keys, key)), "label": label_of(rows[0]),
                    "resolutions": [int(r[res_key]) for r in rows], "orders": orders})
    return out


# --------------------------------------------------------------------------- FE part
def fe_resolutions(cfg: ReportConfig, fe_case) -> list[int]:
    """FE cells per side for one case.

    Parameters
    ----------
    cfg : ReportConfig
    fe_case : verification.fe.meshes.FECase

    Returns
    -------
    list of int
        :attr:`ReportConfig.fe_resolutions`, or ``(nx - 1) // 2`` per FD resolution (the same
        number of velocity nodes); with a vertical interface (SolCx on its conforming mesh, step
        at ``x = 0.5``) odd values are raised by one.
    """
    ns = list(cfg.fe_resolutions) if cfg.fe_resolutions else [max((nx - 1) // 2, 2) for nx in cfg.resolutions]
    if fe_case.interface == "vertical":
        ns = [n + (n % 2) for n in ns]
    return sorted(set(ns))


def _lattice(domain, m: int) -> tuple[np.ndarray, np.ndarray]:
    x0, x1, y0, y1 = domain
    return (x0 + (np.arange(m) + 0.5) * (x1 - x0) / m, y0 + (np.arange(m) + 0.5) * (y1 - y0) / m)


def _profile_geometry(case, grid, npts: int) -> dict:
    """Per field, the FD row / column nearest the case's profile line and a fine sampling of it."""
    x0, x1, y0, y1 = case.domain
    axis, c = PROFILE_LINES.get(case.name, ("y", 0.5 * (y0 + y1)))
    geo = {"axis": axis, "value": float(c), "fields": {}}
    for f, loc in LOCATIONS.items():
        xa, ya = grid.axes(loc)
        across = ya if axis == "y" else xa
        idx = int(np.argmin(np.abs(across - c)))
        at = float(across[idx])
        s = np.linspace(x0, x1, npts) if axis == "y" else np.linspace(y0, y1, npts)
        px, py = (s, np.full_like(s, at)) if axis == "y" else (np.full_like(s, at), s)
        geo["fields"][f] = {"index": idx, "at": at, "s": s, "x": px, "y": py}
    return geo


def _domain_mean(case, params, m: int = 400) -> float:
    """Domain mean of the analytic pressure (midpoint rule on an ``m`` x ``m`` lattice)."""
    xs, ys = _lattice(case.domain, m)
    X, Y = np.meshgrid(xs, ys)
    return float(np.mean(case.exact(X, Y, **params)["p"]))


def _fe_runs(variant: CaseVariant, cfg: ReportConfig, backends: list[str], fd_sols: dict, rec: _Recorder) -> dict:
    """FE runs of one variant at every FE resolution; at the finest, sampled at the FD points,
    on the map lattice and along the profile lines."""
    from fdmm.verification import fe
    from fdmm.verification.cases import error_norms, get_case

    case = get_case(variant.case)
    params = case.params(**variant.params)
    out = {"fe": [], "fd_vs_fe": [], "maps": [], "profiles": {}, "notes": []}
    try:
        fe_case = fe.get_case(case.name)
    except ValueError:
        out["notes"].append(f"no finite-element counterpart of case {case.name!r}: FE part skipped")
        return out
    conforming = fe_case.interface is not None
    ns = fe_resolutions(cfg, fe_case)
    finest_nx = max(cfg.resolutions)
    grid = case.grid(finest_nx)
    # Points for the finest FE solution: FD staggered points, map lattice, profile lines.
    blocks: list[tuple[str, np.ndarray, np.ndarray]] = []
    for f, loc in LOCATIONS.items():
        X, Y = grid.coords(loc)
        blocks.append((f"fd:{f}", X.ravel(), Y.ravel()))
    lx, ly = _lattice(case.domain, cfg.map_points)
    LX, LY = np.meshgrid(lx, ly)
    blocks.append(("map", LX.ravel(), LY.ravel()))
    geo = _profile_geometry(case, grid, cfg.profile_points)
    for f, g in geo["fields"].items():
        blocks.append((f"profile:{f}", g["x"], g["y"]))
    xs = np.concatenate([b[1] for b in blocks])
    ys = np.concatenate([b[2] for b in blocks])
    point_values = {}
    for backend in backends:
        for n in ns:
            what = f"{variant.label}, FE {backend}, {n} x {n} cells"
            try:
                t0 = time.perf_counter()
                pts = (xs, ys) if n == ns[-1] else None
                r = fe.solve(backend, case.name, n, conforming=conforming, points=pts, **params)
                wall = time.perf_counter() - t0
                errors = _check_errors(r["errors"], what)
                x0, x1 = case.domain[:2]
                out["fe"].append({
                    "variant": variant.key, "case": case.name, "backend": backend, "n": int(n),
                    "conforming": bool(conforming), "h_nodes": float((x1 - x0) / (2 * n)),
                    "ndofs": int(r["ndofs"]), "errors": errors,
                    "timings": {**{k: float(v) for k, v in (r.get("timings") or {}).items()
                                   if isinstance(v, (int, float))}, "wall_s": wall},
                })
                if pts is not None:
                    vals, start = {}, 0
                    for name, bx, _ in blocks:
                        vals[name] = {k: np.asarray(r["points"][k], dtype=float)[start:start + bx.size]
                                      for k in FIELDS}
                        start += bx.size
                    point_values[backend] = (n, vals)
            except Exception as exc:  # noqa: BLE001
                rec.fail("fe", what, exc)
    # FD - FE differences at the FD points (pressures at zero mean over the FD centres).
    def diff_norms(a: dict, b: dict) -> dict:
        d = {}
        for f in FIELDS:
            va, vb = np.asarray(a[f], float).ravel(), np.asarray(b[f], float).ravel()
            ok = np.isfinite(va) & np.isfinite(vb)
            if f == "p":
                va, vb = va - va[ok].mean(), vb - vb[ok].mean()
            d[f] = error_norms(va[ok], vb[ok])
        return d
    for backend, (n, vals) in point_values.items():
        fe_fd = {f: vals[f"fd:{f}"][f] for f in FIELDS}
        for key, sol in fd_sols.items():
            kind, scheme = key.split(":", 1)
            what = f"{variant.label}, FD {scheme_label(kind, scheme)} - FE {backend}"
            try:
                d = _check_errors(diff_norms({"vx": sol.vx, "vy": sol.vy, "p": sol.p}, fe_fd), what)
                out["fd_vs_fe"].append({"variant": variant.key, "a": f"FD {scheme_label(kind, scheme)}",
                                        "b": f"FE {backend}", "nx": finest_nx, "n": n, "diff": d})
            except Exception as exc:  # noqa: BLE001
                rec.fail("fd_vs_fe", what, exc)
    if len(point_values) >= 2:
        (b1, (n1, v1)), (b2, (n2, v2)) = list(point_values.items())[:2]
        what = f"{variant.label}, FE {b1} - FE {b2}"
        try:
            d = _check_errors(diff_norms({f: v1[f"fd:{f}"][f] for f in FIELDS},
                                         {f: v2[f"fd:{f}"][f] for f in FIELDS}), what)
            out["fd_vs_fe"].append({"variant": variant.key, "a": f"FE {b1}", "b": f"FE {b2}",
                                    "nx": finest_nx, "n": n1, "diff": d})
        except Exception as exc:  # noqa: BLE001
            rec.fail("fd_vs_fe", what, exc)
    # Maps (first backend with point values) and profile curves (all).
    exact_lat = case.exact(LX, LY, **params)
    for backend, (n, vals) in list(point_values.items())[:1]:
        num = {f: vals["map"][f].reshape(LX.shape) for f in FIELDS}
        ex = {f: np.asarray(np.broadcast_to(exact_lat[f], LX.shape), dtype=float) for f in FIELDS}
        okp = np.isfinite(num["p"])
        num["p"] = num["p"] - num["p"][okp].mean()
        ex["p"] = ex["p"] - ex["p"].mean()
        out["maps"].append({"kind": "fe", "label": f"FE Q2P-1 ({backend})", "backend": backend, "n": n,
                            "conforming": conforming, "x": lx, "y": ly, "num": num, "exact": ex})
    pmean = _domain_mean(case, params)
    prof = {"axis": geo["axis"], "value": geo["value"], "fields": {}}
    for f, g in geo["fields"].items():
        entry = {"at": g["at"], "s": g["s"],
                 "exact": np.asarray(np.broadcast_to(case.exact(g["x"], g["y"], **params)[f], g["s"].shape),
                                     dtype=float),
                 "fe": {}, "fd": {}}
        for backend, (n, vals) in point_values.items():
            v = vals[f"profile:{f}"][f]
            entry["fe"][f"FE {backend} ({n} x {n} cells)"] = v + (pmean if f == "p" else 0.0)
        xa, ya = grid.axes(LOCATIONS[f])
        along = xa if geo["axis"] == "y" else ya
        X, Y = grid.coords(LOCATIONS[f])
        p_exact_mean = float(np.mean(case.exact(X, Y, **params)["p"])) if f == "p" else 0.0
        for key, sol in fd_sols.items():
            kind, scheme = key.split(":", 1)
            arr = {"vx": sol.vx, "vy": sol.vy, "p": sol.p}[f]
            line = arr[g["index"], :] if geo["axis"] == "y" else arr[:, g["index"]]
            if f == "p":
                line = line - arr.mean() + p_exact_mean
            entry["fd"][f"FD {scheme_label(kind, scheme)} ({finest_nx} x {finest_nx} nodes)"] = (along, line)
        prof["fields"][f] = entry
    out["profiles"] = prof
    return out


# --------------------------------------------------------------------------- time-dependent
def falling_block_first_step(model_name: str, n: int, scheme: str, per_cell: int, averaging: str) -> dict:
    """First Stokes solve of a falling-block model with one interpolator (after ``benchmarks/falling_block.py``).

    Parameters
    ----------
    model_name : str
        A built-in model (``falling-block``, ``falling-block-1e27``) or a model file.
    n : int
        Nodes per side.
    scheme : str
        Interpolator (``mic`` keeps the model file's ``4-cell`` stencil).
    per_cell : int
        Markers per cell (the model file's jittered layout and seed).
    averaging : str
        Viscosity averaging.

    Returns
    -------
    dict
        ``dt_s`` (Courant step, s), ``v_sink_m_s`` (mean vy of the block markers, m/s,
        negative downward), ``markers``, ``wall_s``.
    """
    from fdmm.advection import velocity_at
    from fdmm.config import load_model
    from fdmm.stepping import Model

    t0 = time.perf_counter()
    cfg = load_model(model_name, overrides=[f"domain.nx={n}", f"domain.ny={n}", f"markers.per_cell={per_cell}"])
    raw = cfg.to_dict()
    raw["interpolator"] = {"name": scheme, "viscosity_averaging": averaging}
    if scheme == "mic":
        raw["interpolator"]["stencil"] = "4-cell"
    cfg = load_model(raw)
    model = Model(cfg)
    fields = model.grid_fields(model.marker_properties())
    sol = model.stokes.solve(fields["eta_s"], fields["eta_n"], fields["rho_vx"], fields["rho_vy"],
                             cfg.physics.gravity)
    dt = model.time_step(sol, None)
    block = model.markers.fields["phase"] == cfg.material_ids["block"]
    _, v = velocity_at(model.grid, sol.vx, sol.vy, model.markers.x[block], model.markers.y[block])
    out = {"dt_s": float(dt), "v_sink_m_s": float(v.mean()), "markers": int(len(model.markers)),
           "wall_s": time.perf_counter() - t0}
    if not (np.isfinite(out["dt_s"]) and np.isfinite(out["v_sink_m_s"])):
        raise FloatingPointError(f"{model_name}, {scheme}, {n} nodes: non-finite dt or sinking velocity")
    return out


def _falling_block(cfg: ReportConfig, rec: _Recorder) -> dict:
    from fdmm.config import builtin_models

    models = [m for m in FALLING_BLOCK_MODELS if m in builtin_models()]
    res = {"models": models, "schemes": list(cfg.falling_block_schemes), "per_cell": cfg.falling_block_per_cell,
           "averaging": cfg.falling_block_averaging, "rows": [], "comparison": [], "notes": []}
    missing = [m for m in FALLING_BLOCK_MODELS if m not in models]
    if missing:
        res["notes"].append(f"built-in model(s) {', '.join(missing)} not present: skipped")
    for model in models:
        for n in cfg.falling_block_sizes:
            got = {}
            for scheme in cfg.falling_block_schemes:
                what = f"{model}, {scheme}, {n} x {n} nodes"
                rec.progress(f"  falling block: {what}")
                try:
                    r = falling_block_first_step(model, n, scheme, cfg.falling_block_per_cell,
                                                 cfg.falling_block_averaging)
                except Exception as exc:  # noqa: BLE001
                    rec.fail("falling_block", what, exc)
                    continue
                row = {"model": model, "nodes": n, "scheme": scheme, **r, "dt_yr": r["dt_s"] / YEAR,
                       "v_sink_cm_yr": -r["v_sink_m_s"] * YEAR * 100.0}
                res["rows"].append(row)
                got[scheme] = row
            if len(got) >= 2:
                ref, other = got[cfg.falling_block_schemes[0]], got[cfg.falling_block_schemes[-1]]
                res["comparison"].append({
                    "model": model, "nodes": n, "a": ref["scheme"], "b": other["scheme"],
                    "rel_dt_difference": abs(other["dt_s"] - ref["dt_s"]) / ref["dt_s"],
                    "rel_v_difference": abs(other["v_sink_m_s"] - ref["v_sink_m_s"]) / abs(ref["v_sink_m_s"]),
                })
    return res


def run_thermal(source, steps: int, max_nodes: int | None = None) -> tuple[dict, dict]:
    """A few steps of a thermal model: diagnostics per step and the initial / final temperature.

    Parameters
    ----------
    source : str, path-like or mapping
        A built-in model name, a model file or a model dict (``fdmm.config.load_model``);
        it must solve the energy equation (``physics.energy = true``).
    steps : int
        Steps to take.
    max_nodes : int, optional
        Cap the nodes per side at this (keeps the aspect of non-square models roughly).

    Returns
    -------
    numbers : dict
        ``model``, ``nx``, ``ny``, ``steps``, ``rows`` (one diagnostics dict per step, numbers only),
        ``units`` (display units).
    arrays : dict
        ``xc``, ``yc`` (display length unit), ``T0`` (start of the first step), ``T`` (after the last),
        ``time`` (display unit), ``name``.
    """
    from fdmm.config import load_model
    from fdmm.stepping import Model

    cfg = load_model(source)
    if not cfg.physics.energy:
        raise ValueError(f"model {cfg.model.name!r} does not solve the energy equation")
    if max_nodes is not None and max(cfg.domain.nx, cfg.domain.ny) > max_nodes:
        scale = max_nodes / max(cfg.domain.nx, cfg.domain.ny)
        raw = cfg.to_dict()
        raw["domain"]["nx"] = max(int(round(cfg.domain.nx * scale)), 5)
        raw["domain"]["ny"] = max(int(round(cfg.domain.ny * scale)), 5)
        cfg = load_model(raw)
    model = Model(cfg)
    rows, T0, T = [], None, None
    for _ in range(int(steps)):
        r = model.advance()
        if T0 is None:
            T0 = np.array(r.grid_fields["T"], dtype=float)
        T = np.array(r.grid_fields["T_new"], dtype=float)
        rows.append({k: float(v) for k, v in r.row.items() if isinstance(v, (int, float, np.floating, np.integer))})
        if not np.all(np.isfinite(T)):
            raise FloatingPointError(f"{cfg.model.name}: non-finite temperature at step {model.step}")
    u = cfg.units
    ls = u.length_scale if u.si else 1.0
    ts = u.time_scale if u.si else 1.0
    units = {"length": u.length if u.si else "non-dimensional", "time": u.time if u.si else "non-dimensional",
             "temperature": "K" if u.si else "non-dimensional", "si": bool(u.si)}
    numbers = {"model": cfg.model.name, "description": cfg.model.description, "nx": model.grid.nx,
               "ny": model.grid.ny, "steps": len(rows), "interpolator": model.interpolator.name,
               "units": units, "rows": rows}
    arrays = {"name": cfg.model.name, "xc": model.grid.xc / ls, "yc": model.grid.yc / ls, "T0": T0, "T": T,
              "time": model.time / ts, "units": units}
    return numbers, arrays


def _thermal(cfg: ReportConfig, rec: _Recorder) -> tuple[dict, dict]:
    """Every shipped model of :data:`THERMAL_MODELS`, a few steps each."""
    from fdmm.config import builtin_models

    shipped = builtin_models()
    present = [m for m in THERMAL_MODELS if m in shipped]
    out: dict[str, Any] = {"models": [], "skipped": None,
                           "missing": [m for m in THERMAL_MODELS if m not in shipped]}
    arrays: dict[str, dict] = {}
    if cfg.thermal_steps <= 0:
        out["skipped"] = "thermal steps disabled (thermal_steps = 0)"
        return out, arrays
    if not present:
        out["skipped"] = (f"no thermal model shipped (looked for {', '.join(THERMAL_MODELS)} in "
                          "fdmm.config.builtin_models())")
        return out, arrays
    for name in present:
        rec.progress(f"  thermal model {name}: {cfg.thermal_steps} steps")
        try:
            numbers, arr = run_thermal(name, cfg.thermal_steps, cfg.thermal_max_nodes)
        except Exception as exc:  # noqa: BLE001
            rec.fail("thermal", name, exc)
            continue
        out["models"].append(numbers)
        arrays[numbers["model"]] = arr
    return out, arrays


# --------------------------------------------------------------------------- driver
def compute(cfg: ReportConfig, progress: Callable[[str], None] | None = None) -> ReportData:
    """Run the whole report matrix.

    Parameters
    ----------
    cfg : ReportConfig
    progress : callable, optional
        Called with one line of text per step (the CLI prints them).

    Returns
    -------
    ReportData
    """
    from fdmm import interpolators
    from fdmm.verification import fe
    from fdmm.verification.cases import get_case

    rec = _Recorder(progress)
    t_start = time.perf_counter()
    meta = run_metadata()
    notes: list[str] = []
    registered = interpolators.available()
    schemes = list(cfg.interpolators) if cfg.interpolators is not None else list(registered)
    kept_schemes = []
    for s in schemes:
        if parse_scheme(s)[0] in registered:
            kept_schemes.append(s)
        else:
            rec.fail("setup", f"interpolator {s}",
                     ValueError(f"not registered; registered: {', '.join(registered)}"))
    schemes = kept_schemes
    map_schemes = [s for s in cfg.map_schemes if s in schemes]
    if map_schemes != list(cfg.map_schemes):
        notes.append(f"map schemes {sorted(set(cfg.map_schemes) - set(map_schemes))} are not in the "
                     "interpolator list: no maps for them")
    backends = []
    fe_status = {}
    for b in cfg.fe_backends:
        try:
            ok, reason = fe.available(b)
        except Exception as exc:  # noqa: BLE001
            ok, reason = False, f"{type(exc).__name__}: {exc}"
        fe_status[b] = {"available": bool(ok), "reason": reason}
        if ok:
            backends.append(b)
        else:
            notes.append(f"finite-element backend {b} not available ({reason}): skipped")
    meta["fe_backends"] = fe_status
    meta["interpolators"] = schemes
    cfg_eff = dataclasses.replace(cfg, map_schemes=tuple(map_schemes))

    cases_out, arrays = [], {}
    for variant in case_variants(cfg.cases):
        case = get_case(variant.case)
        params = case.params(**variant.params)
        rec.progress(f"{variant.label}: FD {len(cfg.samplings) + len(schemes)} schemes x "
                     f"{len(cfg.resolutions)} resolutions")
        t0 = time.perf_counter()
        fd, kept = _fd_runs(variant, cfg_eff, schemes, rec)
        rec.timings[f"FD {variant.label}"] = time.perf_counter() - t0
        fd_orders = _orders_of(fd, ("variant", "kind", "scheme"), "nx", lambda r: r["h"], rec, "fd",
                               lambda r: r["label"])
        rec.progress(f"{variant.label}: FE {', '.join(backends) or '(none)'}")
        t0 = time.perf_counter()
        fe_out = _fe_runs(variant, cfg_eff, backends, kept, rec)
        rec.timings[f"FE {variant.label}"] = time.perf_counter() - t0
        fe_orders = _orders_of(fe_out["fe"], ("variant", "backend"), "n", lambda r: r["h_nodes"], rec, "fe",
                               lambda r: f"FE Q2P-1 ({r['backend']})")
        finest = max(cfg.resolutions)
        maps = []
        for key in ["grid:harmonic"] + [f"markers:{s}" for s in map_schemes]:
            if key in kept:
                kind, scheme = key.split(":", 1)
                sol = kept[key]
                maps.append({"kind": "fd", "label": f"FD {scheme_label(kind, scheme)}", "scheme": scheme,
                             "nx": finest, "grid": sol.grid, "num": {"vx": sol.vx, "vy": sol.vy, "p": sol.p},
                             "exact": _exact_on_grid(case, sol.grid, params)})
        maps += fe_out["maps"]
        arrays[variant.key] = {"maps": maps, "profile": fe_out["profiles"]}
        prof = fe_out["profiles"]
        cases_out.append({
            "key": variant.key, "case": variant.case, "label": variant.label, "description": case.description,
            "params": params, "domain": list(case.domain),
            "fd": fd, "fd_orders": fd_orders, "fe": fe_out["fe"], "fe_orders": fe_orders,
            "fd_vs_fe": fe_out["fd_vs_fe"], "notes": fe_out["notes"],
            "profile_line": ({"axis": prof["axis"], "value": prof["value"],
                              "at": {f: prof["fields"][f]["at"] for f in prof["fields"]}} if prof else None),
        })

    rec.progress("falling block: first time step")
    t0 = time.perf_counter()
    falling = _falling_block(cfg, rec)
    rec.timings["falling block"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    thermal, thermal_arrays = _thermal(cfg, rec)
    rec.timings["thermal models"] = time.perf_counter() - t0
    arrays["thermal"] = thermal_arrays
    rec.timings["computation (total)"] = time.perf_counter() - t_start
    numbers = {"config": cfg.to_dict(), "meta": meta, "cases": cases_out, "falling_block": falling,
               "thermal": thermal, "failures": rec.failures, "notes": notes, "timings": rec.timings}
    return ReportData(numbers, arrays)


# --------------------------------------------------------------------------- storage
def _csv_text(header: list[str], rows: Iterable[list]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(["" if v is None else (repr(float(v)) if isinstance(v, (float, np.floating)) else v)
                    for v in row])
    return buf.getvalue()


_ERR_COLS = [f"{f}_{n}" for f in FIELDS for n in NORMS]


def _flat(errors: dict) -> list[float]:
    return [errors[f][n] for f in FIELDS for n in NORMS]


#: Data files written by :func:`write_data` (relative to the report folder) and what they hold.
DATA_FILES: dict[str, str] = {
    "data/report.json": "every number of the report (configuration, metadata, all tables, failures, timings)",
    "data/fd_errors.csv": "FD errors per case, scheme and resolution (L1/L2/Linf of vx, vy, p), residual, times",
    "data/fd_orders.csv": "observed FD orders (fitted log-log slopes) per case and scheme",
    "data/fe_errors.csv": "FE (Q2P-1) errors per case, backend and mesh",
    "data/fe_orders.csv": "observed FE orders per case and backend",
    "data/fd_vs_fe.csv": "norms of the FD - FE (and FE - FE) differences at the FD points, finest resolution",
    "data/profiles.csv": "the profile curves (analytic, FE, FD) along each case's line",
    "data/falling_block.csv": "falling block: first Courant step and sinking velocity per scheme",
    "data/thermal.csv": "thermal model diagnostics per model and step (only when a thermal model ran)",
}


def write_data(data: ReportData, out: str | os.PathLike) -> list[Path]:
    """Store every number as CSV and JSON under ``out/data`` (atomic writes).

    Parameters
    ----------
    data : ReportData
    out : path-like
        Report folder.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out)
    d = out / "data"
    num = data.numbers
    written = [write_json(d / "report.json", num)]
    fd_rows, fdo_rows, fe_rows, feo_rows, diff_rows, prof_rows = [], [], [], [], [], []
    for c in num["cases"]:
        pj = json.dumps(c["params"], sort_keys=True)
        for r in c["fd"]:
            t = r["timings"]
            fd_rows.append([c["key"], c["case"], pj, r["label"], r["nx"], r["ny"], r["markers_per_cell"],
                            r["markers"], *_flat(r["errors"]), r["residual"], r["backend"],
                            t.get("materials_s"), t.get("assemble_s"), t.get("solve_s"), t.get("wall_s")])
        for r in c["fd_orders"]:
            fdo_rows.append([c["key"], c["case"], r["label"], " ".join(map(str, r["resolutions"])),
                             *_flat(r["orders"])])
        for r in c["fe"]:
            fe_rows.append([c["key"], c["case"], pj, r["backend"], r["n"], r["conforming"], r["ndofs"],
                            *_flat(r["errors"]), r["timings"].get("wall_s")])
        for r in c["fe_orders"]:
            feo_rows.append([c["key"], c["case"], r["backend"], " ".join(map(str, r["resolutions"])),
                             *_flat(r["orders"])])
        for r in c["fd_vs_fe"]:
            diff_rows.append([c["key"], c["case"], r["a"], r["b"], r["nx"], r["n"], *_flat(r["diff"])])
        prof = data.arrays.get(c["key"], {}).get("profile") or {}
        for f, e in (prof.get("fields") or {}).items():
            for s, v in zip(e["s"], e["exact"]):
                prof_rows.append([c["key"], f, prof["axis"], e["at"], "analytic", s, v])
            for label, vals in e["fe"].items():
                for s, v in zip(e["s"], vals):
                    prof_rows.append([c["key"], f, prof["axis"], e["at"], label, s, v])
            for label, (s_arr, vals) in e["fd"].items():
                for s, v in zip(s_arr, vals):
                    prof_rows.append([c["key"], f, prof["axis"], e["at"], label, s, v])
    files = {
        "fd_errors.csv": (["variant", "case", "params", "scheme", "nx", "ny", "markers_per_cell", "markers",
                           *_ERR_COLS, "residual", "backend", "materials_s", "assemble_s", "solve_s", "wall_s"],
                          fd_rows),
        "fd_orders.csv": (["variant", "case", "scheme", "resolutions", *_ERR_COLS], fdo_rows),
        "fe_errors.csv": (["variant", "case", "params", "backend", "n", "conforming", "ndofs", *_ERR_COLS,
                           "wall_s"], fe_rows),
        "fe_orders.csv": (["variant", "case", "backend", "resolutions", *_ERR_COLS], feo_rows),
        "fd_vs_fe.csv": (["variant", "case", "a", "b", "fd_nx", "fe_n", *_ERR_COLS], diff_rows),
        "profiles.csv": (["variant", "field", "line_axis", "line_at", "source", "s", "value"], prof_rows),
    }
    fb = num["falling_block"]
    files["falling_block.csv"] = (["model", "nodes", "scheme", "markers", "dt_s", "dt_yr", "v_sink_m_s",
                                   "v_sink_cm_yr", "wall_s"],
                                  [[r["model"], r["nodes"], r["scheme"], r["markers"], r["dt_s"], r["dt_yr"],
                                    r["v_sink_m_s"], r["v_sink_cm_yr"], r["wall_s"]] for r in fb["rows"]])
    th_rows = [{"model": m["model"], **row} for m in num["thermal"]["models"] for row in m["rows"]]
    if th_rows:
        cols = list(dict.fromkeys(k for row in th_rows for k in row))
        files["thermal.csv"] = (cols, [[row.get(k) for k in cols] for row in th_rows])
    if not th_rows and (d / "thermal.csv").exists():
        (d / "thermal.csv").unlink()  # a previous run's thermal data would be mistaken for this run's
    for name, (header, rows) in files.items():
        written.append(write_text(d / name, _csv_text(header, rows)))
    return written
