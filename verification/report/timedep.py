"""The time-dependent checks of the verification report: the falling block's first step, thermal models.

:func:`falling_block_first_step` solves the first Stokes problem of a falling-block model as
``benchmarks/falling_block.py`` does; :func:`run_thermal` takes a few steps of a thermal model.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .config import FALLING_BLOCK_MODELS, THERMAL_MODELS, YEAR, Recorder, ReportConfig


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
    sol = model.snapshot().solution
    dt = model.time_step(sol, None)
    block = model.markers.fields["phase"] == cfg.material_ids["block"]
    _, v = velocity_at(model.grid, sol.vx, sol.vy, model.markers.x[block], model.markers.y[block])
    out = {"dt_s": float(dt), "v_sink_m_s": float(v.mean()), "markers": int(len(model.markers)),
           "wall_s": time.perf_counter() - t0}
    if not (np.isfinite(out["dt_s"]) and np.isfinite(out["v_sink_m_s"])):
        raise FloatingPointError(f"{model_name}, {scheme}, {n} nodes: non-finite dt or sinking velocity")
    return out


def falling_block(cfg: ReportConfig, rec: Recorder) -> dict:
    """Every shipped falling-block model x size x scheme: first step, and the scheme comparison.

    Parameters
    ----------
    cfg : ReportConfig
    rec : Recorder

    Returns
    -------
    dict
        ``models``, ``schemes``, ``per_cell``, ``averaging``, ``rows``, ``comparison``, ``notes``.
    """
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
            T0 = np.array(r.fields.T, dtype=float)
        T = np.array(r.fields.T_new, dtype=float)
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


def thermal(cfg: ReportConfig, rec: Recorder) -> tuple[dict, dict]:
    """Every shipped model of :data:`THERMAL_MODELS`, a few steps each.

    Parameters
    ----------
    cfg : ReportConfig
    rec : Recorder

    Returns
    -------
    numbers : dict
        ``models``, ``skipped``, ``missing``.
    arrays : dict
        Per model, the temperature fields of :func:`run_thermal`.
    """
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
