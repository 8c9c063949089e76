"""The verification report's driver: runs every part and gathers the numbers.

``fdmm report`` (see ``docs/report.md``) runs the matrix

* every registered verification case (:mod:`verification.cases`; each parameter set of
  its ``variants``, e.g. SolVI with R = 0.2 and R = 0.5),
* x every marker <-> grid scheme (or a chosen subset), plus the grid-defined references
  (viscosity sampled directly on the grid: control-volume ``harmonic`` mean and ``point``
  values),
* x the FD resolutions,

and the Q2P-1 finite-element solvers of :mod:`verification.fe` on matching meshes, then the
time-dependent checks: the falling block's first Courant step with two interpolators and,
where the package ships a thermal model, a few steps of it.

Data flow::

    compute(ReportConfig) -> ReportData          (numbers: JSON-able dict; arrays: fields for figures)
    verification.report.storage.write_data       (CSV + report.json, atomic writes)
    verification.report.figures.make_figures     (PNG)
    verification.report.render.write_index       (index.html + index.md, from templates)

Nothing here plots, prints or formats HTML. A computation that fails (raises, or gives a
non-finite error) is recorded in ``numbers["failures"]`` with its message and left out of
the tables; the report shows the failures in their own section.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

from fdmm import interpolators
from fdmm.verification import cases, fe
from fdmm.verification.fd import exact_on_grid

from .config import Recorder, ReportConfig, ReportData, case_variants, parse_scheme, scheme_label
from .fd_runs import fd_runs, orders_of
from .fe_runs import fe_runs
from .metadata import run_metadata
from .timedep import falling_block, thermal


def _schemes(cfg: ReportConfig, rec: Recorder) -> list[str]:
    """The configured marker schemes that are registered (the others are recorded as failures)."""
    registered = interpolators.available()
    schemes = list(cfg.interpolators) if cfg.interpolators is not None else list(registered)
    kept_schemes = []
    for s in schemes:
        if parse_scheme(s)[0] in registered:
            kept_schemes.append(s)
        else:
            rec.fail("setup", f"interpolator {s}",
                     ValueError(f"not registered; registered: {', '.join(registered)}"))
    return kept_schemes


def _fe_backends(cfg: ReportConfig, notes: list[str]) -> tuple[list[str], dict]:
    """The configured FE backends that are available here, and the status of each."""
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
    return backends, fe_status


def _fd_maps(case, params: dict, kept: dict, map_schemes: list[str], finest: int) -> list:
    """Error-map records of the kept finest FD solutions (grid-defined harmonic, then the map schemes)."""
    maps = []
    for key in ["grid:harmonic"] + [f"markers:{s}" for s in map_schemes]:
        if key in kept:
            kind, scheme = key.split(":", 1)
            sol = kept[key]
            maps.append({"kind": "fd", "label": f"FD {scheme_label(kind, scheme)}", "scheme": scheme,
                         "nx": finest, "grid": sol.grid, "num": {"vx": sol.vx, "vy": sol.vy, "p": sol.p},
                         "exact": exact_on_grid(case, sol.grid, params)})
    return maps


def _variant(variant, cfg: ReportConfig, schemes: list[str], backends: list[str], rec: Recorder) -> tuple[dict, dict]:
    """FD and FE parts of one case variant: its numbers and its arrays (maps, profile)."""
    case = cases.get(variant.case)
    params = case.params(**variant.params)
    rec.progress(f"{variant.label}: FD {len(cfg.samplings) + len(schemes)} schemes x "
                 f"{len(cfg.resolutions)} resolutions")
    t0 = time.perf_counter()
    fd, kept = fd_runs(variant, cfg, schemes, rec)
    rec.timings[f"FD {variant.label}"] = time.perf_counter() - t0
    fd_orders = orders_of(fd, ("variant", "kind", "scheme"), "nx", lambda r: r["h"], rec, "fd",
                          lambda r: r["label"])
    rec.progress(f"{variant.label}: FE {', '.join(backends) or '(none)'}")
    t0 = time.perf_counter()
    fe_out = fe_runs(variant, cfg, backends, kept, rec)
    rec.timings[f"FE {variant.label}"] = time.perf_counter() - t0
    fe_orders = orders_of(fe_out["fe"], ("variant", "backend"), "n", lambda r: r["h_nodes"], rec, "fe",
                          lambda r: f"FE Q2P-1 ({r['backend']})")
    maps = _fd_maps(case, params, kept, list(cfg.map_schemes), max(cfg.resolutions)) + fe_out["maps"]
    prof = fe_out["profiles"]
    numbers = {
        "key": variant.key, "case": variant.case, "label": variant.label, "description": case.description,
        "params": params, "domain": list(case.domain),
        "fd": fd, "fd_orders": fd_orders, "fe": fe_out["fe"], "fe_orders": fe_orders,
        "fd_vs_fe": fe_out["fd_vs_fe"], "notes": fe_out["notes"],
        "profile_line": ({"axis": prof["axis"], "value": prof["value"],
                          "at": {f: prof["fields"][f]["at"] for f in prof["fields"]}} if prof else None),
    }
    return numbers, {"maps": maps, "profile": prof}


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
    rec = Recorder(progress)
    t_start = time.perf_counter()
    meta = run_metadata()
    notes: list[str] = []
    schemes = _schemes(cfg, rec)
    map_schemes = [s for s in cfg.map_schemes if s in schemes]
    if map_schemes != list(cfg.map_schemes):
        notes.append(f"map schemes {sorted(set(cfg.map_schemes) - set(map_schemes))} are not in the "
                     "interpolator list: no maps for them")
    backends, meta["fe_backends"] = _fe_backends(cfg, notes)
    meta["interpolators"] = schemes
    cfg_eff = dataclasses.replace(cfg, map_schemes=tuple(map_schemes))

    cases_out, arrays = [], {}
    for variant in case_variants(cfg.cases):
        numbers, arrays[variant.key] = _variant(variant, cfg_eff, schemes, backends, rec)
        cases_out.append(numbers)

    rec.progress("falling block: first time step")
    t0 = time.perf_counter()
    falling = falling_block(cfg, rec)
    rec.timings["falling block"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    thermal_numbers, arrays["thermal"] = thermal(cfg, rec)
    rec.timings["thermal models"] = time.perf_counter() - t0
    rec.timings["computation (total)"] = time.perf_counter() - t_start
    numbers = {"config": cfg.to_dict(), "meta": meta, "cases": cases_out, "falling_block": falling,
               "thermal": thermal_numbers, "failures": rec.failures, "notes": notes, "timings": rec.timings}
    return ReportData(numbers, arrays)
