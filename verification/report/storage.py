"""Storage of the verification report's numbers: CSV tables and ``report.json`` (atomic writes)."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Iterable

import numpy as np

from fdmm.io import write_json, write_text

from .config import FIELDS, NORMS, ReportData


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
