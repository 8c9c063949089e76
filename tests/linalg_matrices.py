"""Test matrices and helpers shared by the ``tests/test_linalg_*.py`` files.

The test matrix is built here: a 2-D MAC (staggered) Stokes-like saddle point
``[[K, B^T], [B, 0]]`` on ``nc x nc`` cells of the unit square, with ``K`` a
variable-coefficient (1 to 1e6) vector Laplacian (SPD, Dirichlet walls) and
``B`` the discrete divergence scaled like a continuity equation (eta_min / h),
one pressure unknown removed so that the matrix is non-singular.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from fdmm.linalg import available_backends
from fdmm.linalg.superlu import SuperLUSolver

BACKENDS = available_backends()
HAS_PARDISO = "pardiso" in BACKENDS
NC = 24  # cells a side: 1679 unknowns

needs_pardiso = pytest.mark.skipif(not HAS_PARDISO, reason="pypardiso/MKL not installed")


def viscosity(kind: str, contrast: float = 1e6, seed: int = 0):
    """Viscosity field eta(x, y) in [1, contrast]."""
    if kind == "sinker":  # a stiff circular inclusion in a weak matrix
        return lambda x, y: np.where((x - 0.5) ** 2 + (y - 0.6) ** 2 < 0.15**2, contrast, 1.0)
    if kind == "solcx":  # a vertical jump, as in the SolCx benchmark
        return lambda x, y: np.where(x < 0.5, 1.0, contrast)
    if kind == "random":  # log-uniform, independent at every point: the harsh case
        rng = np.random.default_rng(seed)
        return lambda x, y: contrast ** rng.random(np.shape(x))
    raise ValueError(kind)


def saddle_point(nc: int = NC, kind: str = "sinker", pin: bool = True, seed: int = 0):
    """MAC Stokes-like saddle point matrix; returns ``(A, n_velocity)``."""
    eta = viscosity(kind, seed=seed)
    h = 1.0 / nc
    xv = np.linspace(0.0, 1.0, nc + 1)
    xc = 0.5 * (xv[:-1] + xv[1:])

    def laplacian(mx, my, ex, ey):
        # -div(eta grad u) on an mx x my grid of unknowns (x fastest), zero
        # Dirichlet ghosts; ex / ey: coefficients on the x / y edges.
        dx = sp.diags([np.ones(mx), -np.ones(mx)], [0, -1], shape=(mx + 1, mx)) / h
        dy = sp.diags([np.ones(my), -np.ones(my)], [0, -1], shape=(my + 1, my)) / h
        G = sp.vstack([sp.kron(sp.identity(my), dx), sp.kron(dy, sp.identity(mx))]).tocsr()
        return (G.T @ sp.diags(np.concatenate([ex.ravel(), ey.ravel()])) @ G).tocsr()

    eta_c = eta(*np.meshgrid(xc, xc))  # cell centres
    kx = laplacian(nc - 1, nc, eta_c, eta(*np.meshgrid(xv[1:-1], xv)))
    ky = laplacian(nc, nc - 1, eta(*np.meshgrid(xv, xv[1:-1])), eta_c)
    K = sp.block_diag([kx, ky]).tocsr()
    d = sp.diags([np.ones(nc - 1), -np.ones(nc - 1)], [0, -1], shape=(nc, nc - 1)) / h
    B = sp.hstack([sp.kron(sp.identity(nc), d), sp.kron(d, sp.identity(nc))]).tocsr() / h
    if pin:
        B = B[1:, :]  # remove one pressure unknown: kills the constant-pressure null space
    A = sp.bmat([[K, B.T], [B, None]], format="csr")
    A.sort_indices()
    return A, K.shape[0]


def rel_res(A, x, b):
    return np.linalg.norm(A @ x - b) / np.linalg.norm(b)


def rel_err(x, x_true):
    return np.linalg.norm(x - x_true) / np.linalg.norm(x_true)


def sloppy_solver(delta, **kwargs):
    """SuperLU factorising A with every entry perturbed by a relative ``delta``."""

    class Sloppy(SuperLUSolver):
        def _factorize(self, A):
            B = A.copy()
            B.data *= 1 + delta * np.random.default_rng(0).standard_normal(B.nnz)
            super()._factorize(B)

    return Sloppy(**kwargs)
