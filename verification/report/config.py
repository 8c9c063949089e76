"""What the verification report runs and the records it keeps: configuration, case variants, orders.

:class:`ReportConfig` is the matrix; :func:`case_variants` reads the case registry
(:mod:`verification.cases`: each case's title, parameter variants and symbols);
:class:`ReportData` holds what :func:`verification.report.compute.compute` produced;
:class:`Recorder` collects failures and wall times while it runs.
"""

from __future__ import annotations

import dataclasses
import traceback
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from fdmm.verification import cases

#: Velocity and pressure, in table order.
FIELDS: tuple[str, ...] = ("vx", "vy", "p")
#: Error norms, in table order (L1 = mean absolute error, L2 = RMS, Linf = maximum).
NORMS: tuple[str, ...] = ("L1", "L2", "Linf")
#: Grid location of each field on the staggered grid.
LOCATIONS: dict[str, str] = {"vx": "vx", "vy": "vy", "p": "centres"}

#: Built-in thermal models the report runs for a few steps, if the package ships one.
THERMAL_MODELS: tuple[str, ...] = ("convection-fk", "falling-block-thermal")
#: Built-in models of the falling-block time-step check (paper Section 4.1).
FALLING_BLOCK_MODELS: tuple[str, ...] = ("falling-block", "falling-block-1e27")

YEAR = 365.25 * 24 * 3600.0



# --------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class ReportConfig:
    """What the report runs.

    Attributes
    ----------
    label : str
        ``"quick"`` or ``"full"`` (shown in the report).
    resolutions : tuple of int
        FD basic nodes per side (the same in x and y).
    interpolators : tuple of str or None
        Marker schemes, ``NAME`` or ``NAME:key=value[,key=value]`` (interpolator
        parameters); ``None``: every registered scheme (``interpolators.available()``).
    samplings : tuple of str
        Grid-defined references (:func:`verification.fd.grid_materials`).
    markers_per_cell, layout, averaging, seed
        Marker set-up of the marker-carried runs (the same markers for every scheme at a
        given resolution).
    fe_backends : tuple of str
        Finite-element backends; one that is not available here is skipped with a note.
    fe_resolutions : tuple of int or None
        FE cells per side; default ``(nx - 1) // 2`` for each FD resolution (the same
        number of velocity nodes; SolCx's conforming mesh needs an even ``n``, so odd ones
        are raised by one).
    map_schemes : tuple of str
        Marker schemes drawn as FD error maps and profiles besides the grid-defined
        (harmonic) solution (those not in ``interpolators`` are skipped).
    map_points : int
        FE maps: the FE solution is sampled at the centres of a ``map_points`` squared lattice.
    profile_points : int
        Points along each profile line for the FE and analytic curves.
    cases : tuple of str or None
        Variant keys (:func:`case_variants`) to run; ``None``: all.
    falling_block_sizes, falling_block_schemes, falling_block_per_cell, falling_block_averaging
        The falling-block first-step check.
    thermal_steps : int
        Steps of the thermal model (0: skip).
    thermal_max_nodes : int or None
        Cap on the thermal model's nodes per side (``None``: the model file's resolution).
    """

    label: str = "full"
    resolutions: tuple[int, ...] = (51, 101, 201)
    interpolators: tuple[str, ...] | None = None
    samplings: tuple[str, ...] = ("harmonic", "point")
    markers_per_cell: int = 25
    layout: str = "random"
    averaging: str = "harmonic"
    seed: int = 0
    fe_backends: tuple[str, ...] = ("skfem", "fenicsx")
    fe_resolutions: tuple[int, ...] | None = None
    map_schemes: tuple[str, ...] = ("mic", "sph-cubic")
    map_points: int = 120
    profile_points: int = 401
    cases: tuple[str, ...] | None = None
    falling_block_sizes: tuple[int, ...] = (51, 101, 201)
    falling_block_schemes: tuple[str, ...] = ("mic", "sph-cubic")
    falling_block_per_cell: int = 16
    falling_block_averaging: str = "arithmetic"
    thermal_steps: int = 10
    thermal_max_nodes: int | None = None

    @classmethod
    def quick(cls, **overrides) -> "ReportConfig":
        """The ``--quick`` matrix (CI): 21/41/81 nodes, mic, sph-cubic and mls, 9 markers per cell,
        every case, FE at 10/20/40 cells, the falling block at 51 nodes, 3 thermal steps at <= 41 nodes."""
        base = dict(label="quick", resolutions=(21, 41, 81), interpolators=("mic", "sph-cubic", "mls"),
                    markers_per_cell=9, map_points=80, profile_points=201, falling_block_sizes=(51,),
                    thermal_steps=3, thermal_max_nodes=41)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def full(cls, **overrides) -> "ReportConfig":
        """The full matrix: 51/101/201 nodes (about 1 million markers at 201), every scheme."""
        return cls(**overrides)

    def to_dict(self) -> dict:
        """The configuration as a JSON-able dict."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


@dataclass(frozen=True)
class CaseVariant:
    """One reported parameter set of a registry case.

    Attributes
    ----------
    key : str
        File-name-safe identifier, e.g. ``"solvi-R0.2"``.
    case : str
        Registry name (:func:`verification.cases.available`).
    label : str
        Display name, e.g. ``"SolVI R = 0.2"``.
    params : dict
        The parameters that differ from the case's defaults.
    """

    key: str
    case: str
    label: str
    params: dict


def case_variants(names: Iterable[str] | None = None) -> list[CaseVariant]:
    """Every reported case variant, in registry order (each case's :attr:`~verification.cases.Case.variants`).

    Parameters
    ----------
    names : iterable of str, optional
        Keep only these variant keys (or registry names: all their variants).

    Returns
    -------
    list of CaseVariant
    """
    out = []
    for name in cases.available():
        case = cases.get(name)
        sym = case.param_symbols
        for params in case.variants:
            if params:
                tag = "-".join(f"{sym.get(k, k)}{v:g}" if isinstance(v, float) else f"{k}{v}"
                               for k, v in params.items())
                text = ", ".join(f"{sym.get(k, k)} = {v:g}" if isinstance(v, (int, float))
                                 else f"{k} = {v}" for k, v in params.items())
                out.append(CaseVariant(f"{name}-{tag}", name, f"{case.title} {text}", dict(params)))
            else:
                out.append(CaseVariant(name, name, case.title, {}))
    if names is not None:
        wanted = set(names)
        known = {v.key for v in out} | {v.case for v in out}
        unknown = wanted - known
        if unknown:
            raise ValueError(f"unknown report case(s) {sorted(unknown)}; allowed: {', '.join(sorted(known))}")
        out = [v for v in out if v.key in wanted or v.case in wanted]
    return out


def parse_scheme(spec: str) -> tuple[str, dict]:
    """Split ``NAME`` or ``NAME:key=value[,key=value]`` into the name and its parameters.

    Parameters
    ----------
    spec : str
        A scheme specification, e.g. ``"mic:stencil=1-cell"``.

    Returns
    -------
    name : str
    params : dict
        Values converted to int or float where they parse as such.

    Raises
    ------
    ValueError
        A parameter that is not ``key=value``.
    """
    name, _, rest = spec.partition(":")
    params: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"interpolator parameter {item!r} in {spec!r} is not key=value")
        for conv in (int, float):
            try:
                params[key.strip()] = conv(value)
                break
            except ValueError:
                continue
        else:
            params[key.strip()] = value.strip()
    return name.strip(), params


def scheme_label(kind: str, scheme: str) -> str:
    """Row label of a FD run.

    Parameters
    ----------
    kind : {"grid", "markers"}
    scheme : str
        Sampling (grid) or scheme specification (markers).

    Returns
    -------
    str
        ``"grid-defined (harmonic)"``, ``"grid-defined (point)"``, ... or the scheme spec.
    """
    return f"grid-defined ({scheme})" if kind == "grid" else scheme


# --------------------------------------------------------------------------- results
@dataclass
class ReportData:
    """Everything :func:`compute` produced.

    Attributes
    ----------
    numbers : dict
        JSON-able: ``config``, ``meta``, ``cases`` (per variant: ``fd``, ``fd_orders``, ``fe``,
        ``fe_orders``, ``fd_vs_fe``, ``profile_line``, ``notes``), ``falling_block``,
        ``thermal`` (``models``: one entry per thermal model run, ``skipped``, ``missing``),
        ``failures``, ``notes``, ``timings``.
    arrays : dict
        Fields for the figures (not stored): per variant key ``maps`` (list of FD / FE map
        records) and ``profile`` (curves); ``thermal`` (per model: initial and final temperature).
    """

    numbers: dict
    arrays: dict = field(default_factory=dict)

    @property
    def failures(self) -> list[dict]:
        """The recorded failures (``part``, ``what``, ``error``)."""
        return self.numbers["failures"]


class Recorder:
    """Collects failures and per-part wall times while the report runs."""

    def __init__(self, progress: Callable[[str], None] | None):
        self.failures: list[dict] = []
        self.timings: dict[str, float] = {}
        self.progress = progress or (lambda msg: None)

    def fail(self, part: str, what: str, exc: BaseException) -> None:
        """Record a failed computation and report it through ``progress``.

        Parameters
        ----------
        part : str
            Which part of the report (``fd``, ``fe``, ...).
        what : str
            The computation.
        exc : BaseException
            What it raised.
        """
        text = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        self.failures.append({"part": part, "what": what, "error": text, "traceback": "".join(tb[-3:])})
        self.progress(f"  FAILED {part} {what}: {text}")


def check_errors(errors: dict, what: str) -> dict:
    """``errors`` as plain floats.

    Parameters
    ----------
    errors : dict
        ``{field: {norm: value}}``.
    what : str
        The computation (for the message).

    Returns
    -------
    dict

    Raises
    ------
    FloatingPointError
        If any norm is not finite.
    """
    out = {f: {n: float(errors[f][n]) for n in NORMS} for f in FIELDS}
    bad = [f"{f} {n} = {out[f][n]}" for f in FIELDS for n in NORMS if not np.isfinite(out[f][n])]
    if bad:
        raise FloatingPointError(f"{what}: non-finite error norm(s): {', '.join(bad)}")
    return out


def fitted_orders(hs: list[float], errors: list[dict]) -> dict:
    """Observed orders: the least-squares slope of ``log(error)`` against ``log(h)`` per field and norm.

    Parameters
    ----------
    hs : list of float
        Mesh spacings.
    errors : list of dict
        ``{field: {norm: error}}`` for each spacing.

    Returns
    -------
    dict
        ``{field: {norm: order}}``.

    Raises
    ------
    FloatingPointError
        Fewer than two spacings, or an error that is zero or not finite (no slope).
    """
    if len(hs) < 2:
        raise FloatingPointError("an observed order needs at least two resolutions")
    lh = np.log(np.asarray(hs, dtype=float))
    out = {}
    for f in FIELDS:
        out[f] = {}
        for n in NORMS:
            e = np.array([err[f][n] for err in errors], dtype=float)
            if not np.all(np.isfinite(e)) or np.any(e <= 0):
                raise FloatingPointError(f"{f} {n}: errors {e.tolist()} have no log-log slope")
            out[f][n] = float(np.polyfit(lh, np.log(e), 1)[0])
    return out


