"""Drucker-Prager plasticity with strain softening and viscoplastic regularisation (issue #13, item 3).

The yield stress of a plastic material at total pressure ``P`` and accumulated plastic strain
``eps`` (a marker field, ``plastic_strain``)::

    tau_y = C(eps) cos(phi(eps)) + max(P, 0) sin(phi(eps))

``phi = 0`` is von Mises. ``C`` and ``phi`` go linearly from their initial values at ``eps = e0``
to the softened ones at ``e1`` and stay there. Tension (``P < 0``) is taken as ``P = 0``: the
yield stress is the cohesion there (no tensile failure mode).

The return map, for a marker whose visco-elastic viscosity is ``eta_ve`` and whose effective
strain rate (the strain rate plus the elastic history term, :mod:`fdmm.elasticity`) has the
invariant ``e_II``: the trial stress ``2 eta_ve e_II``; where it exceeds ``tau_y``, a plastic
element with the regularisation viscosity ``eta_vp`` in series (Duretz et al. 2019) gives

    tau_II = tau_y + 2 eta_vp e_pl,   e_pl = e_II - tau_II / (2 eta_ve)
    =>  tau_II = (tau_y + 2 eta_vp e_II) / (1 + eta_vp / eta_ve),  eta_vep = tau_II / (2 e_II)

(``eta_vp = 0``: ``tau_II = tau_y``, the classical rate-independent limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class PhasePlasticity:
    """The plasticity parameters of every phase, as arrays indexed by phase id.

    Attributes
    ----------
    plastic : ndarray of bool
        Which phases yield.
    cohesion, cohesion_softened, friction, friction_softened : ndarray
        ``C`` and ``phi`` (radians) before and after softening (equal where there is none).
    e0, e1 : ndarray
        The plastic strain range of the softening.
    regularisation : ndarray
        ``eta_vp`` (0: none).
    """

    plastic: np.ndarray
    cohesion: np.ndarray
    cohesion_softened: np.ndarray
    friction: np.ndarray
    friction_softened: np.ndarray
    e0: np.ndarray
    e1: np.ndarray
    regularisation: np.ndarray

    @classmethod
    def from_configs(cls, plasticity: Sequence) -> "PhasePlasticity | None":
        """From the materials' ``plasticity`` tables (in phase-id order, ``None`` where absent)."""
        if all(p is None for p in plasticity):
            return None
        rows = []
        for p in plasticity:
            if p is None:
                rows.append((False, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0))  # never used: tau_y = inf
                continue
            c1 = p.cohesion if p.cohesion_softened is None else p.cohesion_softened
            f1 = p.friction if p.friction_softened is None else p.friction_softened
            e0, e1 = p.softening_strain if p.softening_strain is not None else (0.0, 1.0)
            rows.append((True, p.cohesion, c1, math.radians(p.friction), math.radians(f1), e0, e1,
                         p.regularisation))
        cols = list(zip(*rows))
        return cls(np.array(cols[0], dtype=bool), *(np.array(c, dtype=float) for c in cols[1:]))

    @property
    def softens(self) -> bool:
        """Whether any phase's cohesion or friction angle changes with the plastic strain."""
        return bool(np.any(self.cohesion_softened != self.cohesion) or np.any(self.friction_softened != self.friction))

    @property
    def needs_pressure(self) -> bool:
        """Whether a yield stress depends on the pressure (a friction angle above zero)."""
        return bool(np.any(self.friction[self.plastic] > 0) or np.any(self.friction_softened[self.plastic] > 0))

    def yield_stress(self, phase: np.ndarray, plastic_strain: np.ndarray, P: np.ndarray | None) -> np.ndarray:
        """``tau_y`` at the markers (``inf`` for phases that do not yield).

        Parameters
        ----------
        phase : ndarray of int
        plastic_strain : ndarray
            The markers' accumulated plastic strain.
        P : ndarray or None
            The total pressure at the markers (``None``: all friction angles are zero).
        """
        if not self.softens:  # per-phase constants: two gathers instead of the softening's arithmetic
            tau_y = np.where(self.plastic, self.cohesion * np.cos(self.friction), np.inf)[phase]
            if P is not None:
                tau_y = tau_y + np.maximum(P, 0.0) * np.sin(self.friction)[phase]
            return tau_y
        w = np.clip((plastic_strain - self.e0[phase]) / (self.e1[phase] - self.e0[phase]), 0.0, 1.0)
        C = self.cohesion[phase] + w * (self.cohesion_softened[phase] - self.cohesion[phase])
        phi = self.friction[phase] + w * (self.friction_softened[phase] - self.friction[phase])
        tau_y = C * np.cos(phi)
        if P is not None:
            tau_y = tau_y + np.maximum(P, 0.0) * np.sin(phi)
        return np.where(self.plastic[phase], tau_y, np.inf)


def return_map(eta_ve: np.ndarray, e_II: np.ndarray, tau_y: np.ndarray,
               eta_vp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The visco-elasto-plastic viscosity of markers (see the module notes).

    Parameters
    ----------
    eta_ve : ndarray
        Visco-elastic viscosity.
    e_II : ndarray
        Invariant of the effective strain rate.
    tau_y : ndarray
        Yield stress (``inf``: no yield).
    eta_vp : ndarray
        Regularisation viscosity.

    Returns
    -------
    eta : ndarray
        ``eta_vep`` where yielding, else ``eta_ve``.
    yielding : ndarray of bool
    plastic_rate : ndarray
        ``e_pl = e_II - tau_II / (2 eta_ve)`` (0 where not yielding).
    """
    trial = 2.0 * eta_ve * e_II
    yielding = trial > tau_y
    eta = eta_ve.copy()
    rate = np.zeros_like(eta_ve)
    if yielding.any():
        y = yielding
        tau = (tau_y[y] + 2.0 * eta_vp[y] * e_II[y]) / (1.0 + eta_vp[y] / eta_ve[y])
        eta[y] = tau / (2.0 * e_II[y])
        rate[y] = np.maximum(e_II[y] - tau / (2.0 * eta_ve[y]), 0.0)
    return eta, yielding, rate


__all__ = ["PhasePlasticity", "return_map"]
