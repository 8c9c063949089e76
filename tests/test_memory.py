"""The memory estimate of a model (fdmm/memory.py): a lower bound that refuses what cannot fit, and only that."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest

from fdmm import memory
from fdmm.config import load_model
from fdmm.memory import ModelTooLargeError, check_fits, estimate

GIB = 1024 ** 3


def _cfg(*sets: str):
    return load_model("falling-block", overrides=list(sets))


def test_parts_add_up_and_follow_the_stated_rules():
    e = estimate(101, 51, 80_000, thermal=True)
    n = 100 * 51 + 101 * 50 + 100 * 50  # vx, vy and p unknowns
    assert e.total == e.grid + e.stokes_matrix + e.stokes_factor + e.energy_factor + e.markers
    assert e.stokes_factor == int(memory.FILL_PER_LOG2 * n * math.log2(n) * memory.FACTOR_BYTES_PER_NONZERO)
    assert e.markers == 8 * memory.MARKER_VALUES[True] * 80_000
    assert estimate(101, 51, 80_000).energy_factor == 0 < e.energy_factor


@pytest.mark.parametrize("nx", [41, 101])
def test_the_factorisation_rule_is_a_lower_bound_of_superlu(nx):
    # SuperLU's own count of factor nonzeros on the falling block must not be below the rule's.
    from fdmm.stepping import Model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = Model(_cfg(f"domain.nx={nx}", f"domain.ny={nx}", "markers.per_cell=4", "solver.backend=superlu"))
        model.advance()
    counted = model.stokes.linear.info["factor_nnz"] * memory.FACTOR_BYTES_PER_NONZERO
    assert estimate(nx, nx, 0).stokes_factor <= counted


def test_801_squared_with_16_markers_per_cell_fits_24_gib():
    cfg = _cfg("domain.nx=801", "domain.ny=801")
    assert cfg.markers.per_cell == 16
    e = check_fits(cfg, available=24 * GIB)
    assert e.markers_count == 800 * 800 * 16
    assert e.total < 8 * GIB  # the lower bound leaves room for what it does not count


@pytest.mark.parametrize("sets,words", [
    (("domain.nx=100000",), ["domain.nx x domain.ny = 100000 x 51 nodes", "GiB", "Stokes factorisation"]),
    (("markers.layout=random", "markers.per_cell=100000"), ["250,000,000 markers", "markers.per_cell = 100000"]),
])
def test_too_large_is_refused_with_the_estimate_and_what_is_available(sets, words):
    with pytest.raises(ModelTooLargeError) as info:
        check_fits(_cfg(*sets), available=8 * GIB)
    msg = str(info.value)
    assert all(w in msg for w in words), msg
    assert "more than the 8 GiB available" in msg


def test_model_refuses_before_allocating(monkeypatch):
    from fdmm.stepping import Model

    monkeypatch.setattr(memory, "available_bytes", lambda: 24 * GIB)
    t0 = time.perf_counter()
    with pytest.raises(ModelTooLargeError, match="needs at least"):
        Model(_cfg("domain.nx=100000"))
    assert time.perf_counter() - t0 < 5  # nothing of the 44 GiB was allocated


def test_available_memory_is_read():
    have = memory.available_bytes()
    assert have is None or 0 < have <= np.iinfo(np.int64).max
