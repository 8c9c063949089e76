"""The time step of a model at rest: round-off velocities are not motion, and the step stays bounded."""

from __future__ import annotations

import numpy as np
import pytest

from fdmm.config.units import YEAR
from fdmm.stepping import AT_REST, Model

EQUAL = ["materials.block.density=3200"]  # block as dense as the mantle: nothing should move


def test_round_off_flow_is_at_rest_and_steps_to_the_end_time(small_config):
    model = Model(small_config("falling-block", EQUAL))
    row = model.advance(model.config.time.end_time).row
    snap = model.snapshot()
    assert 0 < row["vmax"] < AT_REST * model.velocity_scale(snap.fields)  # measured 2e-23 of 8e-6 m/s
    assert row["dt"] == pytest.approx(20e6 * YEAR, rel=1e-12)  # the model's end_time = "20 Myr", one step


def test_moving_model_is_not_at_rest(small_config):
    model = Model(small_config("falling-block"))
    snap = model.snapshot()
    assert snap.solution.vmax() > 1e5 * AT_REST * model.velocity_scale(snap.fields)  # measured 1e-4 of it
    dt = model.time_step(snap.solution, None, snap.fields)
    assert dt < 1e6 * YEAR  # the Courant step, not the end time


def test_at_rest_without_a_bound_is_an_error(small_config):
    model = Model(small_config("falling-block", EQUAL))
    snap = model.snapshot()
    with pytest.raises(RuntimeError, match="at rest.*set time.max_dt or time.end_time"):
        model.time_step(snap.solution, None, snap.fields)
    capped = Model(small_config("falling-block", EQUAL + ["time.max_dt='1 Myr'"]))
    assert capped.time_step(snap.solution, None, snap.fields) == pytest.approx(1e6 * YEAR, rel=1e-12)


def test_thermal_model_at_rest_steps_by_the_diffusion_time(small_config):
    model = Model(small_config("falling-block-thermal", EQUAL))
    snap = model.snapshot()
    g, f = model.grid, snap.fields
    expected = min(g.dx, g.dy) ** 2 * np.min(f.rhocp) / np.max(f.k)
    assert model.time_step(snap.solution, None, snap.fields) == pytest.approx(expected, rel=1e-12)


def test_slow_flow_beside_a_very_weak_zone_is_motion_not_rest(small_config):
    """A block 1e12 times less viscous than the mantle: the velocity scale (least viscosity) is 8e6 m/s, the
    true flow (about 1e-10 m/s) is below AT_REST of it, but a lateral density variation always drives flow."""
    model = Model(small_config("falling-block", ["materials.block.viscosity=1e9"], nodes=11))
    snap = model.snapshot()
    assert snap.solution.vmax() < AT_REST * model.velocity_scale(snap.fields)
    assert not model.density_layered(snap.fields)
    dt = model.time_step(snap.solution, 20e6 * YEAR, snap.fields)
    assert dt < 5e6 * YEAR  # the Courant step, not the time left
