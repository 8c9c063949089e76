"""The temperature change carried to the markers so that the grid sees the solved change
(``markers.increment_correction``, :func:`fdmm.subgrid.increment_to_markers`)."""

import math

import numpy as np
import pytest

from fdmm import interpolators
from fdmm import subgrid
from fdmm.grid import Grid
from fdmm.markers import Markers
from fdmm.stepping import Model
from fdmm.subgrid import SubgridError, increment_to_markers, subgrid_update

SCHEMES = ["mic", "mls", "sph-cubic", "sph-gaussian", "sph-quadratic", "sph-quintic"]


@pytest.fixture(scope="module")
def boundary_layers():
    """A change as an energy solve makes it in convection: cooling under the top wall, heating over the bottom."""
    grid = Grid(33, 33)
    X, Y = grid.coords("centres")
    change = -np.exp(-(1.0 - Y) / 0.04) + 0.5 * np.exp(-Y / 0.06) * (1.0 + 0.3 * np.cos(np.pi * X))
    return grid, change


def _markers(grid, layout):
    m = Markers.seed(grid, 16, layout, 1)
    m.sort(grid)
    return m


def _seen(it, m, grid, values):
    return it.to_grid(m, values, grid, "centres")


def test_without_sweeps_it_is_the_plain_interpolation(boundary_layers):
    grid, change = boundary_layers
    m, it = _markers(grid, "regular"), interpolators.create("mic", {})
    values, defect = increment_to_markers(change, m, grid, it, 0)
    np.testing.assert_array_equal(values, it.to_markers(change, grid, "centres", m))
    assert math.isnan(defect)


@pytest.mark.parametrize("layout", ["regular", "random"])
@pytest.mark.parametrize("name", SCHEMES)
def test_the_grid_sees_the_solved_change(boundary_layers, name, layout):
    # Measured at 33 nodes, 16 markers a cell: two sweeps shrink the largest defect 1.5-10x and the
    # heat the grid does not see 3-30x (mic and mls, regular: 3.4e-2 -> 3.4e-3, 1.6 % -> 0.05 %).
    grid, change = boundary_layers
    m, it = _markers(grid, layout), interpolators.create(name, {})
    plain = change - _seen(it, m, grid, it.to_markers(change, grid, "centres", m))
    values, defect = increment_to_markers(change, m, grid, it, 2)
    left = change - _seen(it, m, grid, values)
    assert defect == pytest.approx(np.abs(left).max(), rel=1e-12)  # the defect it reports is the grid's
    assert np.abs(left).max() < 0.7 * np.abs(plain).max()
    assert abs(left.sum()) < 0.5 * abs(plain.sum())
    _, defect4 = increment_to_markers(change, m, grid, it, 4)
    assert defect4 < defect  # every sweep taken shrinks it


def test_mic_removes_the_boundary_layers_loss(boundary_layers):
    # The plain round trip loses 1.6 % of the change's magnitude in heat (the cooling under the
    # top wall is seen smaller than solved); two sweeps leave 0.05 %.
    grid, change = boundary_layers
    m, it = _markers(grid, "regular"), interpolators.create("mic", {})
    scale = np.abs(change).sum()
    plain = _seen(it, m, grid, it.to_markers(change, grid, "centres", m))
    values, _ = increment_to_markers(change, m, grid, it, 2)
    assert abs((plain - change).sum()) / scale > 1e-2
    assert abs((_seen(it, m, grid, values) - change).sum()) / scale < 1e-3


class _Amplifying:
    """A scheme whose round trip triples a field: a defect correction on it diverges."""

    def __init__(self):
        self.inner = interpolators.create("mic", {})

    def to_markers(self, values, grid, location, markers):
        return self.inner.to_markers(values, grid, location, markers)

    def to_grid(self, markers, values, grid, location):
        return 3.0 * self.inner.to_grid(markers, values, grid, location)


def test_a_sweep_that_grows_the_defect_is_not_taken(boundary_layers):
    grid, change = boundary_layers
    m, it = _markers(grid, "regular"), _Amplifying()
    values, defect = increment_to_markers(change, m, grid, it, 3)
    np.testing.assert_array_equal(values, it.to_markers(change, grid, "centres", m))
    assert defect == pytest.approx(np.abs(change - it.to_grid(m, values, grid, "centres")).max())


@pytest.mark.parametrize("sweeps", [-1, 1.5, True])
def test_bad_sweeps_are_refused(boundary_layers, sweeps):
    grid, change = boundary_layers
    with pytest.raises(SubgridError, match="sweeps"):
        increment_to_markers(change, _markers(grid, "regular"), grid, interpolators.create("mic", {}), sweeps)


def test_subgrid_update_corrects_the_remaining_change(boundary_layers):
    grid, change = boundary_layers
    m, it = _markers(grid, "random"), interpolators.create("mic", {})
    T = 1.0 - m.y + 0.05 * np.sin(40.0 * m.x)  # a marker noise the grid does not see
    T_grid = it.to_grid(m, T, grid, "centres")
    ones = np.ones(len(m))
    plain = subgrid_update(m, T, T_grid, change, 1e-4, ones, ones, grid, it, 1.0)
    corrected = subgrid_update(m, T, T_grid, change, 1e-4, ones, ones, grid, it, 1.0, sweeps=2)
    np.testing.assert_array_equal(plain.dT_subgrid_markers, corrected.dT_subgrid_markers)
    assert math.isnan(plain.defect)
    miss = [np.abs(change - _seen(it, m, grid, r.dT_markers)).max() for r in (plain, corrected)]
    assert corrected.defect == pytest.approx(miss[1], rel=1e-9)  # the subgrid part is seen exactly
    assert miss[1] < 0.5 * miss[0]


@pytest.mark.parametrize("subgrid_diffusion", [0, 1])
def test_the_model_step_reports_the_defect(small_config, subgrid_diffusion):
    """A thermal model's step carries the corrected change and writes ``increment_defect``."""
    misses = {}
    for sweeps in (0, 2):
        model = Model(small_config("blankenbach-1a", [f"markers.increment_correction={sweeps}",
                                                       f"markers.subgrid_diffusion={subgrid_diffusion}"]))
        seen_before = model.interpolator.to_grid(model.markers, "T", model.grid, "centres")
        captured = {}
        original = subgrid.markers_temperature_step

        def step(mdl, fields, props, res, dt):
            row = original(mdl, fields, props, res, dt)
            after = mdl.interpolator.to_grid(mdl.markers, "T", mdl.grid, "centres")  # before the markers move
            captured["miss"] = np.abs(res.dT - (after - seen_before)).max()
            return row

        subgrid.markers_temperature_step, saved = step, original
        try:
            row = model.advance().row
        finally:
            subgrid.markers_temperature_step = saved
        misses[sweeps] = captured["miss"]
        if sweeps:  # the subgrid part is seen rho Cp-weighted, the grid's T unweighted: 1e-4 apart here
            assert row["increment_defect"] == pytest.approx(captured["miss"], rel=1e-3)
        else:
            assert "increment_defect" not in row
    assert misses[2] < 0.5 * misses[0]
