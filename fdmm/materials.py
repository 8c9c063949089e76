"""Materials (phases) and the table that evaluates them on marker arrays.

A :class:`Material` is a name and one law per property (:mod:`fdmm.laws`);
:class:`MaterialTable` evaluates the phases of a model together, vectorised per
phase: one boolean mask per phase present, no Python loop over markers
(:meth:`MaterialTable.evaluate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from fdmm.laws import PROPERTIES, PROPERTY_NAMES, Constant, Law, MaterialError, ThermalExpansion, make_law
from fdmm.spelling import closest


def _suggest(word: str, allowed: Iterable[str]) -> str:
    close = closest(word, allowed)
    return f"did you mean {close!r}? " if close else ""


def reference_density(density: Law, given: float | None = None) -> float | None:
    """The reference density ``rho_ref`` of a material's ``rho Cp`` in a Boussinesq model.

    Parameters
    ----------
    density : Law
        The material's density law.
    given : float, optional
        The material's own ``reference_density``, which takes precedence.

    Returns
    -------
    float or None
        ``given``; else the ``thermal_expansion`` law's ``rho0``, or a ``constant`` law's
        value when it is positive; ``None`` when none can be determined (density 0).
    """
    if given is not None:
        return float(given)
    if isinstance(density, ThermalExpansion):
        return float(density.rho0)
    if isinstance(density, Constant) and density.value > 0:
        return float(density.value)
    return None


# ---------------------------------------------------------------------------
# Materials and the table
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Material:
    """One phase: a name and a law per property (numbers are accepted and made ``constant``).

    Parameters
    ----------
    name : str
    density, viscosity : Law or float or mapping
    conductivity : Law or float or mapping, optional
        Default 3 W/(m K).
    heat_capacity : Law or float, optional
        Default 1000 J/(kg K).
    radiogenic_heat : Law or float, optional
        Default 0 W/m^3.
    expansivity : Law or float, optional
        Default 0 1/K.
    reference_density : float, optional
        ``rho_ref`` of ``rho Cp`` in a Boussinesq table (:func:`reference_density`); default:
        from the density law.
    """

    name: str
    density: Law
    viscosity: Law
    conductivity: Law = Constant(3.0)
    heat_capacity: Law = Constant(1000.0)
    radiogenic_heat: Law = Constant(0.0)
    expansivity: Law = Constant(0.0)
    reference_density: float | None = None

    def __post_init__(self) -> None:
        for prop in PROPERTY_NAMES:
            try:
                object.__setattr__(self, prop, make_law(prop, getattr(self, prop)))
            except MaterialError as exc:
                raise MaterialError(f"material {self.name!r}, {prop}: {exc}", exc.problems) from None
        ref = self.reference_density
        number = isinstance(ref, (int, float)) and not isinstance(ref, bool)
        if ref is not None and not (number and math.isfinite(ref) and ref > 0):
            raise MaterialError(f"material {self.name!r}, reference_density: must be a finite number > 0, "
                                f"got {ref!r}")

    def law(self, prop: str) -> Law:
        """The law of property ``prop``."""
        return getattr(self, prop)


def _integer_phase(phase, n: int, names: Sequence[str]) -> np.ndarray:
    phase = np.asarray(phase)
    if phase.dtype.kind not in "iu":
        if phase.dtype.kind == "f" and phase.size and np.all(np.isfinite(phase)) and np.all(phase == np.round(phase)):
            phase = phase.astype(np.int64)
        elif phase.size == 0:
            phase = phase.astype(np.int64)
        else:
            raise MaterialError(f"phase ids must be integers, got an array of dtype {phase.dtype}")
    if phase.size:
        lo, hi = int(phase.min()), int(phase.max())
        if lo < 0 or hi >= n:
            bad = lo if lo < 0 else hi
            listing = ", ".join(f"{i} {name}" for i, name in enumerate(names))
            raise MaterialError(f"phase id {bad} out of range; materials: {listing}")
    return phase


def _as_field(a, shape: tuple[int, ...], name: str) -> np.ndarray | None:
    if a is None:
        return None
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise MaterialError(f"{name} must be numeric") from None
    try:
        return np.broadcast_to(arr, shape)
    except ValueError:
        raise MaterialError(f"{name} has shape {arr.shape}, which does not match the phase array {shape}") from None


class MaterialTable:
    """The phases of a model, evaluated together on marker arrays.

    Parameters
    ----------
    materials : sequence of Material
        In phase-id order (material ``i`` has phase id ``i``).
    boussinesq : bool, optional
        The energy equation's ``rho Cp`` (:meth:`rho_cp`) takes each material's reference
        density instead of its density law (``physics.boussinesq``); default ``False``.

    Examples
    --------
    >>> table = MaterialTable([Material("medium", 3200.0, 1e21), Material("block", 3300.0, 1e27)])
    >>> table.evaluate(np.array([0, 1, 1]), properties=("density",))["density"]
    array([3200., 3300., 3300.])
    """

    def __init__(self, materials: Sequence[Material], boussinesq: bool = False) -> None:
        materials = tuple(materials)
        if not materials:
            raise MaterialError("a material table needs at least one material")
        for m in materials:
            if not isinstance(m, Material):
                raise MaterialError(f"expected Material objects, got {type(m).__name__}")
        names = [m.name for m in materials]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise MaterialError(f"duplicate material names: {', '.join(dup)}")
        self._materials = materials
        self._index = {m.name: i for i, m in enumerate(materials)}
        self.boussinesq = bool(boussinesq)
        refs = [reference_density(m.density, m.reference_density) for m in materials]
        self._rho_ref = np.array([np.nan if r is None else r for r in refs])

    @classmethod
    def from_config(cls, config) -> "MaterialTable":
        """Build from a :class:`fdmm.config.ModelConfig` (its ``materials``, in id order; ``physics.boussinesq``)."""
        mats = []
        for mc in sorted(config.materials, key=lambda m: m.id):
            mats.append(Material(mc.name, mc.density, mc.viscosity, mc.conductivity, mc.heat_capacity,
                                 mc.radiogenic_heat, mc.expansivity, mc.reference_density))
        return cls(mats, config.physics.boussinesq)

    # ----------------------------------------------------------- inspection
    @property
    def materials(self) -> tuple[Material, ...]:
        """The materials, in phase-id order."""
        return self._materials

    @property
    def names(self) -> tuple[str, ...]:
        """Material names, in phase-id order."""
        return tuple(m.name for m in self._materials)

    def __len__(self) -> int:
        return len(self._materials)

    def index(self, name: str) -> int:
        """Phase id of material ``name``."""
        try:
            return self._index[name]
        except KeyError:
            raise MaterialError(f"unknown material {name!r}; {_suggest(name, self._index)}"
                                f"materials: {', '.join(self._index)}") from None

    def needs_temperature(self, properties: Iterable[str] = PROPERTY_NAMES) -> bool:
        """Whether any law of these properties depends on temperature."""
        return any(m.law(p).uses_temperature for m in self._materials for p in properties)

    def needs_pressure(self, properties: Iterable[str] = PROPERTY_NAMES) -> bool:
        """Whether any law of these properties depends on pressure."""
        return any(m.law(p).uses_pressure for m in self._materials for p in properties)

    def needs_strain_rate(self, properties: Iterable[str] = PROPERTY_NAMES) -> bool:
        """Whether any law of these properties depends on the strain-rate invariant (a creep law)."""
        return any(m.law(p).uses_strain_rate for m in self._materials for p in properties)

    # ----------------------------------------------------------- evaluation
    def evaluate(self, phase, T=None, P=None, properties: Iterable[str] = PROPERTY_NAMES,
                 e_II=None) -> dict[str, np.ndarray]:
        """Per-marker material properties.

        Parameters
        ----------
        phase : array_like of int
            Phase id of each marker.
        T : array_like, optional
            Temperature (K), broadcast to ``phase``; needed when a requested law
            depends on temperature.
        P : array_like, optional
            Pressure (Pa); needed by Arrhenius laws with an activation volume.
        properties : iterable of str, optional
            Which properties to compute (default all of :data:`PROPERTY_NAMES`).
        e_II : array_like, optional
            Strain-rate invariant (1/s), ``>= 0``, for the laws that take it (the creep laws,
            :mod:`fdmm.creep`); without it (or where it is 0) they use their ``e_ref``.

        Returns
        -------
        dict of str to ndarray
            One float array of ``phase``'s shape per requested property.

        Raises
        ------
        MaterialError
            Bad phase ids, a missing or invalid temperature/pressure for a law
            that needs it, or a non-finite / out-of-range result; the message
            names the material and the property.
        """
        properties = tuple(properties)
        for p in properties:
            if p not in PROPERTIES:
                raise MaterialError(f"unknown property {p!r}; {_suggest(p, PROPERTIES)}"
                                    f"allowed: {', '.join(PROPERTIES)}")
        phase = _integer_phase(phase, len(self), self.names)
        T = _as_field(T, phase.shape, "temperature")
        P = _as_field(P, phase.shape, "pressure")
        E = _as_field(e_II, phase.shape, "strain-rate invariant")
        masks: list[np.ndarray | slice | None] = []
        for i in range(len(self)):
            m = phase == i
            count = int(np.count_nonzero(m))
            # a phase that holds every marker takes the whole arrays (no copies through a boolean mask)
            masks.append(None if count == 0 else slice(None) if count == m.size else m)
        out = {}
        for prop in properties:
            values = np.empty(phase.shape, dtype=float)
            for i, (mat, mask) in enumerate(zip(self._materials, masks)):
                if mask is None:
                    continue
                law = mat.law(prop)
                if isinstance(law, Constant):
                    values[mask] = law.value
                    continue
                Tm = None if T is None else T[mask]
                Pm = None if P is None else P[mask]
                problem = law.check_inputs(Tm, Pm)
                Em = None if E is None or not law.uses_strain_rate else E[mask]
                bad = None if Em is None else ~(np.isfinite(Em) & (Em >= 0))
                if problem is None and bad is not None and bad.any():
                    problem = f"the strain-rate invariant is not finite and >= 0 at {int(bad.sum())} markers"
                if problem is not None:
                    raise MaterialError(f"material {mat.name!r} (phase {i}), {prop} law {law.law!r}: {problem}")
                v = law.evaluate(Tm, Pm, e_II=Em) if law.uses_strain_rate else law.evaluate(Tm, Pm)
                self._check_result(v, mat, i, prop, law, Tm)
                values[mask] = v
            out[prop] = values
        return out

    def rho_cp(self, phase, props: dict[str, np.ndarray]) -> np.ndarray:
        """The volumetric heat capacity ``rho Cp`` of the energy equation on the markers.

        Parameters
        ----------
        phase : array_like of int
            Phase id of each marker.
        props : dict of str to ndarray
            The markers' properties (:meth:`evaluate`): ``heat_capacity``, and ``density`` unless
            the table is Boussinesq.

        Returns
        -------
        ndarray
            ``density * heat_capacity``; in a Boussinesq table ``rho_ref * heat_capacity`` with each
            phase's reference density (:func:`reference_density`), which does not vary with
            temperature: the density law then enters the buoyancy only.

        Raises
        ------
        MaterialError
            Boussinesq, and a material present has no reference density (density 0 and no
            ``reference_density``).
        """
        if not self.boussinesq:
            return props["density"] * props["heat_capacity"]
        phase = _integer_phase(phase, len(self), self.names)
        rho = self._rho_ref[phase]
        if np.isnan(rho).any():
            mat = self._materials[int(phase[np.flatnonzero(np.isnan(rho))[0]])]
            raise MaterialError(f"material {mat.name!r}: a Boussinesq model's rho Cp needs a reference density, "
                                "and its density law gives none: give it a reference_density > 0")
        return rho * props["heat_capacity"]

    def evaluate_property(self, prop: str, phase, T=None, P=None, e_II=None) -> np.ndarray:
        """One property; see :meth:`evaluate`."""
        return self.evaluate(phase, T, P, (prop,), e_II)[prop]

    @staticmethod
    def _check_result(v: np.ndarray, mat: Material, i: int, prop: str, law: Law, T: np.ndarray | None) -> None:
        spec = PROPERTIES[prop]
        ok = np.isfinite(v) & ((v > 0) if spec.strictly_positive else (v >= 0))
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            at = f" at T = {float(T[k]):.6g}" if T is not None else ""
            rel = "positive" if spec.strictly_positive else "non-negative"
            raise MaterialError(f"material {mat.name!r} (phase {i}), {prop} law {law.law!r}: value {v[k]!r}{at} "
                                f"is not a finite {rel} {prop} ({int((~ok).sum())} markers)")


def limit_viscosity(eta: np.ndarray, eta_min: float | None, eta_max: float | None) -> tuple[np.ndarray, int, int]:
    """Apply the viscosity cut-offs to per-marker viscosities.

    Parameters
    ----------
    eta : ndarray
        Viscosities of the markers (not modified).
    eta_min, eta_max : float or None
        The cut-offs (``physics.eta_min`` / ``physics.eta_max``); ``None``: none on that side.

    Returns
    -------
    eta : ndarray
        ``eta`` clipped to ``[eta_min, eta_max]`` (the same array when no cut-off is given).
    below, above : int
        How many markers were raised to ``eta_min`` and lowered to ``eta_max``.
    """
    if eta_min is None and eta_max is None:
        return eta, 0, 0
    below = int(np.count_nonzero(eta < eta_min)) if eta_min is not None else 0
    above = int(np.count_nonzero(eta > eta_max)) if eta_max is not None else 0
    return np.clip(eta, eta_min, eta_max), below, above


class ViscosityRangeError(RuntimeError):
    """The markers' viscosities span more than double precision resolves (:func:`check_viscosity_span`)."""


def check_viscosity_span(eta: np.ndarray, names: Sequence[str], phase: np.ndarray, si: bool) -> None:
    """Refuse markers' viscosities that span more than ``1/eps`` (4.5e15): no solve resolves them.

    Beyond that ratio the smaller viscosity is lost in round-off beside the larger wherever
    they meet, whatever the solver (docs/solvers.md, 'Viscosity contrast': already 1e12
    misses the tolerance on 51 x 51 nodes). Even where the solve's own check cannot see it
    (a coarse grid on which every node touches the stiff material) the result is not the
    model's, so the step stops here, naming the materials (``names`` by the markers' ``phase``)
    and the cut-off keys.

    Raises
    ------
    ViscosityRangeError
    """
    if eta.size == 0:
        return
    lo, hi = int(np.argmin(eta)), int(np.argmax(eta))
    if not (eta[lo] > 0 and np.isfinite(eta[hi])):
        return  # the Stokes solver's input check names such a field
    limit = 1 / np.finfo(float).eps
    digits = math.log10(float(eta[hi])) - math.log10(float(eta[lo]))  # the ratio itself may overflow
    if not digits > math.log10(limit):
        return
    unit = " Pa s" if si else ""
    raise ViscosityRangeError(
        f"the markers' viscosities span {float(eta[lo]):.3g}{unit} (materials.{names[phase[lo]]}.viscosity) to "
        f"{float(eta[hi]):.3g}{unit} (materials.{names[phase[hi]]}.viscosity), a ratio of 1e{digits:.0f}: beyond "
        f"1/eps = {limit:.2g} the smaller viscosity is lost in round-off beside the larger and no solver "
        "resolves the flow; limit the span with physics.eta_min / physics.eta_max (docs/solvers.md, "
        "'Viscosity contrast')")
