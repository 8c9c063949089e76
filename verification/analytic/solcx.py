"""SolCx: Stokes flow with a vertical viscosity step (Zhong 1996; Duretz et al. 2011).

Problem (``docs/benchmarks.md``): on the unit square ``[0, 1]^2`` with free slip on
all four walls, y up and gravity ``g = (0, -1)``,

.. math::

    \\partial_j \\tau_{ij} - \\partial_i p = -\\rho g_i, \\qquad
    \\tau = 2\\eta\\,\\dot\\varepsilon(v), \\qquad \\nabla\\cdot v = 0,

with ``eta = eta_a`` for ``x <= xc`` and ``eta = eta_b`` for ``x > xc`` and
``rho = -sin(pi y) cos(pi x)``, i.e. the body force
``f = rho g = (0, sin(pi y) cos(pi x))``.

Construction (derived here, no third-party code): the force is a single Fourier
mode in y, so

    vx = U(x) cos(k y),  vy = V(x) sin(k y),  p = P(x) cos(k y),  k = pi.

Continuity gives ``V = -U'/k``. In each constant-viscosity region the two momentum
equations reduce to ``P' = eta (U'' - k^2 U)`` and
``eta (V'' - k^2 V) + k P + F = 0`` with ``F(x) = cos(pi x)``; eliminating ``P``,

    U'''' - 2 k^2 U'' + k^4 U = (k / eta) F'(x) = -(k pi / eta) sin(pi x).

Its general solution is ``(a + b s) e^{k s} + (c + d s) e^{-k s}`` (shifted
exponentials, ``s`` measured from the region's right / left end so that every
basis function is bounded by 1 there) plus the particular solution
``c_p sin(pi x)`` with ``c_p = -k pi / (eta (pi^2 + k^2)^2)``. The pressure follows
algebraically from the y equation, ``P = eta U'''/k^2 - eta U' - F/k`` (no
integration constant, and ``int_0^1 cos(k y) dy = 0`` makes the domain mean of ``p``
exactly zero). The eight coefficients are fixed by ``U = U'' = 0`` at ``x = 0`` and
``x = 1`` (``vx = 0``, ``sigma_xy = 0``) and by continuity at ``x = xc`` of ``U``,
``U'`` (``vy``), ``sigma_xx = -p + 2 eta dvx/dx`` (``eta (3 U' - U'''/k^2)`` plus the
continuous ``F/k``) and ``sigma_xy`` (``-eta (U'' + k^2 U) / k``): an 8 x 8 dense
system solved with :func:`numpy.linalg.solve`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["DOMAIN", "solcx", "viscosity", "density"]

#: ``(x0, x1, y0, y1)`` of the SolCx domain.
DOMAIN = (0.0, 1.0, 0.0, 1.0)

_K = np.pi  # wavenumber in y (the n = 1 mode)
_KX = np.pi  # wavenumber of the forcing in x


def viscosity(x, y, eta_a=1.0, eta_b=1e6, xc=0.5):
    """SolCx viscosity field.

    Parameters
    ----------
    x, y : array_like
        Coordinates (broadcast against each other).
    eta_a, eta_b : float
        Viscosity left (``x <= xc``) and right (``x > xc``) of the step.
    xc : float
        Position of the viscosity step.

    Returns
    -------
    numpy.ndarray
        ``eta_a`` where ``x <= xc`` and ``eta_b`` where ``x > xc``. A point exactly
        on the step (``x == xc``) belongs to the left region, as in the paper's
        eq. (13); the same rule is used by :func:`solcx` for every field.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return np.where(x <= xc, float(eta_a), float(eta_b))


def density(x, y, **params):
    """SolCx density ``rho = -sin(pi y) cos(pi x)`` (with ``g = (0, -1)``).

    Parameters
    ----------
    x, y : array_like
        Coordinates (broadcast against each other).
    **params
        Accepted and ignored (``eta_a``, ``eta_b``, ``xc``) so that the material
        functions share one signature.

    Returns
    -------
    numpy.ndarray
        The density; the body force is ``rho g = (0, sin(pi y) cos(pi x))``.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return -np.sin(np.pi * y) * np.cos(np.pi * x)


def _basis(x, x0, x1, order):
    """Homogeneous basis of one region and its ``order``-th x derivative.

    Functions: ``e^{k s1}``, ``s1 e^{k s1}`` with ``s1 = x - x1`` and ``e^{-k s0}``,
    ``s0 e^{-k s0}`` with ``s0 = x - x0``. Returns shape ``(4,) + x.shape``.
    """
    x = np.asarray(x, dtype=float)
    k = _K
    s1 = x - x1
    s0 = x - x0
    e1 = np.exp(k * s1)
    e0 = np.exp(-k * s0)
    n = order
    lp, lm = k, -k
    d_e1 = lp**n * e1
    # d^n/dx^n [s e^{l s}] = (l^n s + n l^(n-1)) e^{l s}
    d_se1 = (lp**n * s1 + n * lp ** (n - 1)) * e1
    d_e0 = lm**n * e0
    d_se0 = (lm**n * s0 + n * lm ** (n - 1)) * e0
    return np.stack([d_e1, d_se1, d_e0, d_se0])


def _particular(x, eta, order):
    """``order``-th derivative of the particular solution ``c_p sin(pi x)``."""
    cp = -_K * _KX / (eta * (_KX**2 + _K**2) ** 2)
    return cp * _KX**order * np.sin(_KX * np.asarray(x, dtype=float) + order * np.pi / 2)


@lru_cache(maxsize=32)
def _coefficients(eta_a, eta_b, xc):
    """Solve the 8 x 8 system for the homogeneous coefficients of both regions."""
    if not (0.0 < xc < 1.0):
        raise ValueError(f"xc must lie inside (0, 1), got {xc}")
    if eta_a <= 0 or eta_b <= 0:
        raise ValueError("viscosities must be positive")
    k = _K
    regions = ((0.0, xc, eta_a), (xc, 1.0, eta_b))

    def row(region, x, order):
        x0, x1, _ = regions[region]
        return _basis(np.array(x), x0, x1, order)

    def part(region, x, order):
        return float(_particular(x, regions[region][2], order))

    M = np.zeros((8, 8))
    rhs = np.zeros(8)
    # Free slip at x = 0 (region a) and x = 1 (region b): U = 0 and U'' = 0.
    for i, (reg, xw, order) in enumerate(((0, 0.0, 0), (0, 0.0, 2), (1, 1.0, 0), (1, 1.0, 2))):
        M[i, 4 * reg : 4 * reg + 4] = row(reg, xw, order)
        rhs[i] = -part(reg, xw, order)
    # Interface: U and U' continuous.
    for i, order in ((4, 0), (5, 1)):
        M[i, 0:4] = row(0, xc, order)
        M[i, 4:8] = -row(1, xc, order)
        rhs[i] = -(part(0, xc, order) - part(1, xc, order))
    # sigma_xx: eta (3 U' - U'''/k^2) continuous; sigma_xy: eta (U'' + k^2 U) continuous.
    scale = max(eta_a, eta_b)
    ops = (((1, 3.0), (3, -1.0 / k**2)), ((2, 1.0), (0, k**2)))
    for i, op in ((6, ops[0]), (7, ops[1])):
        for reg, sign in ((0, 1.0), (1, -1.0)):
            eta = regions[reg][2] / scale
            for order, c in op:
                M[i, 4 * reg : 4 * reg + 4] += sign * eta * c * row(reg, xc, order)
                rhs[i] -= sign * eta * c * part(reg, xc, order)
    # Equilibrate rows and columns (the two regions' coefficients differ by about
    # the viscosity ratio) before the LU solve.
    rs = 1.0 / np.abs(M).max(axis=1)
    M, rhs = M * rs[:, None], rhs * rs
    cs = 1.0 / np.abs(M).max(axis=0)
    coef = np.linalg.solve(M * cs[None, :], rhs) * cs
    return coef[:4].copy(), coef[4:].copy()


def solcx(x, y, eta_a=1.0, eta_b=1e6, xc=0.5):
    """Analytic SolCx solution.

    Parameters
    ----------
    x, y : array_like
        Evaluation points (broadcast against each other); normally inside
        ``DOMAIN``. The formulas extend smoothly beyond the walls (handy for
        finite differences straddling a wall).
    eta_a : float, optional
        Viscosity for ``x <= xc`` (default 1).
    eta_b : float, optional
        Viscosity for ``x > xc`` (default 1e6).
    xc : float, optional
        Position of the viscosity step, ``0 < xc < 1`` (default 0.5).

    Returns
    -------
    dict of numpy.ndarray
        The fields of :mod:`verification.analytic` (``vx``, ``vy``, ``p``, ``exx``, ``eyy``,
        ``exy``, ``eta``, ``rho``) in the broadcast shape of ``x`` and ``y``; ``p`` has zero
        mean over the square.

    Notes
    -----
    Points with ``x == xc`` are evaluated with the left-region (``eta_a``)
    formulas. Velocity, ``exx = -eyy`` (``-dvy/dy``, a derivative along the
    interface) and the tractions ``sigma_xx``, ``sigma_xy`` are continuous there;
    ``p`` jumps by ``2 (eta_b - eta_a) exx`` and ``exy`` by the factor
    ``eta_a / eta_b``.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    eta_a, eta_b, xc = float(eta_a), float(eta_b), float(xc)
    ca, cb = _coefficients(eta_a, eta_b, xc)
    left = x <= xc
    k = _K
    eta = np.where(left, eta_a, eta_b)

    def U(order):
        ua = np.tensordot(ca, _basis(x, 0.0, xc, order), axes=1) + _particular(x, eta_a, order)
        ub = np.tensordot(cb, _basis(x, xc, 1.0, order), axes=1) + _particular(x, eta_b, order)
        return np.where(left, ua, ub)

    U0, U1, U2, U3 = U(0), U(1), U(2), U(3)
    F = np.cos(_KX * x)
    cy, sy = np.cos(k * y), np.sin(k * y)
    P = eta * U3 / k**2 - eta * U1 - F / k
    exx = U1 * cy
    return {
        "vx": U0 * cy,
        "vy": -U1 / k * sy,
        "p": P * cy,
        "exx": exx,
        "eyy": -exx,
        "exy": 0.5 * (-k * U0 - U2 / k) * sy,
        "eta": eta,
        "rho": density(x, y),
    }

