"""The grid fields of one time step, as one typed bundle.

The marker -> grid stage of a step (:meth:`fdmm.stepping.Model.grid_fields`) produces a
:class:`GridFields`; the Stokes solver, the energy step, the heating terms, the outputs and
the report consume it by attribute. Which optional fields a step interpolates is decided by
what the heating terms switched on declare they need (:func:`interpolated_fields`): each
interpolation is a pass over every marker.

Locations follow the grid shorthand of :mod:`fdmm.grid`:

============ ========== ==============================================================
field        location   meaning
============ ========== ==============================================================
``eta_s``    nodes      shear viscosity (Pa s)
``eta_n``    centres    normal viscosity
``rho_vx``   vx         density at the vx points (the x momentum equation's buoyancy)
``rho_vy``   vy         density at the vy points
``T``        centres    temperature at the start of the step (thermal models)
``rhocp``    centres    volumetric heat capacity ``rho Cp``
``k``        centres    thermal conductivity
``Hr``       centres    radiogenic heat production per volume (radiogenic heating)
``rho``      centres    density (adiabatic heating)
``alpha``    centres    thermal expansivity (adiabatic heating)
``T_new``    centres    temperature after the step's energy solve
``fx``       vx         elastic history force ``div(chi tau_old)`` (elastic models, :mod:`fdmm.elasticity`)
``fy``       vy         its y component
============ ========== ==============================================================
"""

from __future__ import annotations

from dataclasses import dataclass, fields as dataclass_fields
from typing import Iterable

import numpy as np

#: Optional centre fields: the marker property each is interpolated from.
OPTIONAL_SOURCES: dict[str, str] = {"Hr": "radiogenic_heat", "rho": "density", "alpha": "expansivity"}

#: Heating-term inputs computed from other grid fields, and the grid fields they are computed from
#: (the total pressure ``P`` adds the lithostatic pressure of ``rho`` to the dynamic pressure).
DERIVED_INPUTS: dict[str, tuple[str, ...]] = {"P": ("rho",)}


#: Names for ``[output] fields`` and the arrays of the ParaView grid files each selects
#: (velocity is written as one vector at the nodes; eta_s also as its log10; p as the total
#: pressure referenced to the top surface, ``p``, and the dynamic pressure, ``p_dynamic``,
#: :mod:`fdmm.pressure`; e_II and tau_II, the second invariants of the strain rate and of the
#: stress at the centres, :mod:`fdmm.invariants`: ``2 eta_n e_II``, in elastic models the invariant of the
#: markers' stress; plastic_strain, the markers' accumulated plastic strain, and yielding, the fraction of
#: markers that yielded in the step, at the centres, :mod:`fdmm.rheology`).
#: Their units: :data:`fdmm.output_units.GRID_ARRAY_UNITS`.
WRITABLE: dict[str, tuple[str, ...]] = {
    "phase": ("phase",), "rho": ("rho",), "eta_s": ("eta_s", "log10_eta_s"), "eta_n": ("eta_n",),
    "vx": ("velocity",), "vy": ("velocity",), "p": ("p", "p_dynamic"), "T": ("T",), "k": ("k",),
    "e_II": ("e_II",), "tau_II": ("tau_II",), "plastic_strain": ("plastic_strain",), "yielding": ("yielding",),
}


def written_arrays(names) -> set[str]:
    """The ParaView array names that ``[output] fields`` names select (see :data:`WRITABLE`)."""
    return {a for n in names for a in WRITABLE[n]}


@dataclass
class GridFields:
    """Material fields on the grid for one step (see the module table for locations).

    The four Stokes inputs are always present; the thermal fields are ``None`` for a model
    without the energy equation, and the heating fields unless a heating term needs them.
    """

    eta_s: np.ndarray
    eta_n: np.ndarray
    rho_vx: np.ndarray
    rho_vy: np.ndarray
    T: np.ndarray | None = None
    rhocp: np.ndarray | None = None
    k: np.ndarray | None = None
    Hr: np.ndarray | None = None
    rho: np.ndarray | None = None
    alpha: np.ndarray | None = None
    T_new: np.ndarray | None = None
    fx: np.ndarray | None = None
    fy: np.ndarray | None = None

    def present(self) -> dict[str, np.ndarray]:
        """The fields that are set, by name (for outputs and inspection)."""
        return {f.name: getattr(self, f.name) for f in dataclass_fields(self) if getattr(self, f.name) is not None}

    def heating_inputs(self, requires: Iterable[str]) -> dict[str, np.ndarray]:
        """The grid fields named in ``requires`` that this bundle holds (inputs of the heating terms).

        Names that are not grid fields (velocities, the total pressure) are the caller's to add.
        """
        names = {f.name for f in dataclass_fields(self)}
        return {n: getattr(self, n) for n in requires if n in names and getattr(self, n) is not None}


def interpolated_fields(requires: Iterable[str]) -> tuple[str, ...]:
    """The optional centre fields (:data:`OPTIONAL_SOURCES`) that heating terms requiring ``requires`` need.

    Parameters
    ----------
    requires : iterable of str
        The union of the heating terms' ``requires``.

    Returns
    -------
    tuple of str
        In the order of :data:`OPTIONAL_SOURCES`.
    """
    need = set(requires)
    for derived, sources in DERIVED_INPUTS.items():
        if derived in need:
            need.update(sources)
    return tuple(name for name in OPTIONAL_SOURCES if name in need)
