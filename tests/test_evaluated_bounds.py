"""Evaluated expressions get the bounds literal numbers get, with the same key paths."""

from __future__ import annotations

import pytest

from fdmm.cli import main
from fdmm.config import ConfigError
from fdmm.stepping import Model

SMALL = ["domain.nx=11", "domain.ny=11", "markers.per_cell=4", "output.png=false", "output.paraview=false"]  # CLI run


def _error(small_config, model, extra):
    with pytest.raises(ConfigError) as info:
        Model(small_config(model, extra))
    return str(info.value)


def test_negative_temperature_from_an_expression_is_refused(small_config):
    # the literal -500 is refused when the file is read; the same value from an expression where it is used
    with pytest.raises(ConfigError, match=r"boundary.temperature.top.value: must be >= 0 K"):
        small_config("falling-block-thermal", ["boundary.temperature.top={kind='fixed', value=-500}"])
    msg = _error(small_config, "falling-block-thermal", ["boundary.temperature.top={kind='fixed', value='x*0 - 500'}"])
    assert "boundary.temperature.top.value: 'x*0 - 500' gives temperatures below 0 K (min -500 K)" in msg


def test_non_finite_boundary_values_name_the_side(small_config):
    msg = _error(small_config, "falling-block-thermal",
                 ["boundary.temperature.left={kind='flux', value='sqrt(y - 250e3)'}"])
    assert "boundary.temperature.left.value: 'sqrt(y - 250e3)' is not finite at 6 of 12 points" in msg
    msg = _error(small_config, "falling-block",
                 ["boundary.velocity.top={kind='velocity', vx='sqrt(x - 250e3) * 1e-9', vy=0}"])
    assert "boundary.velocity.top.vx: 'sqrt(x - 250e3) * 1e-9' is not finite at" in msg


def test_nan_layout_predicate_is_an_error_not_inside(small_config):
    msg = _error(small_config, "falling-block",
                 ["layout=[{shape='expression', material='block', where='sqrt(x - 250e3) > 100'}]"])
    assert "layout[0].where: 'sqrt(x - 250e3) > 100' is not finite at" in msg
    assert "first at (x, y) = (" in msg


def test_the_cli_reports_it_in_one_line(tmp_path, capsys):
    code = main(["run", "falling-block-thermal", *[f"--set={s}" for s in SMALL],
                 "--set=boundary.temperature.top={kind='fixed', value='x*0 - 500'}", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("fdmm: error: model") and "below 0 K" in err and "Traceback" not in err
