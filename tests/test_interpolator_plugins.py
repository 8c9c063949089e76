"""A third-party interpolator installed through the ``fdmm.interpolators`` entry-point group.

The test writes a throwaway distribution (a ``.dist-info`` directory with an
``entry_points.txt``) and its module into a temporary directory, puts that directory
on ``sys.path`` and clears the registry's plugin cache, exactly what ``pip install``
of a plugin package would leave behind.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.grid import Grid
from fdmm.markers import Markers

PLUGIN_MODULE = '''
"""A throwaway fdmm interpolator plugin: MIC with the 1-cell stencil by default."""

import dataclasses
from typing import Literal

from fdmm.interpolators.mic import MIC, MICParameters


@dataclasses.dataclass(frozen=True)
class HalfCellParameters(MICParameters):
    stencil: Literal["4-cell", "1-cell"] = "1-cell"


class HalfCellMIC(MIC):
    name = "mic-half"
    description = "test plugin: marker-in-cell with the 1-cell stencil by default"
    Parameters = HalfCellParameters


class ShadowMIC(MIC):
    name = "mic"
    description = "test plugin trying to replace the built-in mic"
'''

ENTRY_POINTS = """
[fdmm.interpolators]
mic-half = fdmm_test_plugin:HalfCellMIC
broken = fdmm_test_plugin_missing:Nope
mic = fdmm_test_plugin:ShadowMIC
"""


@pytest.fixture
def plugin_on_path(tmp_path, monkeypatch):
    (tmp_path / "fdmm_test_plugin.py").write_text(textwrap.dedent(PLUGIN_MODULE))
    info = tmp_path / "fdmm_test_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fdmm-test-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    monkeypatch.syspath_prepend(str(tmp_path))
    interpolators.clear_plugin_cache()
    yield tmp_path
    interpolators.clear_plugin_cache()
    monkeypatch.delitem(__import__("sys").modules, "fdmm_test_plugin", raising=False)


def test_plugin_is_discovered_and_usable(plugin_on_path):
    with pytest.warns(interpolators.InterpolatorPluginWarning) as record:
        names = interpolators.available()
    messages = [str(w.message) for w in record]
    assert any("broken" in m and "skipping" in m for m in messages)  # broken plugin: warned, skipped
    assert any("'mic' is registered twice" in m for m in messages)  # duplicate: warned
    assert "mic-half" in names and "broken" not in names
    assert names[:6] == ["mic", "sph-gaussian", "sph-quadratic", "sph-cubic", "sph-quintic", "mls"]

    cls = interpolators.get("mic-half")
    assert cls.__module__ == "fdmm_test_plugin"
    from fdmm.interpolators.mic import MIC

    assert interpolators.get("mic") is MIC  # the built-in keeps its name

    entry = next(e for e in interpolators.describe() if e["name"] == "mic-half")
    assert entry["parameters"] == {"empty": "error", "stencil": "1-cell", "boundary": "symmetric",
                                   "weighting": "marker"}
    assert "fdmm-test-plugin" in entry["origin"]

    grid = Grid(9, 9)
    markers = Markers.seed(grid, 16, "jittered", seed=1)
    values = 1.0 + markers.x * markers.y
    plugin = interpolators.create("mic-half", {"empty": "nearest"})
    builtin = interpolators.create("mic", {"stencil": "1-cell", "empty": "nearest"})
    np.testing.assert_array_equal(plugin.to_grid(markers, values, grid, "centres"),
                                  builtin.to_grid(markers, values, grid, "centres"))
    np.testing.assert_allclose(plugin.to_grid(markers, np.full(len(markers), 2.0), grid, "vx"), 2.0, rtol=1e-12)


def test_plugin_cache_is_cleared(plugin_on_path):
    with pytest.warns(interpolators.InterpolatorPluginWarning):
        assert "mic-half" in interpolators.available()
    interpolators.clear_plugin_cache()
    with pytest.warns(interpolators.InterpolatorPluginWarning):
        assert "mic-half" in interpolators.available()  # rescanned, found again


def test_no_plugin_after_uninstall():
    assert "mic-half" not in interpolators.available()
    with pytest.raises(interpolators.UnknownInterpolatorError, match="available: mic, "):
        interpolators.get("mic-half")


def test_plugin_that_exits_on_import_is_skipped(tmp_path, monkeypatch):
    # A plugin calling sys.exit while it is imported must not stop every fdmm command with its exit code.
    (tmp_path / "fdmm_exiting_plugin.py").write_text("import sys\nsys.exit(3)\n")
    info = tmp_path / "fdmm_exiting_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fdmm-exiting-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[fdmm.interpolators]\nexiting = fdmm_exiting_plugin:Nope\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    interpolators.clear_plugin_cache()
    try:
        with pytest.warns(interpolators.InterpolatorPluginWarning, match=r"skipping .*'exiting'.*SystemExit: 3"):
            names = interpolators.available()
        assert "exiting" not in names and "mic" in names
    finally:
        interpolators.clear_plugin_cache()
        monkeypatch.delitem(__import__("sys").modules, "fdmm_exiting_plugin", raising=False)
