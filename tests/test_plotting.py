"""Run snapshots (pixels drawn directly, the background kept between frames), and kernels with a serial twin."""

from __future__ import annotations

import io

import numba
import numpy as np
import pytest
from PIL import Image

from fdmm import threads
from fdmm.kernels import ParallelKernel, parallel_njit
from fdmm.plotting import (COLORMAPS, SnapshotPlotter, colormap, colormaps_from_matplotlib, nice_ticks, plot_snapshot,
                           png_bytes, snapshot_frame)
from fdmm.runner import output_fields
from fdmm.stepping import Model


def _pixels(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=float)


def test_a_reused_figure_draws_each_frame_as_a_fresh_one_would(small_config, tmp_path):
    model = Model(small_config("falling-block", nodes=21, per_cell=16))
    first = snapshot_frame(model, *output_fields(model, model.advance()), model.time)
    for _ in range(8):
        result = model.advance()
    later = snapshot_frame(model, *output_fields(model, result), model.time)
    plotter = SnapshotPlotter()
    plotter.plot(tmp_path / "a.png", first)
    plotter.plot(tmp_path / "b.png", later)
    plot_snapshot(tmp_path / "fresh.png", model, *output_fields(model, result), model.time)
    a, b, fresh = (_pixels(tmp_path / n) for n in ("a.png", "b.png", "fresh.png"))
    assert a.shape == b.shape == fresh.shape
    moved = np.abs(a - b).mean()
    assert moved > 0.5  # the block fell: the second frame is not the first one again
    assert np.abs(b - fresh).mean() < 0.25 * moved  # and it is what a fresh figure shows (up to layout)


def test_a_frame_of_another_layout_gets_a_new_figure(small_config, tmp_path):
    small = Model(small_config("falling-block", nodes=13))
    large = Model(small_config("falling-block", nodes=21))
    plotter = SnapshotPlotter()
    plotter.plot(tmp_path / "s.png", snapshot_frame(small, *output_fields(small, small.advance()), 0.0))
    plotter.plot(tmp_path / "l.png", snapshot_frame(large, *output_fields(large, large.advance()), 0.0))
    fresh = tmp_path / "f.png"
    plot_snapshot(fresh, large, *output_fields(large, large.snapshot()), 0.0)
    assert _pixels(tmp_path / "l.png").shape == _pixels(fresh).shape


def test_a_constant_field_gets_a_readable_colour_range(small_config, tmp_path):
    model = Model(small_config("falling-block", nodes=13))  # one viscosity everywhere
    frame = snapshot_frame(model, *output_fields(model, model.advance()), 0.0)
    plotter = SnapshotPlotter()
    plotter.plot(tmp_path / "c.png", frame)
    lo, hi = plotter.limits["eta"]
    value = float(frame.panels[1].values.flat[0])
    assert lo < value < hi and (hi - lo) == pytest.approx(0.02 * abs(value))


def test_png_bytes_decode_to_the_pixels_given():
    rgb = np.random.default_rng(0).integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    rgb[2:5, 3:9] = (10, 200, 30)
    decoded = np.asarray(Image.open(io.BytesIO(png_bytes(rgb))))
    assert decoded.shape == rgb.shape and np.array_equal(decoded, rgb)
    with pytest.raises(ValueError, match="height x width x 3"):
        png_bytes(rgb[..., 0])


def test_stored_colour_maps_are_matplotlibs():
    stored = {name: colormap(name) for name in COLORMAPS}
    fresh = colormaps_from_matplotlib()
    assert set(stored) == set(fresh)
    for name in COLORMAPS:
        assert np.array_equal(stored[name], fresh[name]), name
    with pytest.raises(ValueError, match="allowed: cividis, inferno, magma, viridis"):
        colormap("jet")


@pytest.mark.parametrize("lo, hi", [(0.0, 400.0), (-2.0, 402.0), (3200.0, 3300.0), (20.79, 21.21), (-1e-3, 2e-3),
                                    (1e21, 1e23)])
def test_nice_ticks_are_round_and_inside(lo, hi):
    ticks = nice_ticks(lo, hi, 5)
    assert 2 <= ticks.size <= 6
    assert np.all((ticks >= lo) & (ticks <= hi))
    step = np.diff(ticks)
    assert np.allclose(step, step[0])
    mantissa = step[0] / 10.0 ** np.floor(np.log10(step[0]))
    assert any(np.isclose(mantissa, m) for m in (1.0, 2.0, 2.5, 5.0))


def test_a_velocity_panel_shows_arrows_and_a_thermal_one_isotherms(small_config, tmp_path):
    """The overlays are drawn where they belong: white arrow pixels on the velocity panel, black
    isotherm pixels on the temperature panel, neither elsewhere."""
    model = Model(small_config("falling-block-thermal", nodes=21))
    frame = snapshot_frame(model, *output_fields(model, model.advance()), 0.0)
    plotter = SnapshotPlotter()
    rgb = plotter.render(frame)
    boxes = dict(zip((p.key for p in frame.panels), plotter.boxes()))

    def inside(key):
        left, top, width, height = boxes[key]
        return rgb[top:top + height, left:left + width]

    white = lambda a: np.all(a == 255, axis=-1).sum()  # noqa: E731
    black = lambda a: np.all(a == 0, axis=-1).sum()  # noqa: E731
    assert white(inside("v")) > 100 and white(inside("rho")) == 0
    assert black(inside("T")) > 50 and black(inside("eta")) == 0


@parallel_njit()
def _scaled_sum(a, s):
    out = np.empty_like(a)
    for i in numba.prange(a.size):
        out[i] = a[i] * s
    return out


def test_a_parallel_kernel_takes_its_serial_twin_on_one_thread():
    a = np.arange(1000.0)
    threads.request(1)
    try:
        threads.configure(1)
        one = _scaled_sum(a, 2.0)
        assert _scaled_sum.serial.signatures and not _scaled_sum.parallel.signatures
        threads.request(2)
        threads.configure(1)
        if numba.get_num_threads() > 1:
            assert np.array_equal(_scaled_sum(a, 2.0), one) and _scaled_sum.parallel.signatures
    finally:
        threads.request(None)
        threads.configure(1)
    assert isinstance(_scaled_sum, ParallelKernel)
    assert _scaled_sum.serial.py_func.__qualname__ == "_scaled_sum_serial"  # its own disk-cache entry
    assert np.array_equal(one, 2.0 * a)


def test_parallel_njit_refuses_the_options_it_sets():
    with pytest.raises(TypeError, match="parallel"):
        parallel_njit(parallel=False)
    with pytest.raises(TypeError, match="cache"):
        parallel_njit(cache=False)
