"""HTML and Markdown of the verification report, rendered from Jinja2 templates.

Both documents are rendered from one list of blocks (:func:`verification.report.document.build_blocks`)
by ``templates/report.html.j2`` and ``templates/report.md.j2``, in which each block's ``kind``
names a macro. The HTML is self-contained: inline CSS, no scripts, images as relative links
to ``figures/*.png`` next to it, so the folder opens offline (copy it whole).
"""

from __future__ import annotations

import html
import os
import re
import time
from pathlib import Path

import jinja2
import numpy as np
from markupsafe import Markup

from fdmm.io import write_text

from .config import ReportData
from .document import build_blocks

_CSS = """
body { font-family: sans-serif; max-width: 1400px; margin: 1em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.4em 0 1.2em 0; font-size: 0.85em; }
caption { caption-side: bottom; text-align: left; font-size: 0.9em; color: #444; padding-top: 0.3em; }
th, td { border: 1px solid #bbb; padding: 2px 6px; }
th { background: #eee; }
td.num { text-align: right; font-family: monospace; }
figure { margin: 1em 0 2em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #333; max-width: 1100px; }
code { background: #f4f4f4; padding: 0 2px; }
"""


def _esc(text) -> Markup:
    """HTML-escape text (quotes too), as markup the template does not escape again."""
    return Markup(html.escape(str(text)))


def _inline(text: str) -> Markup:
    """Escape text; turn ``[label](#anchor)`` links and `code` spans into HTML."""
    out = html.escape(text, quote=False)
    out = re.sub(r"\[([^\]]+)\]\((#[^)]+)\)", r'<a href="\2">\1</a>', out)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return Markup(out)


def _md_cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.PackageLoader("fdmm.verification.report", "templates"),
                             autoescape=jinja2.select_autoescape(["html.j2"]), trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True, undefined=jinja2.StrictUndefined)
    env.filters.update(esc=_esc, inline=_inline, md_cell=_md_cell)
    return env


def render_html(blocks: list) -> str:
    """Render blocks as a self-contained HTML page (no scripts, no network assets).

    Parameters
    ----------
    blocks : list
        From :func:`verification.report.document.build_blocks`.

    Returns
    -------
    str
    """
    title = next((blk.text for blk in blocks if blk.kind == "heading"), "report")
    return _environment().get_template("report.html.j2").render(blocks=blocks, title=title, css=_CSS)


def render_markdown(blocks: list) -> str:
    """Render blocks as GitHub-flavoured Markdown (the twin of :func:`render_html`).

    Parameters
    ----------
    blocks : list
        From :func:`verification.report.document.build_blocks`.

    Returns
    -------
    str
    """
    return _environment().get_template("report.md.j2").render(blocks=blocks)


def write_index(data: ReportData, figures: list[dict], out: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``out/index.html`` and its Markdown twin ``out/index.md`` (atomically).

    Parameters
    ----------
    data : ReportData
    figures : list of dict
        From :func:`verification.report.figures.make_figures`.
    out : path-like
        Report folder.

    Returns
    -------
    (pathlib.Path, pathlib.Path)
        The HTML and Markdown files.
    """
    out = Path(out)
    t0 = time.perf_counter()
    data.numbers["timings"].setdefault("html", 0.0)
    blocks = build_blocks(data, figures)
    h = write_text(out / "index.html", render_html(blocks))
    m = write_text(out / "index.md", render_markdown(blocks))
    data.numbers["timings"]["html"] = time.perf_counter() - t0
    return h, m


def check_finite(blocks: list) -> list[str]:
    """Numeric cells that are not finite.

    Parameters
    ----------
    blocks : list
        From :func:`verification.report.document.build_blocks`.

    Returns
    -------
    list of str
        One entry per non-finite cell (empty when the report is clean).
    """
    bad = []
    for blk in blocks:
        if blk.kind == "table":
            for row in blk.rows:
                for cell in row:
                    if getattr(cell, "numeric", False) and not np.isfinite(float(cell.value)):
                        bad.append(f"{blk.caption[:60]}: {cell.value}")
    return bad
