"""SolKz: Stokes flow with viscosity growing exponentially with height (Revenaugh &
Parsons 1987; Duretz et al. 2011).

Problem (``docs/benchmarks.md``): on the unit square ``[0, 1]^2`` with free slip on
all four walls, y up and gravity ``g = (0, -1)``,

.. math::

    \\partial_j \\tau_{ij} - \\partial_i p = -\\rho g_i, \\qquad
    \\tau = 2\\eta\\,\\dot\\varepsilon(v), \\qquad \\nabla\\cdot v = 0,

with ``eta = exp(2 B y)`` (``B = ln(1e6)/2`` by default: a contrast of 1e6 from
bottom to top) and ``rho = -sin(2 y) cos(3 pi x)``, so the body force is
``f = rho g = (0, sin(2 y) cos(3 pi x))``.

Construction (derived here, no third-party code): the force is a single Fourier
mode in x, so with ``k = 3 pi``

    vx = U(y) sin(k x),  vy = V(y) cos(k x),  p = P(y) cos(k x).

Continuity gives ``U = -V'/k``; the x equation gives the pressure algebraically,

    P = -2 eta V' + (eta (V'' + k^2 V))' / k^2,

and the y equation becomes the fourth-order ODE

    (eta (V'' + k^2 V))'' / k^2 + eta (V'' + k^2 V) - 4 (eta V')' = F(y) = sin(2 y).

With ``eta = e^{2 B y}`` a trial ``V = e^{mu y}`` turns the left side into
``C(mu) e^{(mu + 2B) y} / k^2`` with the characteristic quartic

    C(mu) = (mu^2 + k^2) ((mu + 2B)^2 + k^2) - 4 k^2 mu (mu + 2B),

whose roots are ``mu = -B +- sqrt(B^2 + k^2 +- 2 i k B)`` (four distinct roots for
``B != 0``). The forcing ``sin(2 y) = Im e^{2 i y}`` is matched by
``V_p = a e^{(2 i - 2B) y}`` with ``a = k^2 / C(2 i - 2B)``. The solution is the
imaginary part of ``V_p + sum_j c_j e^{mu_j (y - y_j)}``, where ``y_j = 1`` for
``Re mu_j > 0`` and ``0`` otherwise (every exponential bounded by 1 on the
domain); the four complex ``c_j`` come from ``V = 0`` (``vy = 0``) and ``V'' = 0``
(``sigma_xy = 0``) at ``y = 0`` and ``y = 1`` (a 4 x 4 complex system solved with
:func:`numpy.linalg.solve`). Since ``int_0^1 cos(k x) dx = 0`` the pressure has zero
domain mean exactly. The side walls ``x = 0, 1`` are free slip automatically
(``sin(k x) = 0`` there).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["DOMAIN", "B_DEFAULT", "solkz", "viscosity", "density"]

#: ``(x0, x1, y0, y1)`` of the SolKz domain.
DOMAIN = (0.0, 1.0, 0.0, 1.0)

#: Default viscosity parameter: ``eta(1) / eta(0) = exp(2 B) = 1e6``.
B_DEFAULT = float(np.log(1e6) / 2)

_K = 3.0 * np.pi  # wavenumber in x
_KM = 2.0  # wavenumber of the forcing in y: sin(2 y)


def viscosity(x, y, B=B_DEFAULT):
    """SolKz viscosity ``eta = exp(2 B y)``.

    Parameters
    ----------
    x, y : array_like
        Coordinates (broadcast against each other).
    B : float, optional
        Viscosity parameter (default ``ln(1e6)/2``).

    Returns
    -------
    numpy.ndarray
        The viscosity (smooth; no discontinuity to resolve).
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return np.exp(2.0 * float(B) * y)


def density(x, y, **params):
    """SolKz density ``rho = -sin(2 y) cos(3 pi x)`` (with ``g = (0, -1)``).

    Parameters
    ----------
    x, y : array_like
        Coordinates (broadcast against each other).
    **params
        Accepted and ignored (``B``) so that the material functions share one
        signature.

    Returns
    -------
    numpy.ndarray
        The density; the body force is ``rho g = (0, sin(2 y) cos(3 pi x))``.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return -np.sin(_KM * y) * np.cos(_K * x)


def characteristic(mu, B=B_DEFAULT):
    """The characteristic quartic ``C(mu)`` of the SolKz ODE.

    Parameters
    ----------
    mu : complex or array_like
        Exponent of the trial function ``e^{mu y}``.
    B : float, optional
        Viscosity parameter.

    Returns
    -------
    complex or numpy.ndarray
        ``(mu^2 + k^2)((mu + 2B)^2 + k^2) - 4 k^2 mu (mu + 2B)`` with ``k = 3 pi``;
        the ODE operator maps ``e^{mu y}`` to ``C(mu) e^{(mu + 2B) y} / k^2``.
    """
    k2 = _K**2
    mu = np.asarray(mu, dtype=complex)
    return (mu**2 + k2) * ((mu + 2 * B) ** 2 + k2) - 4 * k2 * mu * (mu + 2 * B)


@lru_cache(maxsize=32)
def _coefficients(B):
    """Roots, reference heights and coefficients of the homogeneous part."""
    if B == 0.0:
        raise ValueError("SolKz needs B != 0 (the characteristic roots coincide at B = 0)")
    k = _K
    nu_p = np.sqrt(complex(B * B + k * k, 2 * k * B))
    nu_m = np.sqrt(complex(B * B + k * k, -2 * k * B))
    mu = np.array([-B + nu_p, -B - nu_p, -B + nu_m, -B - nu_m])
    yref = np.where(mu.real > 0, 1.0, 0.0)
    lam = complex(-2 * B, _KM)
    a = k * k / complex(characteristic(lam, B))

    M = np.zeros((4, 4), dtype=complex)
    rhs = np.zeros(4, dtype=complex)
    for i, (yw, order) in enumerate(((0.0, 0), (0.0, 2), (1.0, 0), (1.0, 2))):
        M[i] = mu**order * np.exp(mu * (yw - yref))
        rhs[i] = -a * lam**order * np.exp(lam * yw)
    c = np.linalg.solve(M, rhs)
    return mu, yref, c, lam, a


def _V(y, B, order):
    """``order``-th y derivative of the (complex) vertical profile; take ``.imag``."""
    mu, yref, c, lam, a = _coefficients(B)
    y = np.asarray(y, dtype=float)
    out = a * lam**order * np.exp(lam * y)
    for j in range(4):
        out = out + c[j] * mu[j] ** order * np.exp(mu[j] * (y - yref[j]))
    return out.imag


def solkz(x, y, B=B_DEFAULT):
    """Analytic SolKz solution.

    Parameters
    ----------
    x, y : array_like
        Evaluation points (broadcast against each other); normally inside
        ``DOMAIN`` (the formulas extend smoothly beyond it).
    B : float, optional
        Viscosity parameter, ``eta = exp(2 B y)``; must be nonzero (default
        ``ln(1e6)/2``, a 1e6 viscosity contrast with the stiff fluid on top).

    Returns
    -------
    dict of numpy.ndarray
        The fields of :mod:`verification.analytic` (``vx``, ``vy``, ``p``, ``exx``, ``eyy``,
        ``exy``, ``eta``, ``rho``) in the broadcast shape of ``x`` and ``y``; ``p`` has zero
        mean over the square.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    B = float(B)
    k = _K
    V0, V1, V2, V3 = (_V(y, B, n) for n in range(4))
    eta = np.exp(2.0 * B * y)
    # P = -2 eta V' + (eta (V'' + k^2 V))' / k^2
    P = -2.0 * eta * V1 + eta * (2.0 * B * (V2 + k * k * V0) + V3 + k * k * V1) / k**2
    ckx, skx = np.cos(k * x), np.sin(k * x)
    exx = -V1 * ckx
    return {
        "vx": -V1 / k * skx,
        "vy": V0 * ckx,
        "p": P * ckx,
        "exx": exx,
        "eyy": -exx,
        "exy": -0.5 * (V2 + k * k * V0) / k * skx,
        "eta": eta,
        "rho": density(x, y),
    }

