"""`fdmm report`: the quick report runs end to end and its tables, figures and data are sound.

The module fixture runs exactly the documented CI command, ``fdmm report --quick --out DIR``
(no test-only subset), once, as a subprocess; the tests then read what it wrote. The
remaining tests exercise the pieces on tiny inputs (failure recording, the non-finite cell
check, the orders fit, the registry iteration, the thermal path on a model dict).
"""

from __future__ import annotations

import csv
import json
import math
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from fdmm.verification import cases
from fdmm.verification.report import config as vr
from fdmm.verification.report.compute import compute
from fdmm.verification.report.document import Num, Table, build_blocks
from fdmm.verification.report.render import check_finite, render_html, render_markdown
from fdmm.verification.report.storage import write_data
from fdmm.verification.report import timedep
from fdmm.verification.report.timedep import run_thermal, thermal

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
QUICK_LIMIT_S = 300.0  # the brief: --quick finishes within 5 minutes on two cores


class _Index(HTMLParser):
    """Collects numeric cells, all cells, image sources, links and script tags of index.html."""

    def __init__(self):
        super().__init__()
        self.num_cells: list[str] = []
        self.cells: list[str] = []
        self.imgs: list[str] = []
        self.links: list[str] = []
        self.scripts = 0
        self.tables = 0
        self.headings: list[str] = []
        self._cell: list[str] | None = None
        self._num = False
        self._heading: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "td":
            self._cell, self._num = [], "num" in (a.get("class") or "").split()
        elif tag == "img":
            self.imgs.append(a.get("src", ""))
        elif tag == "a" and "href" in a:
            self.links.append(a["href"])
        elif tag == "script":
            self.scripts += 1
        elif tag == "table":
            self.tables += 1
        elif tag in ("h1", "h2", "h3"):
            self._heading = []
        elif tag == "link":
            self.links.append(a.get("href", ""))

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            text = "".join(self._cell).strip()
            self.cells.append(text)
            if self._num:
                self.num_cells.append(text)
            self._cell = None
        elif tag in ("h1", "h2", "h3") and self._heading is not None:
            self.headings.append("".join(self._heading).strip())
            self._heading = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._heading is not None:
            self._heading.append(data)


@pytest.fixture(scope="module")
def index(quick_report):
    parser = _Index()
    parser.feed((quick_report["out"] / "index.html").read_text(encoding="utf-8"))
    return parser


@pytest.fixture(scope="module")
def numbers(quick_report):
    return json.loads((quick_report["out"] / "data" / "report.json").read_text(encoding="utf-8"))


def test_quick_report_runs_without_failures(quick_report, numbers):
    proc = quick_report["proc"]
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert numbers["failures"] == [], numbers["failures"]
    assert numbers["config"]["label"] == "quick"
    assert quick_report["wall"] < QUICK_LIMIT_S, f"quick report took {quick_report['wall']:.0f} s"


def test_failures_section_is_visible_and_empty(quick_report, index):
    html = (quick_report["out"] / "index.html").read_text(encoding="utf-8")
    assert 'id="failures"' in html
    assert "None: every computation of the matrix finished with finite numbers." in html


def test_every_table_cell_is_finite(index):
    assert index.tables >= 10
    assert len(index.num_cells) > 500
    for text in index.num_cells:
        value = float(text)  # raises on anything that is not one number
        assert math.isfinite(value), text
    for text in index.cells:
        assert not re.fullmatch(r"[+-]?(nan|inf|infinity)", text.strip().lower()), text


def test_every_image_exists_and_is_a_png(quick_report, index):
    out = quick_report["out"]
    assert len(index.imgs) >= 5 * len(vr.case_variants())
    for src in index.imgs:
        assert not re.match(r"^[a-z]+:", src) and not src.startswith("/"), f"not a relative link: {src}"
        path = out / src
        assert path.is_file(), src
        data = path.read_bytes()
        assert len(data) > 1000 and data[:8] == PNG_MAGIC, src


def test_html_opens_offline(quick_report, index):
    assert index.scripts == 0
    for href in index.links:
        assert not re.match(r"^(https?:)?//", href), f"network link: {href}"
        if not href.startswith("#"):
            assert (quick_report["out"] / href).is_file(), href


def test_every_registry_case_appears(numbers, index):
    reported = {c["case"] for c in numbers["cases"]}
    assert reported == set(cases.available())
    labels = [v.label for v in vr.case_variants()]
    assert [c["label"] for c in numbers["cases"]] == labels
    for label in labels:
        assert label in index.headings
    assert "SolVI R = 0.2" in labels and "SolVI R = 0.5" in labels


def test_every_scheme_row_is_present(numbers):
    expected = {"grid-defined (harmonic)", "grid-defined (point)", "mic", "sph-cubic", "mls"}
    for c in numbers["cases"]:
        assert {r["label"] for r in c["fd"]} == expected, c["label"]
        assert {r["nx"] for r in c["fd"]} == {21, 41, 81}
        assert {o["label"] for o in c["fd_orders"]} == expected
        assert any(r["backend"] == "skfem" for r in c["fe"]), c["label"]


def test_grid_defined_orders_match_the_documented_ones(numbers):
    # docs/stokes.md: harmonic sampling is second order on SolCx and SolKz; point sampling first order on SolCx.
    orders = {(c["case"], o["label"]): o["orders"] for c in numbers["cases"] if c["case"] != "solvi"
              for o in c["fd_orders"]}
    assert orders[("solcx", "grid-defined (harmonic)")]["vx"]["L1"] > 1.8
    assert 0.8 < orders[("solcx", "grid-defined (point)")]["vx"]["L1"] < 1.2
    assert orders[("solkz", "grid-defined (harmonic)")]["p"]["L1"] > 1.8


def test_markdown_twin_references_the_same_images(quick_report, index):
    md = (quick_report["out"] / "index.md").read_text(encoding="utf-8")
    md_imgs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert md_imgs and sorted(md_imgs) == sorted(index.imgs)
    for label in (v.label for v in vr.case_variants()):
        assert f"## {label}" in md


def test_data_files_parse(quick_report, numbers):
    data = quick_report["out"] / "data"
    for name in ("fd_errors.csv", "fd_orders.csv", "fe_errors.csv", "fe_orders.csv", "fd_vs_fe.csv",
                 "profiles.csv", "falling_block.csv"):
        with open(data / name, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        assert rows, name
        for row in rows:
            for key, value in row.items():
                if key.endswith(("_L1", "_L2", "_Linf")) or key in ("value", "dt_s", "v_sink_m_s"):
                    assert math.isfinite(float(value)), (name, key, value)
    fd_rows = list(csv.DictReader(open(data / "fd_errors.csv", newline="", encoding="utf-8")))
    assert len(fd_rows) == sum(len(c["fd"]) for c in numbers["cases"])
    assert numbers["meta"]["versions"]["numpy"] and numbers["meta"]["machine"]["cpu_count"]
    assert all(k in numbers["meta"]["versions"] for k in ("numpy", "scipy", "numba", "scikit-fem", "fdmm"))
    assert numbers["timings"]["computation (total)"] > 0


def test_falling_block_and_thermal_sections(numbers):
    fb = numbers["falling_block"]
    assert {r["scheme"] for r in fb["rows"]} == {"mic", "sph-cubic"}
    for c in fb["comparison"]:
        assert 0 <= c["rel_dt_difference"] < 0.1
    th = numbers["thermal"]
    assert th["models"] or th["skipped"]


# ----------------------------------------------------------------------------- pieces
def test_case_variants_iterate_the_registry():
    variants = vr.case_variants()
    assert [v.case for v in variants if not v.params] == [n for n in cases.available()
                                                          if cases.get(n).variants == ({},)]
    assert {v.case for v in variants} == set(cases.available())
    assert len({v.key for v in variants}) == len(variants)
    assert [v.key for v in vr.case_variants(["solvi"])] == ["solvi-R0.2", "solvi-R0.5"]
    with pytest.raises(ValueError, match="allowed"):
        vr.case_variants(["nope"])


def test_fitted_orders_recover_a_known_slope():
    hs = [0.1, 0.05, 0.025]
    errs = [{f: {n: 3.0 * h ** 2 for n in vr.NORMS} for f in vr.FIELDS} for h in hs]
    orders = vr.fitted_orders(hs, errs)
    assert all(abs(orders[f][n] - 2.0) < 1e-12 for f in vr.FIELDS for n in vr.NORMS)
    errs[1]["p"]["L1"] = 0.0
    with pytest.raises(FloatingPointError):
        vr.fitted_orders(hs, errs)


def test_parse_scheme():
    assert vr.parse_scheme("mic") == ("mic", {})
    assert vr.parse_scheme("mic:stencil=1-cell,h=0.5,k=3") == ("mic", {"stencil": "1-cell", "h": 0.5, "k": 3})
    with pytest.raises(ValueError):
        vr.parse_scheme("mic:stencil")


def test_non_finite_cells_are_detected():
    blocks = [Table(("a", "b"), (("x", Num(1.0)), ("y", Num(float("nan"))))), ]
    assert check_finite(blocks) and "nan" in render_html(blocks) and "nan" in render_markdown(blocks)


def test_a_failed_computation_is_recorded_and_shown(tmp_path):
    cfg = vr.ReportConfig.quick(resolutions=(11, 21), interpolators=("mic", "no-such-scheme"), cases=("solkz",),
                                fe_backends=("skfem",), fe_resolutions=(4, 8), map_points=10, profile_points=11,
                                falling_block_sizes=(), thermal_steps=0)
    data = compute(cfg)
    assert [f["what"] for f in data.failures] == ["interpolator no-such-scheme"]
    assert {r["label"] for r in data.numbers["cases"][0]["fd"]} == {"grid-defined (harmonic)",
                                                                     "grid-defined (point)", "mic"}
    blocks = build_blocks(data, [])
    assert not check_finite(blocks)
    html = render_html(blocks)
    assert "no-such-scheme" in html.split('id="failures"')[1]
    files = write_data(data, tmp_path)
    assert all(p.is_file() for p in files)
    assert json.loads((tmp_path / "data" / "report.json").read_text())["failures"][0]["part"] == "setup"


def test_thermal_steps_on_a_model_dict():
    from fdmm.config import load_model

    raw = load_model("falling-block").to_dict()
    raw["model"]["name"] = "thermal-test"
    raw["physics"]["energy"] = True
    for mat in raw["materials"].values():
        mat.update(conductivity=3.0, heat_capacity=1000.0)
    raw["materials"]["mantle"]["temperature"] = 1500.0
    raw["materials"]["block"]["temperature"] = 1000.0
    raw["boundary"]["temperature"] = {"top": {"kind": "fixed", "value": 1000.0},
                                      "bottom": {"kind": "fixed", "value": 1500.0}}
    numbers, arrays = run_thermal(raw, steps=2, max_nodes=15)
    assert numbers["steps"] == 2 and numbers["nx"] == 15 and len(numbers["rows"]) == 2
    assert arrays["T"].shape == (14, 14) and np.all(np.isfinite(arrays["T"]))
    assert arrays["T0"].min() >= 1000.0 - 1e-9


def test_thermal_absent_is_a_note_not_a_failure(monkeypatch):
    monkeypatch.setattr(timedep, "THERMAL_MODELS", ("no-such-thermal-model",))
    rec = vr.Recorder(None)
    out, arrays = thermal(vr.ReportConfig.quick(), rec)
    assert out["models"] == [] and "no thermal model shipped" in out["skipped"]
    assert rec.failures == [] and arrays == {}
