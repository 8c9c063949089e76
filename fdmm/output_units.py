"""The units of every output: ParaView grid and marker arrays, the ``diagnostics.csv`` and ``nonlinear.csv`` columns.

Outputs are written in one unit system, the model's computational one: SI models in SI
throughout (coordinates in m, time in s, velocity in m/s, pressure in Pa, ...; the
``[units]`` display units only scale plots and messages), nondimensional models
(``units.system = "nondimensional"``) in their own units, stated as ``nondimensional``.
Counts and ratios are ``1``; the wall-clock timings ``t_*`` of ``diagnostics.csv`` are
seconds in both systems. The tables here are the one definition: the runner writes them
into ``diagnostics.csv``'s first line (``# units: ...``) and into the ParaView files'
metadata, and docs/running.md lists them (``tests/test_output_units.py`` keeps it so).
"""

from __future__ import annotations

from typing import Iterable

#: What a nondimensional model says instead of an SI unit.
NONDIMENSIONAL = "nondimensional"
#: Units that stay as they are in nondimensional models (counts, ratios, names; wall-clock seconds are named apart).
_PURE = {"1", "name"}

#: SI unit of each grid array of the ParaView ``.vti`` files (:data:`fdmm.fields.WRITABLE`).
GRID_ARRAY_UNITS: dict[str, str] = {
    "phase": "1", "rho": "kg/m^3", "eta_s": "Pa s", "log10_eta_s": "log10(Pa s)", "eta_n": "Pa s",
    "velocity": "m/s", "p": "Pa", "p_dynamic": "Pa", "T": "K", "k": "W/(m K)", "e_II": "1/s", "tau_II": "Pa",
    "plastic_strain": "1", "yielding": "1",
}
#: SI unit of each marker array of the ParaView ``.vtp`` files.
MARKER_ARRAY_UNITS: dict[str, str] = {"id": "1", "phase": "1", "T": "K", "tau_xx": "Pa", "tau_xy": "Pa",
                                      "plastic_strain": "1", "yielding": "1"}
#: SI unit of each array of the free surface's ``surface_<step>.vtp`` / ``.csv`` files.
SURFACE_ARRAY_UNITS: dict[str, str] = {"x": "m", "height": "m", "topography": "m"}
#: SI unit of each ``diagnostics.csv`` column (:data:`fdmm.stepping.DIAGNOSTIC_COLUMNS`).
DIAGNOSTIC_UNITS: dict[str, str] = {
    "step": "1", "time": "s", "dt": "s", "vrms": "m/s", "vmax": "m/s", "markers": "1", "markers_added": "1",
    "markers_removed": "1", "stokes_residual": "1", "stokes_iterations": "1", "markers_added_support": "1",
    "support_fallback": "1",
    **{f"t_{phase}": "s (wall clock)" for phase in ("properties", "to_grid", "solve", "energy", "to_markers",
                                                     "advect", "population", "output")},
    "repeats": "1", "T_mean": "K", "T_max_change": "K", "heat_content": "J/m", "nu_top": "1", "nu_bottom": "1",
    "dt_courant": "s", "heating": "W/m",
    **{f"heat_flow_{side}": "W/m" for side in ("left", "right", "bottom", "top")},
    "heat_content_start": "J/m", "subgrid_max_change": "K", "increment_defect": "K", "steady_change": "1", "eta_cut_min": "1",
    "eta_cut_max": "1", "nonlinear_iterations": "1", "nonlinear_residual": "1", "nonlinear_unconverged": "1",
    "nonlinear_inner": "1", "topography_max": "m", "topography_min": "m", "topography_mean": "m",
    "surface_eroded": "1", "surface_deposited": "1",
}
#: SI unit of each ``nonlinear.csv`` column (one row per nonlinear iterate, :data:`fdmm.runner.NONLINEAR_COLUMNS`);
#: ``absolute`` is the residual of the assembled rows, each a force per unit volume.
NONLINEAR_UNITS: dict[str, str] = {
    "step": "1", "iterate": "1", "method": "name", "step_length": "1", "gmres": "1", "residual": "1", "absolute": "Pa/m",
}
#: Coordinates of the ParaView files and the time stamps of the ``.pvd`` collections.
COORDINATE_UNITS: dict[str, str] = {"coordinates": "m", "time": "s"}


def unit(si_unit: str, si: bool) -> str:
    """The unit an output is written in: ``si_unit`` for SI models, else ``nondimensional`` (counts stay ``1``).

    Parameters
    ----------
    si_unit : str
        The SI unit (a value of one of this module's tables).
    si : bool
        Whether the model is in SI units (``config.units.si``).

    Returns
    -------
    str
    """
    if si or si_unit in _PURE or si_unit.endswith("(wall clock)"):
        return si_unit
    return NONDIMENSIONAL


def units_of(names: Iterable[str], table: dict[str, str], si: bool) -> dict[str, str]:
    """The units of the outputs ``names`` that ``table`` knows, in the model's unit system."""
    return {n: unit(table[n], si) for n in names if n in table}


def units_line(columns: Iterable[str], si: bool, table: dict[str, str] | None = None) -> str:
    """The first line of ``diagnostics.csv``: ``# units: step [1], time [s], ...`` (no line end).

    Parameters
    ----------
    columns : iterable of str
        The CSV's columns, in order.
    si : bool
        Whether the model is in SI units.
    table : dict, optional
        The columns' SI units (default :data:`DIAGNOSTIC_UNITS`; ``nonlinear.csv``: :data:`NONLINEAR_UNITS`).
    """
    columns = list(columns)
    units = units_of(columns, DIAGNOSTIC_UNITS if table is None else table, si)
    return "# units: " + ", ".join(f"{c} [{units.get(c, '?')}]" for c in columns)


def metadata(names: Iterable[str], table: dict[str, str], si: bool) -> dict[str, str]:
    """The units metadata of a ParaView file: its unit system, coordinate and time units, and each array's unit.

    Returns
    -------
    dict of str to str
        ``unit_system`` (``SI`` or ``nondimensional``), ``units`` (``"name: unit; ..."`` for the
        coordinates, the time and every array).
    """
    every = {k: unit(v, si) for k, v in COORDINATE_UNITS.items()} | units_of(names, table, si)
    return {"unit_system": "SI" if si else NONDIMENSIONAL,
            "units": "; ".join(f"{k}: {v}" for k, v in every.items())}


def markdown_table() -> str:
    """The units of every output as the Markdown table of docs/running.md (which a test keeps equal to it)."""
    lines = ["| output | name | SI models | nondimensional models |", "|---|---|---|---|"]
    for where, table in (("`.vti`, `.vtp`, `.pvd`", COORDINATE_UNITS), ("`fields_<step>.vti`", GRID_ARRAY_UNITS),
                         ("`markers_<step>.vtp`", MARKER_ARRAY_UNITS), ("`diagnostics.csv`", DIAGNOSTIC_UNITS),
                         ("`nonlinear.csv`", NONLINEAR_UNITS)):
        for name, si_unit in table.items():
            lines.append(f"| {where} | `{name}` | {si_unit} | {unit(si_unit, False)} |")
    return "\n".join(lines) + "\n"
