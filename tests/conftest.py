"""Shared fixtures: small versions of the built-in models; the linear solvers' test system."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import pytest

from fdmm.config import ModelConfig, load_model


def _small(name: str, extra: Sequence[str] = (), *, nodes: int = 13, per_cell: int = 9,
           layout: str = "regular") -> ModelConfig:
    base = [f"domain.nx={nodes}", f"domain.ny={nodes}", f"markers.per_cell={per_cell}", f"markers.layout={layout}"]
    return load_model(name, overrides=base + list(extra))


@pytest.fixture
def small_config() -> Callable[..., ModelConfig]:
    """``small_config(name, extra=(), *, nodes=13, per_cell=9, layout="regular")``: a built-in model on a
    coarse grid with few markers, ``extra`` ``--set`` overrides applied after those."""
    return _small


@pytest.fixture(scope="module")
def system():
    """``(A, nu, x, b)``: the saddle-point test matrix of ``tests/linalg_matrices.py``, its velocity-block size,
    a random solution and ``b = A x``."""
    from linalg_matrices import saddle_point

    A, nu = saddle_point()
    x = np.random.default_rng(1).standard_normal(A.shape[0])
    return A, nu, x, A @ x
