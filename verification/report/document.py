"""The verification report as a document: a list of blocks built from its numbers.

Headings, paragraphs, lists, tables, figures and links, each a small dataclass with a
``kind`` that names its template macro (:mod:`verification.report.render` renders the
list to HTML and Markdown from Jinja2 templates, so the Markdown twin ``index.md`` holds
the same tables and references the same image files as ``index.html``).

Numeric table cells are :class:`Num` (rendered as ``<td class="num">`` holding exactly one
number), so a reader (or ``tests/test_report.py``) can check that every one is finite.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .config import FIELDS, NORMS, ReportData
from .storage import DATA_FILES


# --------------------------------------------------------------------------- document model
@dataclass(frozen=True)
class Num:
    """A numeric table cell: the value and its format."""

    value: float
    fmt: str = ".3e"
    numeric: ClassVar[bool] = True

    def text(self) -> str:
        """The formatted number (integer formats round the value)."""
        if self.fmt.endswith("d"):
            return format(int(round(float(self.value))), self.fmt)
        return format(float(self.value), self.fmt)


@dataclass(frozen=True)
class Heading:
    """A section heading (``level`` 1-3) with an anchor ``id``."""

    kind: ClassVar[str] = "heading"

    level: int
    text: str
    id: str = ""


@dataclass(frozen=True)
class Para:
    """A paragraph of plain text."""

    kind: ClassVar[str] = "para"

    text: str


@dataclass(frozen=True)
class Items:
    """A bulleted list of plain-text items."""

    kind: ClassVar[str] = "items"

    items: tuple


@dataclass(frozen=True)
class Table:
    """A table: header strings and rows of ``str`` or :class:`Num` cells, with an optional caption."""

    header: tuple
    rows: tuple
    caption: str = ""
    kind: ClassVar[str] = "table"

    def numeric_columns(self) -> list[bool]:
        """Per column, whether any of its cells is a number (right-aligned in Markdown)."""
        return [any(getattr(r[k], "numeric", False) for r in self.rows) for k in range(len(self.header))]

    def body(self) -> list[list[tuple[str, bool]]]:
        """The rows as ``(text, numeric)`` cells."""
        return [[(c.text(), True) if getattr(c, "numeric", False) else (str(c), False) for c in row]
                for row in self.rows]


@dataclass(frozen=True)
class Figure:
    """An image file (relative path), its title and caption."""

    kind: ClassVar[str] = "figure"

    file: str
    title: str
    caption: str


@dataclass(frozen=True)
class Links:
    """A list of links to data files: ``(href, description)`` pairs."""

    kind: ClassVar[str] = "links"

    items: tuple


# --------------------------------------------------------------------------- building blocks
_ERR_HEAD = tuple(f"{f} {n}" for f in FIELDS for n in NORMS)


def _errs(e: dict, fmt: str = ".3e") -> list:
    return [Num(e[f][n], fmt) for f in FIELDS for n in NORMS]


def _fd_table(c: dict) -> Table:
    rows = []
    order = list(dict.fromkeys(r["label"] for r in c["fd"]))
    for r in sorted(c["fd"], key=lambda r: (order.index(r["label"]), r["nx"])):
        rows.append((r["label"], Num(r["nx"], "d"), Num(r["markers"], "d") if r["markers"] else "-",
                     *_errs(r["errors"]), Num(r["timings"]["wall_s"], ".2f")))
    return Table(("scheme", "nodes per side", "markers", *_ERR_HEAD, "time (s)"), tuple(rows),
                 f"{c['label']}: finite-difference errors at each variable's own staggered points (L1 = mean "
                 "absolute, L2 = RMS, Linf = maximum; pressures at zero mean over the cell centres). Non-dimensional. "
                 "Time: materials + assembly + solve.")


def _orders_table(rows_in: list, caption: str) -> Table:
    rows = [(r["label"], " ".join(map(str, r["resolutions"])), *_errs(r["orders"], ".2f")) for r in rows_in]
    return Table(("scheme", "resolutions", *_ERR_HEAD), tuple(rows), caption)


def _fe_table(c: dict) -> Table:
    backends = list(dict.fromkeys(r["backend"] for r in c["fe"]))
    rows = [(f"FE Q2P-1 ({r['backend']})", Num(r["n"], "d"), "interface-fitted" if r["conforming"] else "uniform",
             Num(r["ndofs"], "d"), *_errs(r["errors"]), Num(r["timings"]["wall_s"], ".2f"))
            for r in sorted(c["fe"], key=lambda r: (backends.index(r["backend"]), r["n"]))]
    return Table(("solver", "cells per side", "mesh", "DOFs", *_ERR_HEAD, "time (s)"), tuple(rows),
                 f"{c['label']}: finite-element errors (quadrature norms over the domain, degree 10: L1 = mean "
                 "absolute, L2 = RMS, Linf = maximum over the quadrature points; pressures at zero mean). "
                 "Non-dimensional.")


def _diff_table(c: dict) -> Table:
    rows = [(r["a"], r["b"], Num(r["nx"], "d"), Num(r["n"], "d"), *_errs(r["diff"])) for r in c["fd_vs_fe"]]
    return Table(("solution A", "solution B", "FD nodes", "FE cells", *_ERR_HEAD), tuple(rows),
                 f"{c['label']}: norms of A - B at the finest FD grid's staggered points (pressures at zero mean "
                 "over the FD cell centres). Compare with each solution's own error against the analytic one.")


def _finest(rows: list, res_key: str = "nx") -> dict:
    """Per label, the row at the finest resolution."""
    best: dict[str, dict] = {}
    for r in rows:
        if r["label"] not in best or r[res_key] > best[r["label"]][res_key]:
            best[r["label"]] = r
    return best


def _overview(num: dict) -> list:
    """Summary tables: finest-resolution L1 errors and observed orders of vx and p per case and scheme."""
    blocks = []
    cases = num["cases"]
    labels: list[str] = []
    for c in cases:
        for r in c["fd"]:
            if r["label"] not in labels:
                labels.append(r["label"])
    fe_labels: list[str] = []
    for c in cases:
        for r in c["fe"]:
            lab = f"FE Q2P-1 ({r['backend']})"
            if lab not in fe_labels:
                fe_labels.append(lab)
    for f in ("vx", "p"):
        header = ["scheme"]
        for c in cases:
            header += [f"{c['label']} L1", f"{c['label']} order"]
        rows = []
        for lab in labels + fe_labels:
            row: list = [lab]
            have = False
            for c in cases:
                if lab.startswith("FE "):
                    fin = {f"FE Q2P-1 ({r['backend']})": r for r in sorted(c["fe"], key=lambda r: r["n"])}
                    orders = {o["label"]: o for o in c["fe_orders"]}
                else:
                    fin = _finest(c["fd"])
                    orders = {o["label"]: o for o in c["fd_orders"]}
                if lab in fin:
                    row.append(Num(fin[lab]["errors"][f]["L1"]))
                    have = True
                else:
                    row.append("-")
                row.append(Num(orders[lab]["orders"][f]["L1"], ".2f") if lab in orders else "-")
            if have:
                rows.append(tuple(row))
        blocks.append(Table(tuple(header), tuple(rows),
                            f"L1 error of {f} at the finest resolution of each solver (FD: "
                            f"{max(num['config']['resolutions'])} nodes per side; FE: its finest mesh) and the "
                            "observed order (fitted log-log slope over all resolutions). Non-dimensional."))
    return blocks


def findings(num: dict) -> list[str]:
    """Plain-text findings derived from the numbers (which scheme wins where).

    Parameters
    ----------
    num : dict
        ``ReportData.numbers``.

    Returns
    -------
    list of str
    """
    out = []
    for c in num["cases"]:
        fin = _finest(c["fd"])
        if not fin:
            continue
        nx = max(r["nx"] for r in fin.values())
        markers = {k: r for k, r in fin.items() if r["kind"] == "markers"}
        grid_h = fin.get("grid-defined (harmonic)")
        parts = []
        for f in ("vx", "p"):
            if markers:
                best = min(markers.values(), key=lambda r: r["errors"][f]["L1"])
                worst = max(markers.values(), key=lambda r: r["errors"][f]["L1"])
                text = (f"{f}: best marker scheme {best['label']} (L1 {best['errors'][f]['L1']:.2e}), "
                        f"worst {worst['label']} ({worst['errors'][f]['L1']:.2e})")
                if grid_h:
                    text += f", grid-defined (harmonic) {grid_h['errors'][f]['L1']:.2e}"
                parts.append(text)
        orders = {o["label"]: o["orders"] for o in c["fd_orders"]}
        if orders:
            ov = [f"{k} {v['vx']['L1']:.2f}" for k, v in orders.items()]
            parts.append("observed vx L1 orders: " + ", ".join(ov))
        fe_fin = {}
        for r in sorted(c["fe"], key=lambda r: r["n"]):
            fe_fin[r["backend"]] = r
        for b, r in fe_fin.items():
            parts.append(f"FE Q2P-1 ({b}, {r['n']} x {r['n']} cells, "
                         f"{'interface-fitted' if r['conforming'] else 'uniform'} mesh): vx L1 "
                         f"{r['errors']['vx']['L1']:.2e}, p L1 {r['errors']['p']['L1']:.2e}")
        out.append(f"{c['label']} ({nx} x {nx} nodes): " + "; ".join(parts) + ".")
    fb = num["falling_block"]
    for r in fb.get("comparison", []):
        out.append(f"Falling block {r['model']} at {r['nodes']} nodes: first-step dt differs by "
                   f"{r['rel_dt_difference']:.2e} (relative) between {r['a']} and {r['b']}; sinking velocity by "
                   f"{r['rel_v_difference']:.2e}.")
    return out


def _slug(text: str) -> str:
    s = "".join(ch.lower() if ch.isalnum() else "-" for ch in text)
    return "-".join(filter(None, s.split("-")))



def _intro(num: dict) -> list:
    """Title, how the report was made, and the table of contents."""
    cfg, meta = num["config"], num["meta"]
    b: list = [Heading(1, f"fdmm verification report ({cfg['label']})", "top")]
    total = sum(v for k, v in num["timings"].items() if k in ("computation (total)", "figures", "html"))
    b.append(Para(f"Generated {meta['started']} by `fdmm report{' --quick' if cfg['label'] == 'quick' else ''}`; "
                  f"wall time {total:.1f} s. Benchmark quantities are non-dimensional (SolCx and SolKz on the "
                  "unit square, SolVI on [-1, 1]^2, g = (0, -1)); the falling block and the thermal models use "
                  "the SI units of their model files. See docs/report.md for how to read this report."))
    sections = [("Summary", "summary"), ("Run metadata", "metadata")]
    sections += [(c["label"], _slug(c["key"])) for c in num["cases"]]
    sections += [("Time-dependent cases", "time-dependent"), ("Failures", "failures"), ("Data files", "data")]
    b.append(Items(tuple(f"[{t}](#{a})" for t, a in sections)))
    return b


def _summary(num: dict) -> list:
    """The matrix, the findings and the overview tables."""
    cfg, meta = num["config"], num["meta"]
    b: list = [Heading(2, "Summary", "summary")]
    b.append(Para(f"Matrix: {len(num['cases'])} case variants x "
                  f"{len(cfg['samplings']) + len(meta['interpolators'])} FD schemes (grid-defined "
                  f"{', '.join(cfg['samplings'])}; markers: {', '.join(meta['interpolators'])}) x resolutions "
                  f"{', '.join(map(str, cfg['resolutions']))} nodes per side, {cfg['markers_per_cell']} markers per "
                  f"cell ({cfg['layout']} layout, seed {cfg['seed']}, {cfg['averaging']} viscosity averaging); "
                  f"finite elements: {', '.join(k for k, v in meta['fe_backends'].items() if v['available']) or 'none'}."
                  f" Failures: {len(num['failures'])}."))
    b.append(Items(tuple(findings(num))))
    b.extend(_overview(num))
    for note in num["notes"]:
        b.append(Para(f"Note: {note}"))
    return b


def _metadata(num: dict) -> list:
    """Versions, commit, machine and the wall time of each part."""
    meta = num["meta"]
    b: list = [Heading(2, "Run metadata", "metadata")]
    rows = [(k, str(v) if v is not None else "not installed") for k, v in meta["versions"].items()]
    git = meta["git"]
    rows.append(("git commit", f"{git['commit']}{' (uncommitted changes)' if git.get('dirty') else ''}"
                 if git else "not available"))
    m = meta["machine"]
    rows += [("platform", m["platform"]), ("processor", str(m["processor"] or m["machine"])),
             ("CPU count", str(m["cpu_count"])), ("numba threads", str(m["numba_threads"])),
             ("Python", meta["python"])]
    for k, v in meta["fe_backends"].items():
        rows.append((f"FE backend {k}", f"{'available' if v['available'] else 'not available'}: {v['reason']}"))
    b.append(Table(("item", "value"), tuple(rows), "Package versions, commit and machine."))
    b.append(Table(("part", "wall time (s)"), tuple((k, Num(v, ".2f")) for k, v in num["timings"].items()),
                   "Wall time of each part of the run."))
    return b


def _case_section(c: dict, figs: list[dict]) -> list:
    """One case variant: its parameters, FD / FE tables, differences and figures."""
    b: list = [Heading(2, c["label"], _slug(c["key"]))]
    params = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in c["params"].items())
    b.append(Para(f"Registry case `{c['case']}`: {c['description']}. Parameters: {params}. Domain "
                  f"[{c['domain'][0]:g}, {c['domain'][1]:g}] x [{c['domain'][2]:g}, {c['domain'][3]:g}]."))
    for note in c["notes"]:
        b.append(Para(f"Note: {note}"))
    b.append(Heading(3, "Finite-difference errors", _slug(c["key"] + "-fd")))
    b.append(_fd_table(c))
    b.append(Heading(3, "Observed orders", _slug(c["key"] + "-orders")))
    b.append(_orders_table(c["fd_orders"], f"{c['label']}: observed FD orders, the least-squares slope of "
                           "log(error) against log(h) over the listed resolutions (2 = second order)."))
    if c["fe"]:
        b.append(Heading(3, "Finite elements", _slug(c["key"] + "-fe")))
        b.append(_fe_table(c))
        if c["fe_orders"]:
            b.append(_orders_table(c["fe_orders"], f"{c['label']}: observed FE orders (slope against the "
                                   "element size over the listed cells per side)."))
    if c["fd_vs_fe"]:
        b.append(Heading(3, "FD vs FE at the FD points", _slug(c["key"] + "-diff")))
        b.append(_diff_table(c))
    if figs:
        b.append(Heading(3, "Figures", _slug(c["key"] + "-figures")))
        for f in figs:
            b.append(Figure(f["file"], f["title"], f["caption"]))
    return b


def _falling_block(fb: dict, figs: list[dict]) -> list:
    """The falling block's first step per scheme and the comparison of the schemes."""
    b: list = [Heading(3, "Falling block: first time step, mic vs sph-cubic", "falling-block")]
    if fb["rows"]:
        b.append(Table(("model", "nodes per side", "scheme", "markers", "dt (yr)", "v sink (cm/yr)", "time (s)"),
                       tuple((r["model"], Num(r["nodes"], "d"), r["scheme"], Num(r["markers"], "d"),
                              Num(r["dt_yr"], ".6g"), Num(r["v_sink_cm_yr"], ".6g"), Num(r["wall_s"], ".2f"))
                             for r in fb["rows"]),
                       f"First Stokes solve of each falling-block model (SI; {fb['per_cell']} markers per cell, "
                       f"{fb['averaging']} viscosity averaging): Courant time step and mean vertical velocity of "
                       "the block's markers (positive downward)."))
        if fb["comparison"]:
            b.append(Table(("model", "nodes per side", "schemes", "relative dt difference",
                            "relative velocity difference"),
                           tuple((r["model"], Num(r["nodes"], "d"), f"{r['a']} vs {r['b']}",
                                  Num(r["rel_dt_difference"]), Num(r["rel_v_difference"]))
                                 for r in fb["comparison"]),
                           "|dt_b - dt_a| / dt_a and the same for the sinking velocity (the paper reports about "
                           "1e-4 for the time step)."))
    for note in fb["notes"]:
        b.append(Para(f"Note: {note}"))
    for f in figs:
        b.append(Figure(f["file"], f["title"], f["caption"]))
    return b


def _thermal(th: dict, figs: list[dict]) -> list:
    """The diagnostics of each thermal model's steps."""
    b: list = [Heading(3, "Thermal models", "thermal")]
    figs_th = {f["file"]: f for f in figs}
    for tm in th["models"]:
        cols = [k for k in ("step", "time", "dt", "vrms", "T_mean", "T_max_change", "nu_top", "nu_bottom")
                if any(k in r for r in tm["rows"])]
        unit = "SI units: s, m/s, K" if tm["units"]["si"] else "non-dimensional"
        b.append(Para(f"`{tm['model']}`: {tm['description']} ({tm['nx']} x {tm['ny']} nodes, {tm['steps']} steps, "
                      f"interpolator {tm['interpolator']}; {unit})."))
        b.append(Table(tuple(cols), tuple(tuple(Num(r[k], "d" if k == "step" else ".5g") if k in r else "-"
                                                for k in cols) for r in tm["rows"]),
                       f"{tm['model']}: diagnostics of each step (the diagnostics.csv columns of fdmm run)."))
        f = figs_th.get(f"figures/thermal_{tm['model']}.png")
        if f:
            b.append(Figure(f["file"], f["title"], f["caption"]))
    if th.get("missing") and th["models"]:
        b.append(Para(f"Not shipped (skipped): {', '.join(th['missing'])}."))
    if not th["models"]:
        b.append(Para(f"Skipped: {th.get('skipped') or 'every thermal model failed (see failures)'}."))
    return b


def _failures_and_data(num: dict) -> list:
    """The failures table (or the note that there are none) and the list of data files."""
    b: list = [Heading(2, "Failures", "failures")]
    if num["failures"]:
        b.append(Table(("part", "what", "error"), tuple((f["part"], f["what"], f["error"]) for f in num["failures"]),
                       "Computations that failed; their numbers are missing from the tables above."))
    else:
        b.append(Para("None: every computation of the matrix finished with finite numbers."))
    b.append(Heading(2, "Data files", "data"))
    b.append(Links(tuple((name, desc) for name, desc in DATA_FILES.items()
                         if name != "data/thermal.csv" or num["thermal"]["models"])))
    return b


def build_blocks(data: ReportData, figures: list[dict]) -> list:
    """The report as a list of blocks (shared by the HTML and Markdown templates).

    Parameters
    ----------
    data : ReportData
    figures : list of dict
        From :func:`verification.report.figures.make_figures`.

    Returns
    -------
    list
    """
    num = data.numbers
    by_section: dict[str, list[dict]] = {}
    for f in figures:
        by_section.setdefault(f["section"], []).append(f)
    b = _intro(num) + _summary(num) + _metadata(num)
    for c in num["cases"]:
        b += _case_section(c, by_section.get(c["key"], []))
    b.append(Heading(2, "Time-dependent cases", "time-dependent"))
    b += _falling_block(num["falling_block"], by_section.get("falling_block", []))
    b += _thermal(num["thermal"], by_section.get("thermal", []))
    return b + _failures_and_data(num)
