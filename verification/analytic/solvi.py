"""SolVI: circular viscous inclusion in pure shear (Schmid & Podladchikov 2003).

Problem (``docs/benchmarks.md``): on ``[-1, 1]^2`` a disc of radius ``R`` (default
0.2; the FDM-MM paper uses 0.5) and viscosity ``eta_inclusion`` (default 1e3) sits at
the origin in a matrix of viscosity ``eta_matrix`` (default 1). There is no body
force (``rho = 0``). The far field is the pure shear ``vx = e x``, ``vy = -e y``
(``e = strain_rate``, default -1: shortening along x, extension along y); the
analytic velocity is imposed on all four sides of the square.

Solution (complex variables, ``Z = x + i y``, ``mm = eta_matrix``,
``mc = eta_inclusion``, ``A = mm (mc - mm) / (mc + mm)``; the simple-shear part of
the published formulas is zero here). Outside the inclusion (``|Z| > R``)

    phi   = -2 e A R^2 / Z,           phi'  =  2 e A R^2 / Z^2,
    psi   = -2 e mm Z - 2 e A R^4 / Z^3,
    vx + i vy = (phi - Z conj(phi') - conj(psi)) / (2 mm),
    p     = -2 Re phi' = -4 e A R^2 Re(1 / Z^2) = -4 e A (R/r)^2 cos(2 theta),

and inside (``|Z| <= R``) the flow is the uniform pure shear

    vx + i vy = 2 e mm / (mc + mm) conj(Z),   p = 0.

Strain rates use ``exx + i exy = d(vx + i vy)/d conj(Z)
= -(Z conj(phi'') + conj(psi')) / (2 mm)``. These are the Kolosov-Muskhelishvili
representation of incompressible Stokes flow (the elastic formulas with
``kappa = 1``); for any analytic ``phi``, ``psi`` they satisfy ``div v = 0`` and
``mm lap v = grad p`` with ``p = -2 Re phi'``, which fixes the pressure sign:
with ``e = -1`` the pressure just outside the interface on the x axis is
``+4 A > 0`` (compressive) and on the y axis ``-4 A``. Velocity and both traction
components are continuous at ``|Z| = R`` (checked in ``tests/test_analytic.py``).

The pressure is returned as published: zero inside the inclusion and decaying
like ``1/r^2`` outside. It does **not** have zero mean over the square; when
comparing with a numerical pressure normalised to zero mean, subtract the mean
over the points compared from both.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DOMAIN", "solvi", "viscosity", "density"]

#: ``(x0, x1, y0, y1)`` of the SolVI domain.
DOMAIN = (-1.0, 1.0, -1.0, 1.0)


def _inside(x, y, radius):
    """The inclusion rule: ``hypot(x, y) <= radius`` (closed disc)."""
    return np.hypot(x, y) <= radius


def viscosity(x, y, radius=0.2, eta_matrix=1.0, eta_inclusion=1e3, strain_rate=-1.0):
    """SolVI viscosity field.

    Parameters
    ----------
    x, y : array_like
        Coordinates (broadcast against each other).
    radius : float, optional
        Inclusion radius ``R`` (default 0.2).
    eta_matrix, eta_inclusion : float, optional
        Matrix and inclusion viscosities (defaults 1 and 1e3).
    strain_rate : float, optional
        Accepted and ignored, so that the material functions take the same
        parameters as :func:`solvi`.

    Returns
    -------
    numpy.ndarray
        ``eta_inclusion`` where ``r = hypot(x, y) <= radius`` (points exactly on
        the circle belong to the inclusion), ``eta_matrix`` elsewhere. The same
        rule is used by :func:`solvi` for every field.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return np.where(_inside(x, y, radius), float(eta_inclusion), float(eta_matrix))


def density(x, y, **params):
    """SolVI density: zero everywhere (the flow is driven by the boundary).

    Parameters
    ----------
    x, y : array_like
        Coordinates (broadcast against each other).
    **params
        Accepted and ignored.

    Returns
    -------
    numpy.ndarray
        Zeros of the broadcast shape.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return np.zeros(x.shape)


def solvi(x, y, radius=0.2, eta_matrix=1.0, eta_inclusion=1e3, strain_rate=-1.0):
    """Analytic SolVI solution (Schmid & Podladchikov 2003), pure shear.

    Parameters
    ----------
    x, y : array_like
        Evaluation points (broadcast against each other). Valid in the whole
        plane; the benchmark uses ``DOMAIN = [-1, 1]^2``.
    radius : float, optional
        Inclusion radius ``R`` (default 0.2).
    eta_matrix : float, optional
        Matrix viscosity (default 1).
    eta_inclusion : float, optional
        Inclusion viscosity (default 1e3).
    strain_rate : float, optional
        Far-field strain rate ``e``: ``vx -> e x``, ``vy -> -e y`` (default -1,
        compression along x).

    Returns
    -------
    dict of numpy.ndarray
        Arrays of the broadcast shape of ``x`` and ``y``:

        ``"vx"``, ``"vy"``
            Velocity.
        ``"p"``
            Pressure as published: 0 inside the inclusion, ``-4 e A (R/r)^2
            cos(2 theta)`` outside. Not zero-mean over the square (see module
            docstring).
        ``"exx"``, ``"eyy"``, ``"exy"``
            Strain rates ``dvx/dx``, ``dvy/dy = -exx``, ``(dvx/dy + dvy/dx)/2``.
        ``"eta"``, ``"rho"``
            Viscosity (:func:`viscosity`) and density (zero).

    Notes
    -----
    Points with ``hypot(x, y) <= radius`` use the inclusion formulas. Velocity and
    traction are continuous across the circle; pressure and strain rate jump.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    R = float(radius)
    mm = float(eta_matrix)
    mc = float(eta_inclusion)
    e = float(strain_rate)
    if R <= 0 or mm <= 0 or mc <= 0:
        raise ValueError("radius and viscosities must be positive")
    A = mm * (mc - mm) / (mc + mm)

    inside = _inside(x, y, R)
    Z = x + 1j * y
    Zo = np.where(inside, 1.0 + 0j, Z)  # a safe value where the outer formulas are unused

    phi = -2 * e * A * R**2 / Zo
    dphi = 2 * e * A * R**2 / Zo**2
    d2phi = -4 * e * A * R**2 / Zo**3
    psi = -2 * e * mm * Zo - 2 * e * A * R**4 / Zo**3
    dpsi = -2 * e * mm + 6 * e * A * R**4 / Zo**4
    w_out = (phi - Zo * np.conj(dphi) - np.conj(psi)) / (2 * mm)
    s_out = -(Zo * np.conj(d2phi) + np.conj(dpsi)) / (2 * mm)  # exx + i exy
    p_out = -2 * dphi.real

    e_in = 2 * e * mm / (mc + mm)
    w = np.where(inside, e_in * np.conj(Z), w_out)
    s = np.where(inside, e_in + 0j, s_out)
    p = np.where(inside, 0.0, p_out)
    exx = s.real
    return {
        "vx": w.real,
        "vy": w.imag,
        "p": p,
        "exx": exx,
        "eyy": -exx,
        "exy": s.imag,
        "eta": np.where(inside, mc, mm),
        "rho": np.zeros(x.shape),
    }

