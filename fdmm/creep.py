"""Creep laws: dislocation (power-law), diffusion and composite creep viscosities.

Viscosity laws of the ``viscosity`` property (registered in :data:`fdmm.laws.LAWS`), in the
invariant form of Gerya (2010, ch. 6) and LaMEM's rheology database. With ``e_II`` the second
invariant of the strain rate (:mod:`fdmm.invariants`), ``R`` the gas constant:

``dislocation_creep``
    ``eta = 0.5 A^(-1/n) e_II^(1/n - 1) exp((E + P V) / (n R T))``
``diffusion_creep``
    ``eta = 0.5 A^(-1) d^m exp((E + P V) / (R T))`` (``n = 1``; grain size ``d``, exponent ``m``)
``composite_creep``
    the harmonic sum ``1/eta = 1/eta_disl + 1/eta_diff`` of the two at the same ``T``, ``P``,
    ``e_II`` (the parts deform at the same strain rate, their strain rates add at equal stress).

**The prefactor.** ``A`` is the prefactor of the *invariant* flow law
``e_II = A tau_II^n exp(-(E + P V)/(R T))`` (SI: ``Pa^-n s^-1``, diffusion creep
``Pa^-1 m^m s^-1``). Laboratory flow laws are measured in other geometries; give their
prefactor instead as

* ``A_uniaxial``: uniaxial or triaxial compression, ``e_axial = A_uniaxial (sigma1 - sigma3)^n``
  (e.g. Hirth & Kohlstedt 2003). There ``tau_II = (sigma1 - sigma3)/sqrt(3)`` and
  ``e_II = sqrt(3)/2 e_axial``, so ``A = A_uniaxial 3^((n+1)/2) / 2``.
* ``A_simple_shear``: simple shear (torsion), ``gamma = A_simple_shear (sigma1 - sigma3)^n`` with
  the engineering shear rate ``gamma = 2 e_xy`` and ``sigma1 - sigma3 = 2 tau_xy``. There
  ``e_II = gamma/2``, ``tau_II = tau_xy``, so ``A = A_simple_shear 2^(n-1)``.

(Gerya 2010, eq. 6.x; LaMEM's ``_UniAxial_`` and ``_SimpleShear_`` corrections.) Exactly one of
``A``, ``A_uniaxial``, ``A_simple_shear`` is given. A water-fugacity or ``C_OH^r`` term, and
MPa-based units, are folded into the prefactor by the user:
``A [Pa^-n s^-1] = A [MPa^-n s^-1] 1e-6^n`` (docs/rheology.md).

**No flow yet.** Where ``e_II`` is not given (the first step: no Stokes solve yet) or is zero
(a model at rest), dislocation creep takes the reference strain rate ``e_ref`` (default
1e-15, 1/s in SI models; in the model's own units otherwise). In a run a step starts from the
previous step's invariant at the markers (:meth:`fdmm.stepping.Model.marker_strain_rate`) and
its Picard iterations (:mod:`fdmm.nonlinear`) take each iterate's own (docs/rheology.md).

All three need ``T > 0`` (kelvin) and, with a non-zero activation volume ``V``, the pressure;
optional cut-offs ``min`` and ``max`` apply to the result (``physics.eta_min`` / ``eta_max``
apply after every law, :func:`fdmm.materials.limit_viscosity`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fdmm.law_base import R_GAS, Law, MaterialError, _check_limits, _finite, _fmt, _limits, _positive, _raise

#: The reference strain rate creep laws take where no flow exists yet (1/s in SI models).
E_REF_DEFAULT: float = 1e-15


def invariant_prefactor(A: float, n: float, experiment: str = "invariant") -> float:
    """The invariant-form prefactor of a flow law measured in ``experiment`` (see the module notes).

    Parameters
    ----------
    A : float
        The prefactor as measured (SI units).
    n : float
        Stress exponent.
    experiment : {"invariant", "uniaxial", "simple_shear"}

    Returns
    -------
    float
        ``A`` (invariant), ``A 3^((n+1)/2) / 2`` (uniaxial) or ``A 2^(n-1)`` (simple shear).
    """
    factors = {"invariant": 1.0, "uniaxial": 3.0 ** ((n + 1) / 2) / 2, "simple_shear": 2.0 ** (n - 1)}
    if experiment not in factors:
        raise MaterialError(f"experiment must be one of {', '.join(factors)}, got {experiment!r}")
    return A * factors[experiment]


def _prefactor(values: dict[str, float | None], n: float, p: list, suffix: str = "") -> float | None:
    """The invariant prefactor of exactly one given ``A``, ``A_uniaxial``, ``A_simple_shear`` (keys + suffix)."""
    keys = {"invariant": f"A{suffix}", "uniaxial": f"A{suffix}_uniaxial", "simple_shear": f"A{suffix}_simple_shear"}
    given = [(exp, key) for exp, key in keys.items() if values[key] is not None]
    for _, key in given:
        _positive(key, values[key], p)
    if len(given) != 1:
        what = "none" if not given else ", ".join(k for _, k in given)
        p.append((keys["invariant"], f"give exactly one of {', '.join(keys.values())} (given: {what})"))
        return None
    exp, key = given[0]
    if not (math.isfinite(values[key]) and values[key] > 0 and math.isfinite(n) and n > 0):
        return None
    return invariant_prefactor(values[key], n, exp)


class _Creep(Law):
    """What the creep laws share: ``T > 0``, the pressure with ``V != 0``, the result as a logarithm."""

    properties: ClassVar[tuple[str, ...]] = ("viscosity",)

    @property
    def uses_pressure(self) -> bool:
        """True when an activation volume is non-zero."""
        return any(getattr(self, k, 0.0) not in (0.0, None) for k in ("V", "V_disl", "V_diff"))

    def check_inputs(self, T, P) -> str | None:
        """As :meth:`fdmm.law_base.Law.check_inputs`, plus ``T > 0``."""
        problem = super().check_inputs(T, P)
        if problem is None and T.size and not T.min() > 0.0:
            problem = f"needs absolute temperature T > 0 (K); got T = {_fmt(float(T.min()))}"
        return problem

    @property
    def A_invariant(self) -> float:
        """The prefactor of the invariant form (Pa^-n s^-1; diffusion creep Pa^-1 m^m s^-1)."""
        return self._A

    def log_viscosity(self, T, P=None, e_II=None) -> np.ndarray:  # pragma: no cover
        """``ln eta`` before the cut-offs."""
        raise NotImplementedError

    def evaluate(self, T=None, P=None, e_II=None) -> np.ndarray:
        """Viscosity at ``T`` (K), ``P`` (Pa) and strain-rate invariant ``e_II`` (1/s)."""
        log_v = np.array(self.log_viscosity(T, P, e_II), dtype=float)
        if T is not None and log_v.shape != np.shape(T):  # a law without T, P, e_II terms gives a scalar
            log_v = np.full(np.shape(T), log_v)
        return _limits(log_v, self.min, self.max)


def _activation(T, P, E: float, V: float, R: float) -> np.ndarray:
    """``(E + P V) / (R T)`` (the scalar 0 when ``E = V = 0``: no pass over the markers)."""
    if E == 0.0 and V == 0.0:
        return 0.0
    T = np.asarray(T, dtype=float)
    q = E / (R * T)
    if V != 0.0:
        q = q + np.asarray(P, dtype=float) * V / (R * T)
    return q


def _effective_rate(e_II, e_ref: float, shape) -> np.ndarray:
    """``e_II`` where it is positive, ``e_ref`` where it is zero or not given."""
    if e_II is None:
        return np.full(shape, e_ref)
    e = np.asarray(e_II, dtype=float)
    return np.where(e > 0.0, e, e_ref)


@dataclass(frozen=True)
class DislocationCreep(_Creep):
    """Dislocation (power-law) creep, ``eta = 0.5 A^(-1/n) e_II^(1/n - 1) exp((E + P V)/(n R T))``.

    Parameters
    ----------
    n : float
        Stress exponent, ``> 0`` (3 to 3.5 for olivine).
    E : float
        Activation energy (J/mol), ``>= 0``.
    A, A_uniaxial, A_simple_shear : float, optional
        The prefactor (``Pa^-n s^-1``) in the invariant form, or as measured in uniaxial
        compression or simple shear (module notes); exactly one.
    V : float, optional
        Activation volume (m^3/mol), default 0.
    R : float, optional
        Gas constant, default :data:`fdmm.law_base.R_GAS`.
    e_ref : float, optional
        The strain rate taken where ``e_II`` is zero or not known yet, default :data:`E_REF_DEFAULT`.
    min, max : float, optional
        Cut-offs applied to the result.
    """

    law: ClassVar[str] = "dislocation_creep"
    uses_strain_rate: ClassVar[bool] = True

    n: float
    E: float
    A: float | None = None
    A_uniaxial: float | None = None
    A_simple_shear: float | None = None
    V: float = 0.0
    R: float = R_GAS
    e_ref: float = E_REF_DEFAULT
    min: float | None = None
    max: float | None = None

    def __post_init__(self) -> None:
        p: list = []
        _positive("n", self.n, p)
        _positive("E", self.E, p, strict=False)
        _finite("V", self.V, p)
        _positive("R", self.R, p)
        _positive("e_ref", self.e_ref, p)
        object.__setattr__(self, "_A", _prefactor(vars(self), self.n, p))
        _check_limits(self, p)
        _raise(self.law, p)

    def log_viscosity(self, T, P=None, e_II=None) -> np.ndarray:
        """``ln eta`` before the cut-offs."""
        T = np.asarray(T, dtype=float)
        e = _effective_rate(e_II, self.e_ref, T.shape)
        n = self.n
        return (math.log(0.5) - math.log(self._A) / n + (1.0 / n - 1.0) * np.log(e)
                + _activation(T, P, self.E, self.V, self.R) / n)


@dataclass(frozen=True)
class DiffusionCreep(_Creep):
    """Diffusion (linear, grain-size sensitive) creep, ``eta = 0.5 A^(-1) d^m exp((E + P V)/(R T))``.

    Parameters
    ----------
    E : float
        Activation energy (J/mol), ``>= 0``.
    A, A_uniaxial, A_simple_shear : float, optional
        The prefactor (``Pa^-1 m^m s^-1``) in the invariant form, or as measured (module notes,
        with ``n = 1``: factors 3/2 and 1); exactly one.
    d : float, optional
        Grain size (m); needed when ``m != 0``.
    m : float, optional
        Grain-size exponent, default 0 (2 to 3 for olivine).
    V, R, min, max : float, optional
        As :class:`DislocationCreep`.
    """

    law: ClassVar[str] = "diffusion_creep"

    E: float
    A: float | None = None
    A_uniaxial: float | None = None
    A_simple_shear: float | None = None
    d: float | None = None
    m: float = 0.0
    V: float = 0.0
    R: float = R_GAS
    min: float | None = None
    max: float | None = None

    def __post_init__(self) -> None:
        p: list = []
        _positive("E", self.E, p, strict=False)
        _positive("d", self.d, p)
        _finite("m", self.m, p)
        if self.m != 0.0 and self.d is None:
            p.append(("d", f"the grain size is required with a grain-size exponent m = {_fmt(self.m)}"))
        _finite("V", self.V, p)
        _positive("R", self.R, p)
        object.__setattr__(self, "_A", _prefactor(vars(self), 1.0, p))
        _check_limits(self, p)
        _raise(self.law, p)

    def log_viscosity(self, T, P=None, e_II=None) -> np.ndarray:
        """``ln eta`` before the cut-offs (``e_II`` is not used: the law is linear)."""
        grain = self.m * math.log(self.d) if self.m != 0.0 else 0.0
        return math.log(0.5) - math.log(self._A) + grain + _activation(T, P, self.E, self.V, self.R)


#: Parameters of :class:`CompositeCreep` and the part (law, parameter) each is passed to.
_COMPOSITE_KEYS: dict[str, tuple[str, str]] = {
    "n": ("disl", "n"), "E_disl": ("disl", "E"), "A_disl": ("disl", "A"),
    "A_disl_uniaxial": ("disl", "A_uniaxial"), "A_disl_simple_shear": ("disl", "A_simple_shear"),
    "V_disl": ("disl", "V"), "E_diff": ("diff", "E"), "A_diff": ("diff", "A"),
    "A_diff_uniaxial": ("diff", "A_uniaxial"), "A_diff_simple_shear": ("diff", "A_simple_shear"),
    "V_diff": ("diff", "V"), "d": ("diff", "d"), "m": ("diff", "m"),
}


@dataclass(frozen=True)
class CompositeCreep(_Creep):
    """Dislocation and diffusion creep in parallel: ``1/eta = 1/eta_disl + 1/eta_diff``.

    The parameters are those of :class:`DislocationCreep` (suffix ``_disl``; ``n``) and of
    :class:`DiffusionCreep` (suffix ``_diff``; ``d``, ``m``), with one ``R``, ``e_ref`` and
    cut-offs ``min``, ``max`` applied to the sum (not to the parts). ``A_disl_uniaxial`` is the
    dislocation prefactor measured in uniaxial compression, and so on.
    """

    law: ClassVar[str] = "composite_creep"
    uses_strain_rate: ClassVar[bool] = True

    n: float
    E_disl: float
    E_diff: float
    A_disl: float | None = None
    A_disl_uniaxial: float | None = None
    A_disl_simple_shear: float | None = None
    V_disl: float = 0.0
    A_diff: float | None = None
    A_diff_uniaxial: float | None = None
    A_diff_simple_shear: float | None = None
    V_diff: float = 0.0
    d: float | None = None
    m: float = 0.0
    R: float = R_GAS
    e_ref: float = E_REF_DEFAULT
    min: float | None = None
    max: float | None = None

    def __post_init__(self) -> None:
        p: list = []
        args: dict[str, dict] = {"disl": {"R": self.R, "e_ref": self.e_ref}, "diff": {"R": self.R}}
        back: dict[tuple[str, str], str] = {}
        for key, (part, name) in _COMPOSITE_KEYS.items():
            args[part][name] = getattr(self, key)
            back[(part, name)] = key
        parts = []
        for part, cls in (("disl", DislocationCreep), ("diff", DiffusionCreep)):
            try:
                parts.append(cls(**args[part]))
            except MaterialError as exc:
                for k, msg in exc.problems:  # name the composite's own keys
                    msg = re.sub(r"\bA(_uniaxial|_simple_shear)?\b", rf"A_{part}\1", msg)
                    p.append((back.get((part, k), k), msg))
        object.__setattr__(self, "parts", tuple(parts))
        _check_limits(self, p)
        _raise(self.law, p)

    def log_viscosity(self, T, P=None, e_II=None) -> np.ndarray:
        """``ln eta = -ln(1/eta_disl + 1/eta_diff)``, summed in logarithms (no overflow)."""
        disl, diff = (part.log_viscosity(T, P, e_II) for part in self.parts)
        return -np.logaddexp(-disl, -diff)


#: The creep laws, for the registry of :mod:`fdmm.laws`.
CREEP_LAWS: tuple[type[Law], ...] = (DislocationCreep, DiffusionCreep, CompositeCreep)

__all__ = ["CREEP_LAWS", "CompositeCreep", "DiffusionCreep", "DislocationCreep", "E_REF_DEFAULT",
           "invariant_prefactor"]
