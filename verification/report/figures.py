"""Figures of the verification report (matplotlib, Agg; no display needed).

Reads a :class:`verification.report.config.ReportData` and writes PNG files (atomically, through
:func:`fdmm.io.atomic_path`) under ``out/figures``. Every figure has labelled axes, colour bars
where colour carries a value, and a caption (returned with the file name, shown by the HTML and
Markdown writers). The benchmark cases are non-dimensional; the falling block and the thermal
model are in the units of their model files.

Nothing here computes a number that ends up in a table: the numbers come from
:mod:`verification.report.compute`.
"""

from __future__ import annotations

import os
import textwrap
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fdmm.io import atomic_path  # noqa: E402

from .config import FIELDS, LOCATIONS, ReportData  # noqa: E402

ND = "non-dimensional"
_DPI = 100


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=_DPI, format="png")
    plt.close(fig)


def _colorbar(fig, im, ax, label: str) -> None:
    cb = fig.colorbar(im, ax=ax, shrink=0.85)
    cb.set_label(label, fontsize=8)
    cb.ax.tick_params(labelsize=7)


def _sym_limits(a: np.ndarray) -> tuple[float, float]:
    m = float(np.nanmax(np.abs(a))) if np.any(np.isfinite(a)) else 1.0
    m = m if m > 0 else 1.0
    return -m, m


def _log_error(num: np.ndarray, exact: np.ndarray) -> np.ndarray:
    err = np.abs(np.asarray(num, float) - np.asarray(exact, float))
    finite = err[np.isfinite(err)]
    top = float(finite.max()) if finite.size else 1.0
    floor = max(top * 1e-6, 1e-300)  # exact boundary values would otherwise swamp the colour scale
    return np.log10(np.maximum(err, floor))


def error_map(path: str | os.PathLike, record: dict, title: str) -> None:
    """Velocity, pressure and log10 absolute error (2 x 3 panels, the style of the paper's Figs. 1-5).

    Parameters
    ----------
    path : path-like
        PNG to write.
    record : dict
        A map record of :class:`~verification.report.config.ReportData` ``arrays``: ``kind`` ``"fd"``
        (with ``grid``: each field at its own staggered points) or ``"fe"`` (with lattice ``x``,
        ``y``), ``num`` and ``exact`` fields (pressures compared at zero mean).
    title : str
        Figure title.
    """
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.8))
    for col, f in enumerate(FIELDS):
        if record["kind"] == "fd":
            x, y = record["grid"].axes(LOCATIONS[f])
        else:
            x, y = record["x"], record["y"]
        num = np.asarray(record["num"][f], float)
        exact = np.asarray(record["exact"][f], float)
        if f == "p":
            num = num - np.nanmean(num)
            exact = exact - exact.mean()
        lo, hi = _sym_limits(num)
        ax = axes[0, col]
        im = ax.pcolormesh(x, y, num, shading="nearest", cmap="RdBu_r", vmin=lo, vmax=hi)
        _colorbar(fig, im, ax, f"{f} ({ND})" + (", zero mean" if f == "p" else ""))
        ax.set_title(f"numerical {f}", fontsize=9)
        ax = axes[1, col]
        im = ax.pcolormesh(x, y, _log_error(num, exact), shading="nearest", cmap="magma")
        _colorbar(fig, im, ax, f"log10 |{f} - {f}_exact| ({ND})")
        ax.set_title(f"log10 absolute error of {f}", fontsize=9)
    for ax in axes.ravel():
        ax.set_aspect("equal")
        ax.set_xlabel(f"x ({ND})", fontsize=8)
        ax.set_ylabel(f"y ({ND})", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle("\n".join(textwrap.wrap(title, 130)), fontsize=10)
    fig.tight_layout()
    _save(fig, Path(path))


_STYLES = ["o", "s", "^", "v", "D", "P", "X", "*", "h", "<", ">"]


def convergence_plot(path: str | os.PathLike, case: dict, norm: str = "L1") -> None:
    """Error against mesh spacing, per FD scheme and FE backend (log-log, three panels vx, vy, p).

    Parameters
    ----------
    path : path-like
    case : dict
        One entry of ``numbers["cases"]``.
    norm : str
        Error norm to draw.
    """
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6))
    series: dict[str, list] = {}
    for r in case["fd"]:
        series.setdefault(f"FD {r['label']}", []).append((r["h"], r["errors"]))
    for r in case["fe"]:
        series.setdefault(f"FE Q2P-1 ({r['backend']})", []).append((r["h_nodes"], r["errors"]))
    hs_all = [h for pts in series.values() for h, _ in pts]
    for col, f in enumerate(FIELDS):
        ax = axes[col]
        for k, (label, pts) in enumerate(series.items()):
            pts = sorted(pts, key=lambda t: t[0])
            h = np.array([p[0] for p in pts])
            e = np.array([p[1][f][norm] for p in pts])
            ls = "--" if label.startswith("FE") else "-"
            ax.loglog(h, e, ls, marker=_STYLES[k % len(_STYLES)], ms=4, lw=1.2, label=label)
        if hs_all:
            h = np.array([min(hs_all), max(hs_all)])
            ys = [p[1][f][norm] for pts in series.values() for p in pts]
            ref = float(np.exp(np.mean(np.log(ys)))) if ys else 1.0
            for order, style in ((1, ":"), (2, "-.")):
                ax.loglog(h, ref * (h / h.max()) ** order, style, color="grey", lw=0.9, label=f"order {order}")
        ax.set_xlabel(f"grid spacing h ({ND}; FE: Q2 node spacing)", fontsize=8)
        ax.set_ylabel(f"{norm} error of {f} ({ND})", fontsize=8)
        ax.set_title(f"{case['label']}: {f}", fontsize=9)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
        ax.tick_params(labelsize=7)
    axes[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.tight_layout()
    _save(fig, Path(path))


def profile_plot(path: str | os.PathLike, case: dict, profile: dict) -> None:
    """FD vs FE vs analytic along the case's profile line (three panels vx, vy, p).

    Parameters
    ----------
    path : path-like
    case : dict
        One entry of ``numbers["cases"]``.
    profile : dict
        ``arrays[key]["profile"]`` of the report data.
    """
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    along = "x" if profile["axis"] == "y" else "y"
    for col, f in enumerate(FIELDS):
        ax = axes[col]
        e = profile["fields"][f]
        ax.plot(e["s"], e["exact"], "-", color="k", lw=1.6, label="analytic")
        for k, (label, v) in enumerate(e["fe"].items()):
            ax.plot(e["s"], v, "--" if k == 0 else ":", lw=1.3, label=label)
        for k, (label, (s, v)) in enumerate(e["fd"].items()):
            ax.plot(s, v, _STYLES[k % len(_STYLES)], ms=3.2, mfc="none", mew=0.8, label=label)
        ax.set_xlabel(f"{along} ({ND})", fontsize=8)
        ax.set_ylabel(f"{f} ({ND})" + (", shifted to the analytic mean" if f == "p" else ""), fontsize=8)
        ax.set_title(f"{f} along {profile['axis']} = {e['at']:.4g}", fontsize=9)
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.tick_params(labelsize=7)
    axes[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle(f"{case['label']}: profiles through the viscosity structure", fontsize=10)
    fig.tight_layout()
    _save(fig, Path(path))


def falling_block_plot(path: str | os.PathLike, fb: dict) -> None:
    """First Courant step and block sinking velocity against resolution, per scheme and model.

    Parameters
    ----------
    path : path-like
    fb : dict
        ``numbers["falling_block"]``.
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    k = 0
    for model in fb["models"]:
        for scheme in fb["schemes"]:
            rows = sorted((r for r in fb["rows"] if r["model"] == model and r["scheme"] == scheme),
                          key=lambda r: r["nodes"])
            if not rows:
                continue
            n = [r["nodes"] for r in rows]
            mk = _STYLES[k % len(_STYLES)]
            axes[0].plot(n, [r["dt_yr"] for r in rows], "-", marker=mk, label=f"{model}, {scheme}")
            axes[1].plot(n, [r["v_sink_cm_yr"] for r in rows], "-", marker=mk, label=f"{model}, {scheme}")
            k += 1
    axes[0].set_ylabel("first Courant time step (yr)", fontsize=8)
    axes[1].set_ylabel("block sinking velocity (cm/yr)", fontsize=8)
    for ax in axes:
        ax.set_xlabel("nodes per side", fontsize=8)
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    fig.suptitle("Falling block (SI units): first step with each interpolator", fontsize=10)
    fig.tight_layout()
    _save(fig, Path(path))


def thermal_plot(path: str | os.PathLike, th: dict) -> None:
    """Temperature after the last step with its isotherms (solid) and the initial ones (dashed).

    Parameters
    ----------
    path : path-like
    th : dict
        ``arrays["thermal"][model]`` of the report data.
    """
    u = th["units"]
    fig, ax = plt.subplots(figsize=(7, 5.6))
    im = ax.pcolormesh(th["xc"], th["yc"], th["T"], shading="nearest", cmap="inferno")
    _colorbar(fig, im, ax, f"temperature ({u['temperature']})")
    levels = np.linspace(float(np.min(th["T0"])), float(np.max(th["T0"])), 9)[1:-1]
    if levels.size and np.ptp(th["T0"]) > 0:
        ax.contour(th["xc"], th["yc"], th["T0"], levels=levels, colors="w", linestyles="--", linewidths=0.7)
        cs = ax.contour(th["xc"], th["yc"], th["T"], levels=levels, colors="c", linewidths=0.9)
        ax.clabel(cs, fontsize=6, fmt="%.4g")
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({u['length']})", fontsize=8)
    ax.set_ylabel(f"y ({u['length']})", fontsize=8)
    ax.set_title(f"{th['name']}: t = {th['time']:.4g} {u['time']}", fontsize=9)
    fig.tight_layout()
    _save(fig, Path(path))


def _fmt_err(case: dict, label: str) -> str:
    rows = [r for r in case["fd"] if f"FD {r['label']}" == label]
    if not rows:
        return ""
    r = max(rows, key=lambda r: r["nx"])
    e = r["errors"]
    return f" L1 errors at the FD points: vx {e['vx']['L1']:.2e}, vy {e['vy']['L1']:.2e}, p {e['p']['L1']:.2e}."


class _Figures:
    """Writes figures under a report folder, recording each one or its failure."""

    def __init__(self, out: Path, num: dict):
        self.out, self.num, self.figs = out, num, []

    def attempt(self, fn, rel: str, section: str, kind: str, title: str, caption: str, *args) -> None:
        """Call ``fn(out / rel, *args)``; record the figure, or the failure (part ``figures``)."""
        try:
            fn(self.out / rel, *args)
        except Exception as exc:  # noqa: BLE001 -- shown in the report's failures section
            self.num["failures"].append({"part": "figures", "what": rel, "error": f"{type(exc).__name__}: {exc}"})
            return
        self.figs.append({"file": rel, "section": section, "kind": kind, "title": title, "caption": caption})


def _map_slug(label: str) -> str:
    slug = label.replace("FD ", "fd-").replace("FE ", "fe-")
    slug = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in slug).strip("-")
    return "-".join(filter(None, slug.split("-")))


def _case_figures(w: _Figures, c: dict, arrays: dict) -> None:
    """Convergence plot, error maps and profiles of one case variant."""
    key = c["key"]
    res = sorted({r["nx"] for r in c["fd"]})
    fe_ns = sorted({r["n"] for r in c["fe"]})
    w.attempt(convergence_plot, f"figures/{key}_convergence.png", key, "convergence",
              f"{c['label']}: convergence",
              f"{c['label']}: L1 error of vx, vy and p against grid spacing h (non-dimensional), for every FD "
              f"scheme (solid; {', '.join(map(str, res))} nodes per side) and the Q2P-1 finite elements "
              f"(dashed; {', '.join(map(str, fe_ns)) or 'none'} cells per side, plotted at their Q2 node "
              "spacing h/2 so that equal h means equal velocity nodes). FD errors are point values at the "
              "staggered points, FE errors quadrature integrals; grey lines: slopes 1 and 2.", c)
    for m in arrays.get("maps", []):
        if m["kind"] == "fd":
            where = f"{m['nx']} x {m['nx']} nodes, each field at its own staggered points"
            extra = _fmt_err(c, m["label"])
        else:
            where = (f"{m['n']} x {m['n']} cells ({'interface-fitted' if m['conforming'] else 'uniform'} "
                     f"mesh), sampled at the centres of a {len(m['x'])} x {len(m['y'])} lattice")
            extra = ""
        title = f"{c['label']}, {m['label']}, {where}"
        caption = (f"{c['label']} ({c['description']}): {m['label']}, {where}. Top: numerical vx, vy and p "
                   "(p at zero mean); bottom: log10 of the absolute error against the analytic solution "
                   f"(pressures compared at zero mean; errors below 1e-6 of the maximum are clipped). "
                   f"All quantities non-dimensional.{extra}")
        w.attempt(error_map, f"figures/{key}_map_{_map_slug(m['label'])}.png", key, "map", title, caption, m, title)
    prof = arrays.get("profile")
    if prof and prof.get("fields"):
        line = f"{prof['axis']} = {prof['value']:g}"
        at = ", ".join(f"{f} at {prof['axis']} = {prof['fields'][f]['at']:.4g}" for f in FIELDS)
        w.attempt(profile_plot, f"figures/{key}_profile.png", key, "profile", f"{c['label']}: profiles",
                  f"{c['label']}: analytic (black), finite-element (dashed / dotted lines, sampled at "
                  f"{len(prof['fields']['vx']['s'])} points) and finite-difference (symbols, at their own "
                  f"staggered points on the grid row nearest the line {line}: {at}) solutions. Pressures "
                  "shifted to the analytic solution's mean. Non-dimensional.", c, prof)


def _time_dependent_figures(w: _Figures, num: dict, arrays: dict) -> None:
    """The falling-block plot and one temperature plot per thermal model."""
    fb = num["falling_block"]
    if fb["rows"]:
        w.attempt(falling_block_plot, "figures/falling_block.png", "falling_block", "falling_block",
                  "Falling block: first time step",
                  f"Falling block (paper Section 4.1; SI units): the first Courant time step (years) and the "
                  f"block's sinking velocity (mean vy of the block markers, cm/yr) with {' and '.join(fb['schemes'])}, "
                  f"{fb['per_cell']} markers per cell (jittered), {fb['averaging']} viscosity averaging, against "
                  "nodes per side.", fb)
    for tn in num["thermal"]["models"]:
        th = arrays.get("thermal", {}).get(tn["model"])
        if th is None:
            continue
        w.attempt(thermal_plot, f"figures/thermal_{tn['model']}.png", "thermal", "thermal",
                  f"{th['name']}: temperature",
                  f"{th['name']} ({tn['nx']} x {tn['ny']} nodes, {tn['steps']} steps, interpolator "
                  f"{tn['interpolator']}): temperature at cell centres after the last step "
                  f"(t = {th['time']:.4g} {th['units']['time']}; colour), its isotherms (cyan, labelled) and the "
                  f"isotherms at the start (white, dashed). Units: {th['units']['temperature']}, lengths in "
                  f"{th['units']['length']}.", th)


def make_figures(data: ReportData, out: str | os.PathLike) -> list[dict]:
    """Write every report figure under ``out/figures``.

    A figure that fails is recorded in ``data.numbers["failures"]`` (part ``"figures"``)
    and skipped.

    Parameters
    ----------
    data : ReportData
    out : path-like
        Report folder.

    Returns
    -------
    list of dict
        One per figure: ``file`` (relative to ``out``), ``section`` (a case key,
        ``"falling_block"`` or ``"thermal"``), ``kind`` (``convergence``, ``map``, ``profile``,
        ``falling_block``, ``thermal``), ``title``, ``caption``.
    """
    num = data.numbers
    t0 = time.perf_counter()
    w = _Figures(Path(out), num)
    for c in num["cases"]:
        _case_figures(w, c, data.arrays.get(c["key"], {}))
    _time_dependent_figures(w, num, data.arrays)
    num["timings"]["figures"] = time.perf_counter() - t0
    return w.figs
