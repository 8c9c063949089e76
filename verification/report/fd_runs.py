"""The finite-difference part of the verification report: every case variant x scheme x resolution."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from fdmm.verification import cases
from fdmm.verification.fd import marker_materials, run_case

from .config import CaseVariant, Recorder, ReportConfig, check_errors, fitted_orders, parse_scheme, scheme_label


def fd_runs(variant: CaseVariant, cfg: ReportConfig, schemes: list[str], rec: Recorder) -> tuple[list, dict]:
    """Every FD run of one variant.

    Parameters
    ----------
    variant : CaseVariant
    cfg : ReportConfig
    schemes : list of str
        Marker scheme specifications.
    rec : Recorder

    Returns
    -------
    records : list of dict
        One per scheme and resolution.
    kept : dict
        The finest-resolution solutions of the grid-defined (harmonic) and map schemes,
        keyed ``"kind:scheme"``.
    """
    case = cases.get(variant.case)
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
                errors = check_errors(res["errors"], what)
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


def orders_of(records: list, group_keys: tuple[str, ...], res_key: str, h_of: Callable[[dict], float],
              rec: Recorder, part: str, label_of: Callable[[dict], str]) -> list:
    """Observed orders of each group of records (same ``group_keys``) over its resolutions.

    Parameters
    ----------
    records : list of dict
    group_keys : tuple of str
        Record keys that define a group.
    res_key : str
        The resolution key (sorted on).
    h_of : callable
        The spacing of a record.
    rec : Recorder
    part : str
        Failure part name.
    label_of : callable
        The row label of a group.

    Returns
    -------
    list of dict
        ``group_keys`` values, ``label``, ``resolutions``, ``orders``.
    """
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


