"""Registry of verification cases: one analytic benchmark per module, registered at its foot.

A case module (``solcx.py``, ``solkz.py``, ``solvi.py`` here, or a third-party module
named by the entry-point group ``fdmm.verification_cases``) builds one :class:`Case`
(the analytic solution, the material fields, the boundary condition, the
finite-element problem :class:`FEProblem` and the report metadata) and calls
:func:`register`. The FD verification (:mod:`verification.fd`), both finite-element
solvers, the report and the command line read the registry, so adding a case means
one new module (and its test).

This module and the case modules import numpy only: the DOLFINx solver script, run
by the system Python (:mod:`verification.fe.fenicsx_q2p1`), imports them for the
UFL form of the material fields.

Functions
---------
register, unregister, available, get
"""

from __future__ import annotations

import importlib
import sys
import warnings
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Callable

import numpy as np

__all__ = ["BOUNDARIES", "Case", "CaseError", "FEProblem", "available", "get", "register", "unregister"]

#: Velocity boundary conditions a case can name, shared by the FD and FE solvers:
#: ``free_slip`` (zero normal velocity, zero tangential traction on every side) and
#: ``exact_velocity`` (the analytic velocity prescribed on every side).
BOUNDARIES: tuple[str, ...] = ("free_slip", "exact_velocity")

#: Entry-point group searched for third-party cases (each names a :class:`Case`).
ENTRY_POINT_GROUP = "fdmm.verification_cases"

#: Modules of the built-in cases, in the order :func:`available` lists them.
BUILTIN_MODULES: tuple[str, ...] = (
    "fdmm.verification.cases.solcx",
    "fdmm.verification.cases.solkz",
    "fdmm.verification.cases.solvi",
)


class CaseError(ValueError):
    """Raised for an unknown case or an invalid case parameter."""


@dataclass(frozen=True)
class FEProblem:
    """The finite-element side of a case (:mod:`verification.fe`).

    Attributes
    ----------
    conforming_mesh : callable or None
        ``conforming_mesh(n, **params) -> QuadMesh`` whose cell edges follow the
        viscosity interface (``region`` set); ``None`` for a smooth viscosity.
    region_viscosity : callable or None
        ``region_viscosity(region, **params)``: the viscosity of each region index of
        a conforming mesh.
    ufl_materials : callable
        ``ufl_materials(ufl, x, **params) -> (eta, rho, eta_np)``: viscosity and
        density as UFL expressions of the spatial coordinate ``x`` (``rho`` ``None``
        for no body force) and ``eta_np(points)``, the numpy viscosity the DOLFINx
        solver interpolates cell-wise on a conforming mesh (``None`` without
        interface).
    even_cells : bool
        The conforming mesh needs an even number of cells per side (an interface
        on the middle grid line).
    """

    ufl_materials: Callable
    conforming_mesh: Callable | None = None
    region_viscosity: Callable | None = None
    even_cells: bool = False


@dataclass(frozen=True)
class Case:
    """One analytic benchmark.

    Attributes
    ----------
    name : str
        Registry name.
    title : str
        Display name (e.g. ``"SolCx"``).
    description : str
        One line: what the case tests and where it comes from.
    domain : (x0, x1, y0, y1)
    defaults : dict
        Case parameters and their default values.
    solution : callable
        ``solution(x, y, **params) -> {"vx", "vy", "p", ...}``, the analytic solution.
    eta, rho : callable
        ``f(x, y, **params)``: viscosity and density.
    boundary : str
        One of :data:`BOUNDARIES`.
    gravity : (float, float)
    discontinuous : bool
        Whether the viscosity jumps somewhere.
    fe : FEProblem or None
        The finite-element problem (``None``: no FE counterpart).
    variants : tuple of dict
        Parameter sets the report runs (each updates the defaults).
    profile_line : (str, float) or None
        The report's profile: ``("y", c)`` the horizontal line ``y = c``, ``("x", c)``
        the vertical line ``x = c``; ``None``: the horizontal line through the middle.
    param_symbols : dict
        Short symbols of parameters for variant labels (e.g. ``{"radius": "R"}``).
    """

    name: str
    title: str
    description: str
    domain: tuple[float, float, float, float]
    defaults: dict
    solution: Callable
    eta: Callable
    rho: Callable
    boundary: str = "free_slip"
    gravity: tuple[float, float] = (0.0, -1.0)
    discontinuous: bool = True
    fe: FEProblem | None = None
    variants: tuple[dict, ...] = ({},)
    profile_line: tuple[str, float] | None = None
    param_symbols: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.boundary not in BOUNDARIES:
            raise CaseError(f"case {self.name!r}: unknown boundary {self.boundary!r}; "
                            f"allowed: {', '.join(BOUNDARIES)}")

    def params(self, **overrides) -> dict:
        """Default parameters updated with ``overrides``.

        Parameters
        ----------
        **overrides
            Case parameters; ``None`` values are ignored, unknown names raise :class:`CaseError`.

        Returns
        -------
        dict
            The full parameter set.
        """
        unknown = set(k for k, v in overrides.items() if v is not None) - set(self.defaults)
        if unknown:
            raise CaseError(f"unknown parameter(s) {sorted(unknown)} for case {self.name!r}; "
                            f"allowed: {', '.join(sorted(self.defaults)) or 'none'}")
        out = dict(self.defaults)
        out.update({k: v for k, v in overrides.items() if v is not None})
        return out

    def exact(self, x, y, **params) -> dict:
        """The analytic solution at points (``params`` update the defaults).

        Parameters
        ----------
        x, y : array_like
            Coordinates.
        **params
            Case parameters.

        Returns
        -------
        dict
            At least ``"vx"``, ``"vy"``, ``"p"`` (arrays).
        """
        return self.solution(np.asarray(x, dtype=float), np.asarray(y, dtype=float), **self.params(**params))

    def viscosity(self, x, y, **params) -> np.ndarray:
        """Viscosity at points (arguments as :meth:`exact`)."""
        return np.asarray(self.eta(x, y, **self.params(**params)), dtype=float)

    def density(self, x, y, **params) -> np.ndarray:
        """Density at points, the body force being ``rho g`` (arguments as :meth:`exact`)."""
        return np.asarray(self.rho(x, y, **self.params(**params)), dtype=float)

    def grid(self, nx: int, ny: int | None = None):
        """The case's finite-difference grid with ``nx`` x ``ny`` basic nodes.

        Parameters
        ----------
        nx : int
        ny : int, optional
            Defaults to ``nx``.

        Returns
        -------
        fdmm.grid.Grid
        """
        from fdmm.grid import Grid  # not at import time: the DOLFINx script imports this module

        x0, x1, y0, y1 = self.domain
        return Grid(nx, nx if ny is None else ny, x0, x1, y0, y1)

    @property
    def area(self) -> float:
        """Area of the domain."""
        x0, x1, y0, y1 = self.domain
        return (x1 - x0) * (y1 - y0)


_registry: dict[str, Case] = {}
_origin: dict[str, str] = {}
_builtins_loaded = False
_plugins_loaded = False


def register(case: Case, *, origin: str | None = None) -> Case:
    """Register ``case`` under ``case.name`` (the same name again replaces it).

    Parameters
    ----------
    case : Case
    origin : str, optional
        Where it came from (default: the calling module); built-ins are listed first.

    Returns
    -------
    Case
        ``case`` unchanged.
    """
    if not isinstance(case, Case):
        raise TypeError(f"register() needs a Case, got {case!r}")
    _registry[case.name] = case
    _origin[case.name] = origin or sys._getframe(1).f_globals.get("__name__", "")
    return case


def unregister(name: str) -> None:
    """Remove a registered case (a test's throw-away case, for instance).

    Parameters
    ----------
    name : str
    """
    _registry.pop(name, None)
    _origin.pop(name, None)


def _load() -> None:
    global _builtins_loaded, _plugins_loaded
    if not _builtins_loaded:
        _builtins_loaded = True
        for module in BUILTIN_MODULES:
            importlib.import_module(module)
    if not _plugins_loaded:
        _plugins_loaded = True
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            try:
                register(ep.load(), origin=f"entry point {ep.name!r} = {ep.value!r}")
            except (Exception, SystemExit) as exc:  # a broken plugin, even one calling sys.exit, is skipped
                warnings.warn(f"skipping verification case plugin {ep.name!r} = {ep.value!r}: "
                              f"{type(exc).__name__}: {exc}", UserWarning, stacklevel=3)


def available() -> list[str]:
    """Names of the registered cases (built-ins first, in :data:`BUILTIN_MODULES` order)."""
    _load()
    return _ordered()


def _ordered() -> list[str]:
    rank = {m: i for i, m in enumerate(BUILTIN_MODULES)}
    names = list(_registry)
    return sorted(names, key=lambda n: (rank.get(_origin[n], len(rank)), names.index(n)))


def get(name: str) -> Case:
    """The case registered as ``name`` (case-insensitive).

    Parameters
    ----------
    name : str

    Returns
    -------
    Case

    Raises
    ------
    CaseError
        For an unknown name; the message lists the valid ones.
    """
    _load()
    try:
        return _registry[str(name).lower()]
    except KeyError:
        raise CaseError(f"unknown verification case {name!r}; allowed: {', '.join(_ordered())}") from None
