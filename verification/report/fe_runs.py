"""The finite-element part of the verification report.

For each case variant with an FE problem (:attr:`verification.cases.Case.fe`): the Q2P-1
solvers of :mod:`verification.fe` at every FE resolution; at the finest, the solution
sampled at the FD points (FD - FE differences), on the map lattice and along the case's
profile line.
"""

from __future__ import annotations

import time

import numpy as np

from fdmm.verification import cases, fe
from fdmm.verification.fd import error_norms

from .config import FIELDS, LOCATIONS, CaseVariant, Recorder, ReportConfig, check_errors, scheme_label


def fe_resolutions(cfg: ReportConfig, case) -> list[int]:
    """FE cells per side for one case.

    Parameters
    ----------
    cfg : ReportConfig
    case : verification.cases.Case

    Returns
    -------
    list of int
        :attr:`ReportConfig.fe_resolutions`, or ``(nx - 1) // 2`` per FD resolution (the same
        number of velocity nodes); where the case's conforming mesh needs an even number of
        cells (:attr:`verification.cases.FEProblem.even_cells`: SolCx, step at ``x = 0.5``)
        odd values are raised by one.
    """
    ns = list(cfg.fe_resolutions) if cfg.fe_resolutions else [max((nx - 1) // 2, 2) for nx in cfg.resolutions]
    if case.fe is not None and case.fe.even_cells:
        ns = [n + (n % 2) for n in ns]
    return sorted(set(ns))


def _lattice(domain, m: int) -> tuple[np.ndarray, np.ndarray]:
    x0, x1, y0, y1 = domain
    return (x0 + (np.arange(m) + 0.5) * (x1 - x0) / m, y0 + (np.arange(m) + 0.5) * (y1 - y0) / m)


def _profile_geometry(case, grid, npts: int) -> dict:
    """Per field, the FD row / column nearest the case's profile line and a fine sampling of it."""
    x0, x1, y0, y1 = case.domain
    axis, c = case.profile_line or ("y", 0.5 * (y0 + y1))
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


def _sample_points(case, grid, cfg: ReportConfig) -> dict:
    """Points for the finest FE solution: FD staggered points, map lattice, profile lines."""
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
    return {"blocks": blocks, "xs": xs, "ys": ys, "lx": lx, "ly": ly, "LX": LX, "LY": LY, "geo": geo}


def _solve_all(variant: CaseVariant, case, params: dict, backends: list[str], ns: list[int], conforming: bool,
               pts: dict, out: dict, rec: Recorder) -> dict:
    """Every backend at every resolution (records into ``out["fe"]``); point values of the finest."""
    point_values = {}
    for backend in backends:
        for n in ns:
            what = f"{variant.label}, FE {backend}, {n} x {n} cells"
            try:
                t0 = time.perf_counter()
                at = (pts["xs"], pts["ys"]) if n == ns[-1] else None
                r = fe.solve(backend, case.name, n, conforming=conforming, points=at, **params)
                wall = time.perf_counter() - t0
                errors = check_errors(r["errors"], what)
                x0, x1 = case.domain[:2]
                out["fe"].append({
                    "variant": variant.key, "case": case.name, "backend": backend, "n": int(n),
                    "conforming": bool(conforming), "h_nodes": float((x1 - x0) / (2 * n)),
                    "ndofs": int(r["ndofs"]), "errors": errors,
                    "timings": {**{k: float(v) for k, v in (r.get("timings") or {}).items()
                                   if isinstance(v, (int, float))}, "wall_s": wall},
                })
                if at is not None:
                    vals, start = {}, 0
                    for name, bx, _ in pts["blocks"]:
                        vals[name] = {k: np.asarray(r["points"][k], dtype=float)[start:start + bx.size]
                                      for k in FIELDS}
                        start += bx.size
                    point_values[backend] = (n, vals)
            except Exception as exc:  # noqa: BLE001
                rec.fail("fe", what, exc)
    return point_values


def diff_norms(a: dict, b: dict) -> dict:
    """Norms of ``a - b`` per field where both are finite (pressures at zero mean over those points).

    Parameters
    ----------
    a, b : dict
        ``{"vx", "vy", "p"}`` arrays of the same points.

    Returns
    -------
    dict
        ``{field: {"L1", "L2", "Linf"}}``.
    """
    d = {}
    for f in FIELDS:
        va, vb = np.asarray(a[f], float).ravel(), np.asarray(b[f], float).ravel()
        ok = np.isfinite(va) & np.isfinite(vb)
        if f == "p":
            va, vb = va - va[ok].mean(), vb - vb[ok].mean()
        d[f] = error_norms(va[ok], vb[ok])
    return d


def _differences(variant: CaseVariant, point_values: dict, fd_sols: dict, finest_nx: int, rec: Recorder) -> list:
    """FD - FE differences at the FD points, and FE - FE between the first two backends."""
    rows = []
    for backend, (n, vals) in point_values.items():
        fe_fd = {f: vals[f"fd:{f}"][f] for f in FIELDS}
        for key, sol in fd_sols.items():
            kind, scheme = key.split(":", 1)
            what = f"{variant.label}, FD {scheme_label(kind, scheme)} - FE {backend}"
            try:
                d = check_errors(diff_norms({"vx": sol.vx, "vy": sol.vy, "p": sol.p}, fe_fd), what)
                rows.append({"variant": variant.key, "a": f"FD {scheme_label(kind, scheme)}",
                             "b": f"FE {backend}", "nx": finest_nx, "n": n, "diff": d})
            except Exception as exc:  # noqa: BLE001
                rec.fail("fd_vs_fe", what, exc)
    if len(point_values) >= 2:
        (b1, (n1, v1)), (b2, (n2, v2)) = list(point_values.items())[:2]
        what = f"{variant.label}, FE {b1} - FE {b2}"
        try:
            d = check_errors(diff_norms({f: v1[f"fd:{f}"][f] for f in FIELDS},
                                        {f: v2[f"fd:{f}"][f] for f in FIELDS}), what)
            rows.append({"variant": variant.key, "a": f"FE {b1}", "b": f"FE {b2}",
                         "nx": finest_nx, "n": n1, "diff": d})
        except Exception as exc:  # noqa: BLE001
            rec.fail("fd_vs_fe", what, exc)
    return rows


def _maps(case, params: dict, point_values: dict, pts: dict, conforming: bool) -> list:
    """Error-map records of the first backend with point values."""
    LX, LY = pts["LX"], pts["LY"]
    exact_lat = case.exact(LX, LY, **params)
    maps = []
    for backend, (n, vals) in list(point_values.items())[:1]:
        num = {f: vals["map"][f].reshape(LX.shape) for f in FIELDS}
        ex = {f: np.asarray(np.broadcast_to(exact_lat[f], LX.shape), dtype=float) for f in FIELDS}
        okp = np.isfinite(num["p"])
        num["p"] = num["p"] - num["p"][okp].mean()
        ex["p"] = ex["p"] - ex["p"].mean()
        maps.append({"kind": "fe", "label": f"FE Q2P-1 ({backend})", "backend": backend, "n": n,
                     "conforming": conforming, "x": pts["lx"], "y": pts["ly"], "num": num, "exact": ex})
    return maps


def _profiles(case, params: dict, grid, point_values: dict, fd_sols: dict, geo: dict, finest_nx: int) -> dict:
    """Analytic, FE and FD curves along the case's profile line."""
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
    return prof


def fe_runs(variant: CaseVariant, cfg: ReportConfig, backends: list[str], fd_sols: dict, rec: Recorder) -> dict:
    """FE runs of one variant at every FE resolution and what is sampled from the finest.

    Parameters
    ----------
    variant : CaseVariant
    cfg : ReportConfig
    backends : list of str
        Available FE backends.
    fd_sols : dict
        The kept finest FD solutions (:func:`verification.report.fd_runs.fd_runs`).
    rec : Recorder

    Returns
    -------
    dict
        ``fe`` (records), ``fd_vs_fe``, ``maps``, ``profiles``, ``notes``.
    """
    case = cases.get(variant.case)
    params = case.params(**variant.params)
    out = {"fe": [], "fd_vs_fe": [], "maps": [], "profiles": {}, "notes": []}
    if case.fe is None:
        out["notes"].append(f"no finite-element counterpart of case {case.name!r}: FE part skipped")
        return out
    conforming = case.fe.conforming_mesh is not None
    ns = fe_resolutions(cfg, case)
    finest_nx = max(cfg.resolutions)
    grid = case.grid(finest_nx)
    pts = _sample_points(case, grid, cfg)
    point_values = _solve_all(variant, case, params, backends, ns, conforming, pts, out, rec)
    out["fd_vs_fe"] = _differences(variant, point_values, fd_sols, finest_nx, rec)
    out["maps"] = _maps(case, params, point_values, pts, conforming)
    out["profiles"] = _profiles(case, params, grid, point_values, fd_sols, pts["geo"], finest_nx)
    return out
