"""Analytic Stokes benchmark solutions: SolCx, SolKz and SolVI, one module each.

Conventions (``docs/benchmarks.md``): y points up, gravity ``g = (0, -1)``, the
momentum equation is ``d(tau_ij)/dx_j - dp/dx_i = -rho g_i`` with
``tau = 2 eta eps(v)``, ``div v = 0``; SolCx and SolKz pressures have zero domain
mean, the SolVI pressure is the published one (zero inside the inclusion).

Each module defines the solution ``solcx(x, y, **params)`` (``solkz``, ``solvi``)
taking arrays and returning a dict of arrays in their broadcast shape: velocity ``"vx"``,
``"vy"``; pressure ``"p"`` (``sigma = -p I + tau``); strain rates ``"exx"`` (``dvx/dx``),
``"eyy"`` (``dvy/dy = -exx``), ``"exy"`` (``(dvx/dy + dvy/dx)/2``); viscosity ``"eta"``
and density ``"rho"``. Each also defines the material fields
``viscosity(x, y, **params)`` and ``density(x, y, **params)`` and the
``DOMAIN = (x0, x1, y0, y1)`` constant. The package itself exports nothing, so
``from fdmm.verification.analytic import solcx`` is the module::

    from fdmm.verification.analytic import solcx
    x0, x1, y0, y1 = solcx.DOMAIN
    eta = solcx.viscosity(x, y, eta_b=1e3)
    sol = solcx.solcx(x, y, eta_b=1e3)

The verification cases (:mod:`verification.cases`) build on these modules.
"""
