"""SolCx with markers across its grid-aligned viscosity jump (docs/marker-verification.md, issue #17 item 6).

``mic`` with ``weighting = "quadrant"`` gives each quadrant of a point's stencil the tent's
area share, whatever the number of markers in it, so a node on the jump gets the harmonic
mean of the two sides with equal shares, as the grid-defined control-volume sampling does.
These tests check the mechanism on the interpolator alone and the SolCx errors it gives.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.cli import main
from fdmm.grid import Grid
from fdmm.interpolators.errors import ParameterError
from fdmm.markers import Markers
from fdmm.verification.cases import CaseError, get as get_case
from fdmm.verification.fd import grid_materials, marker_materials, parse_interpolator, run_case

QUADRANT = {"stencil": "1-cell", "weighting": "quadrant"}
CONTRAST = 1e6


def _step(x):
    """SolCx's viscosity profile: 1 left of x = 0.5, CONTRAST right of it."""
    return np.where(x < 0.5, 1.0, CONTRAST)


def _random_markers(grid, per_cell=16, seed=0):
    m = Markers.seed(grid, per_cell, "random", seed)
    m.sort(grid)
    return m


@pytest.mark.parametrize("weighting", ["marker", "quadrant"])
def test_node_on_jump_gets_equal_shares_only_with_quadrant_weighting(weighting):
    # 20 x 20 cells, jump on the node column x = 0.5; the exact control-volume harmonic mean there
    # is 2 / (1 + 1 / CONTRAST). Random markers give the two sides unequal weights with "marker".
    grid = Grid(21, 21)
    m = _random_markers(grid)
    scheme = interpolators.create("mic", {"stencil": "1-cell", "weighting": weighting})
    eta_s = scheme.to_grid(m, _step(m.x), grid, "nodes", "harmonic")
    on_jump = eta_s[:, 10]
    exact = 2.0 / (1.0 + 1.0 / CONTRAST)
    err = np.abs(on_jump / exact - 1.0).max()
    if weighting == "quadrant":
        assert err < 1e-12, on_jump  # also where a quadrant is empty (12 on this grid), by extrapolation
    else:
        assert err > 0.05, "random markers were expected to give the two sides unequal shares"
    # off the jump every node and centre sees one material only, with either weighting
    off = np.arange(grid.xv.size) != 10
    np.testing.assert_allclose(eta_s[:, off], np.broadcast_to(_step(grid.xv[off]), eta_s[:, off].shape), rtol=1e-12)
    eta_n = scheme.to_grid(m, _step(m.x), grid, "centres", "harmonic")
    np.testing.assert_allclose(eta_n, np.broadcast_to(_step(grid.xc), eta_n.shape), rtol=1e-12)


@pytest.mark.parametrize("vertical", [True, False])
def test_single_empty_quadrant_takes_its_own_side(vertical):
    # One node on a jump (vertical or horizontal); the markers of one of its quadrants removed: that
    # quadrant's mean is extrapolated from the other three and lands on its own side of the jump (a
    # renormalisation over three quadrants would give the sides 1/3 and 2/3).
    grid = Grid(11, 11)
    m = _random_markers(grid)

    def profile(x, y):
        return _step(x if vertical else y)

    scheme = interpolators.create("mic", QUADRANT)
    scheme.to_grid(m, profile(m.x, m.y), grid, "nodes", "harmonic")
    before = scheme.diagnostics["empty_quadrants"]
    u, v = m.x - 0.5, m.y - 0.5
    hole = (u < 0) & (v < 0) & (u >= -0.5 * grid.dx) & (v >= -0.5 * grid.dy)
    assert hole.any()
    mk = Markers(m.x[~hole], m.y[~hole])
    mk.sort(grid)
    eta_s = scheme.to_grid(mk, profile(mk.x, mk.y), grid, "nodes", "harmonic")
    assert scheme.diagnostics["empty_quadrants"] == before + 1
    assert eta_s[5, 5] == pytest.approx(2.0 / (1.0 + 1.0 / CONTRAST), rel=1e-12)


def test_quadrant_weighting_reproduces_linear_fields_on_a_lattice_and_stays_bounded():
    grid = Grid(9, 7, 0.0, 2.0, 0.0, 1.0)
    lattice = Markers.seed(grid, 16, "regular")
    lattice.sort(grid)
    rnd = _random_markers(grid, 9, seed=4)
    scheme = interpolators.create("mic", {**QUADRANT, "empty": "nearest"})  # a corner quadrant may be empty
    for loc in ("nodes", "centres", "vx", "vy"):
        X, Y = grid.coords(loc)
        inner = (X > grid.x0) & (X < grid.x1) & (Y > grid.y0) & (Y < grid.y1)
        got = scheme.to_grid(lattice, 1.0 + 2.0 * lattice.x - 3.0 * lattice.y, grid, loc)
        np.testing.assert_allclose(got[inner], (1.0 + 2.0 * X - 3.0 * Y)[inner], rtol=0, atol=1e-12)
        vals = np.sin(3 * rnd.x) + rnd.y
        got = scheme.to_grid(rnd, vals, grid, loc)
        assert vals.min() - 1e-12 <= got.min() and got.max() <= vals.max() + 1e-12
        np.testing.assert_allclose(scheme.to_grid(rnd, np.full(len(rnd), 2.5), grid, loc), 2.5, rtol=1e-14)


def test_default_weighting_is_unchanged():
    assert interpolators.create("mic").params.weighting == "marker"
    with pytest.raises(ParameterError, match="weighting"):
        interpolators.create("mic", {"weighting": "volume"})


N = 101          # the resolution: jump on the node column x = 0.5
K = 16           # random markers per cell (160 000 markers, seed 0)
FACTOR = 3.0     # "within 3x of the harmonic grid-defined errors"


@functools.lru_cache(maxsize=None)
def _errors(case_name: str, radius: float | None, spec: str | None) -> dict:
    params = {} if radius is None else {"radius": radius}
    if spec is None:
        return run_case(case_name, N, sampling="harmonic", **params)[0]["errors"]
    case = get_case(case_name)
    mat, _ = marker_materials(case, case.grid(N), spec, K, 0, "random", "harmonic",
                              interpolator_params={"empty": "nearest"}, **params)
    return run_case(case_name, N, materials=mat, **params)[0]["errors"]


QUADRANT_SPEC = "mic:stencil=1-cell,weighting=quadrant"


@pytest.mark.parametrize("norm", ["L1", "L2"])
def test_solcx_with_markers_within_factor_3_of_harmonic_grid(norm):
    """Measured (seed 0): vx 0.97, vy 0.97, p 1.51 (L1); vx 0.97, p 1.48 (L2) x the grid-defined errors.

    The classical weighting of the same stencil gives p 16x (L1) and 74x (L2); 4-cell schemes ~140x.
    """
    ref = _errors("solcx", None, None)
    got = _errors("solcx", None, QUADRANT_SPEC)
    for field in ("vx", "vy", "p"):
        ratio = got[field][norm] / ref[field][norm]
        assert ratio <= FACTOR, f"SolCx {field} {norm}: {ratio:.2f} x the harmonic grid-defined error"


@pytest.mark.parametrize("case_name, radius", [("solkz", None), ("solvi", 0.2), ("solvi", 0.5)])
def test_quadrant_weighting_does_not_degrade_the_other_cases(case_name, radius):
    """Quadrant against marker weighting of the 1-cell MIC (measured ratios of the L1 errors, seed 0):
    SolKz vx 0.62, p 0.69; SolVI R = 0.2 vx 1.17, p 0.97; R = 0.5 vx 0.95, p 1.01.
    """
    new = _errors(case_name, radius, QUADRANT_SPEC)
    old = _errors(case_name, radius, "mic:stencil=1-cell")
    for field in ("vx", "p"):
        assert new[field]["L1"] <= 1.5 * old[field]["L1"], (case_name, radius, field, new, old)


def test_parse_interpolator_spec():
    assert parse_interpolator("mls") == ("mls", None)
    assert parse_interpolator("mic:stencil=1-cell, weighting=quadrant") == (
        "mic", {"stencil": "1-cell", "weighting": "quadrant"})
    assert parse_interpolator("sph-cubic:h_factor=0.5")[1] == {"h_factor": 0.5}
    with pytest.raises(CaseError, match="key=value"):
        parse_interpolator("mic:stencil")


def test_verify_accepts_interpolator_parameters(capsys):
    assert main(["verify", "solcx", "--nx", "21", "--interpolator", QUADRANT_SPEC, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["interpolator"] == "mic"
    assert out["interpolator_params"] == {"stencil": "1-cell", "weighting": "quadrant"}
    assert out["markers"]["diagnostics"]["empty_quadrants"] >= 0
    # at 21 nodes (jump on a node column) the eta field is exactly the grid-defined one unless a quadrant is empty
    case = get_case("solcx")
    grid = case.grid(21)
    mat, info = marker_materials(case, grid, QUADRANT_SPEC, 16, 0, "jittered")
    ref = grid_materials(case, grid)
    np.testing.assert_allclose(mat["eta_s"], ref["eta_s"], rtol=1e-10)
    np.testing.assert_allclose(mat["eta_n"], ref["eta_n"], rtol=1e-10)
