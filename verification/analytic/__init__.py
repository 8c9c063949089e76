"""Analytic Stokes benchmark solutions: SolCx, SolKz and SolVI.

Conventions (``docs/benchmarks.md``): y points up, gravity ``g = (0, -1)``, the
momentum equation is ``d(tau_ij)/dx_j - dp/dx_i = -rho g_i`` with
``tau = 2 eta eps(v)``, ``div v = 0``; SolCx and SolKz pressures have zero domain
mean, the SolVI pressure is the published one (zero inside the inclusion).

Each solution is a function ``sol(x, y, **params)`` taking arrays and returning a
dict with ``"vx"``, ``"vy"``, ``"p"``, ``"exx"``, ``"eyy"``, ``"exy"``, ``"eta"``
and ``"rho"``.

The material fields the finite-difference code samples live in the submodules,
``viscosity(x, y, **params)`` and ``density(x, y, **params)``, together with the
``DOMAIN = (x0, x1, y0, y1)`` constant. Because the package attribute
``solcx`` is the *function* (it shadows the submodule of the same name), those
three names are also attached to each function::

    from fdmm.verification.analytic import solcx
    x0, x1, y0, y1 = solcx.DOMAIN
    eta = solcx.viscosity(x, y, eta_b=1e3)
    sol = solcx(x, y, eta_b=1e3)

The submodules themselves remain importable with
``importlib.import_module("fdmm.verification.analytic.solcx")``; ``MODULES`` maps the
names to them.
"""

from __future__ import annotations

import importlib as _importlib

from .solcx import solcx
from .solkz import solkz
from .solvi import solvi

__all__ = ["solcx", "solkz", "solvi", "MODULES"]

#: ``{"solcx": <module>, "solkz": <module>, "solvi": <module>}``.
MODULES = {
    name: _importlib.import_module(f"{__name__}.{name}") for name in ("solcx", "solkz", "solvi")
}
