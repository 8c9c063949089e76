"""Subgrid temperature diffusion on the markers (Gerya & Yuen 2003; Gerya 2010, ch. 10).

The energy equation is solved on the grid; the markers carry the temperature.
Interpolating only the grid change ``dT`` back to the markers keeps every
marker's own deviation from the grid field for ever: markers of different
temperature that end up in the same cell never equilibrate, and the marker
field grows a noise the grid cannot see. Subgrid diffusion relaxes each marker
towards the grid temperature on the diffusion time scale of one cell.

The algorithm (one time step ``dt``; ``T_grid`` is the grid temperature
interpolated from the markers at the start of the step, ``dT_grid`` the change
the energy solver computed from it):

1. per marker, the temperature of the grid at the marker, ``T_grid,m``
   (``to_markers(T_grid)``), and the local diffusion time of a cell

   ``tdiff_m = rho_m Cp_m / (k_m (2/dx^2 + 2/dy^2))``;

2. the subgrid change of each marker

   ``dT_sub,m = (T_grid,m - T_m) (1 - exp(-d dt / tdiff_m))``,

   ``d`` the dimensionless coefficient (``[markers] subgrid_diffusion``;
   Gerya uses ``d = 1``, ``d = 0`` switches the correction off);
3. the subgrid change on the grid, weighted by heat capacity so that it is the
   grid's share of the markers' heat exchange,

   ``dT_sub,grid = to_grid(rhoCp_m dT_sub,m) / to_grid(rhoCp_m)``;

4. the remaining change ``dT_rem = dT_grid - dT_sub,grid``: the part of the
   solved change that the subgrid relaxation did not already account for;
5. the marker update ``T_m += dT_sub,m + to_markers(dT_rem)``.

By construction ``dT_sub,grid + dT_rem == dT_grid`` exactly: the change the
markers are given adds up to the solved one (what the grid sees back of
``to_markers(dT_rem)``: below), and subgrid diffusion only redistributes heat
among the markers of a cell. With ``d = 0`` (or markers that already carry the
grid field) ``dT_sub = 0`` and the update is the plain ``to_markers(dT_grid)``.

The walls. The temperature lives at the cell centres, half a cell from the
walls; Gerya's nodal grid has nodes on the walls, which carry the boundary
temperature. So that a marker in the half cell next to a fixed-temperature wall
relaxes towards a value between the wall's and the first centre's (and not
towards the first centre's alone, which heats a cold boundary layer and cools a
hot one), ``T_grid,m`` is, when the walls are given, the bilinear interpolation
of the centre values extended by the wall values (:func:`temperature_at_markers`):
the prescribed temperature on a fixed wall, the adjacent centre's value on an
insulating (or flux) wall, i.e. zero normal gradient. (On Blankenbach case 1a
at 41 x 41 nodes the difference to relaxing towards the interpolator's value,
which holds the first centre's value up to the wall, is small: +0.2 % on the
mean Nu, about the uncertainty of a 100-step mean; docs/thermal.md.)

The grid's view of the markers' change. The markers take ``to_markers(dT_rem)`` and the
grid sees ``to_grid`` of what they took: the round trip ``R = to_grid o to_markers`` is a
smoothing, so the grid sees ``R dT_rem``, not ``dT_rem``. Where the solved change is
sharp (the conduction in a thermal boundary layer) the grid loses part of it every step
and the markers' boundary layer departs from the grid solve's, the wall flux with it (on
Blankenbach 1a at 65 nodes Nu +0.3 % too large, on 1c -0.8 % too small; on 2a, where the two
boundary layers differ, the loss is also a net heat source of 2 % of Nu). ``[markers] increment_correction = n`` sweeps of
defect correction (:func:`increment_to_markers`) give the markers a change whose
grid view is the solved one: ``delta <- delta + (dT_rem - R delta)``, starting from
``delta = dT_rem``; after ``k`` sweeps the defect is ``(1 - R)^(k+1) dT_rem``, each sweep
multiplying its smooth part (where ``1 - R`` is small) by ``1 - R`` once more (two passes over
the markers a sweep). A sweep whose defect grows 1.5 times (a round trip with
eigenvalues outside ``(0, 2)``) is not taken. docs/thermal.md has the measurements.

Nothing here touches the model: :func:`subgrid_update` takes arrays and an
interpolator and returns the per-marker change; :mod:`fdmm.stepping` applies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fdmm.grid import Grid
from fdmm.markers import Markers

#: Grid location of the temperature (the energy solver's unknowns).
LOCATION = "centres"
#: A correction sweep whose largest defect grows by more than this factor is not taken: the round
#: trip amplifies. (Modes the round trip nearly removes stagnate, and the largest defect may then
#: grow a little in a sweep that still shrinks the smooth part: a sweep is not refused for that, so
#: that nearby runs take the same sweeps.)
DIVERGING = 1.5


class SubgridError(ValueError):
    """Invalid input for subgrid diffusion (negative coefficient, bad array shapes or values)."""


@dataclass
class SubgridResult:
    """The pieces of one subgrid-diffusion update.

    Attributes
    ----------
    dT_markers : ndarray, shape ``(len(markers),)``
        Total temperature change of each marker (``dT_sub,m + to_markers(dT_rem)``).
    dT_subgrid_markers : ndarray, shape ``(len(markers),)``
        The subgrid part ``dT_sub,m``.
    dT_subgrid_grid : ndarray, shape ``grid.shape("centres")``
        ``dT_sub`` on the grid (heat-capacity weighted).
    dT_remaining : ndarray, shape ``grid.shape("centres")``
        ``dT_grid - dT_subgrid_grid``.
    defect : float
        The largest part of ``dT_remaining`` the grid does not see in the markers' change
        (:func:`increment_to_markers`; NaN without correction sweeps).
    """

    dT_markers: np.ndarray
    dT_subgrid_markers: np.ndarray
    dT_subgrid_grid: np.ndarray
    dT_remaining: np.ndarray
    defect: float = math.nan


def diffusion_time(rhocp: np.ndarray, k: np.ndarray, grid: Grid) -> np.ndarray:
    """Local diffusion time of one cell, ``rhoCp / (k (2/dx^2 + 2/dy^2))``.

    Parameters
    ----------
    rhocp : array_like
        Volumetric heat capacity ``rho Cp`` (> 0), per marker (or any shape).
    k : array_like
        Thermal conductivity (> 0), broadcast with ``rhocp``.
    grid : Grid

    Returns
    -------
    ndarray
    """
    rhocp = np.asarray(rhocp, dtype=float)
    k = np.asarray(k, dtype=float)
    return rhocp / (k * (2.0 / grid.dx ** 2 + 2.0 / grid.dy ** 2))


def temperature_at_markers(T_grid: np.ndarray, grid: Grid, x: np.ndarray, y: np.ndarray,
                           walls: dict | None = None) -> np.ndarray:
    """Bilinear interpolation of a centre field at points, the wall values included.

    The centre values are extended by one row / column on each wall, at the wall
    itself: ``walls[side]`` (an array along the side, at the face midpoints:
    length ``ny - 1`` for left/right, ``nx - 1`` for bottom/top) where given, else
    the adjacent centre's value (zero normal gradient). A corner takes the mean of
    its neighbours on the walls with a prescribed value (of both when neither has
    one). Points outside the box are clamped onto it.

    Parameters
    ----------
    T_grid : ndarray, shape ``grid.shape("centres")``
    grid : Grid
    x, y : ndarray
        Point (marker) coordinates.
    walls : dict, optional
        ``{"left"|"right"|"bottom"|"top": values}`` for the sides with a prescribed
        temperature.

    Returns
    -------
    ndarray, shape of ``x``
    """
    g = grid
    T_grid = np.asarray(T_grid, dtype=float)
    walls = dict(walls or {})
    unknown = set(walls) - {"left", "right", "bottom", "top"}
    if unknown:
        raise SubgridError(f"unknown wall(s) {sorted(unknown)}; sides are left, right, bottom, top")
    my, mx = T_grid.shape
    Te = np.empty((my + 2, mx + 2))
    Te[1:-1, 1:-1] = T_grid
    for side, sl, inner, n in (("left", (slice(1, -1), 0), T_grid[:, 0], my),
                               ("right", (slice(1, -1), -1), T_grid[:, -1], my),
                               ("bottom", (0, slice(1, -1)), T_grid[0, :], mx),
                               ("top", (-1, slice(1, -1)), T_grid[-1, :], mx)):
        v = walls.get(side)
        if v is None:
            Te[sl] = inner
        else:
            v = np.broadcast_to(np.asarray(v, dtype=float), (n,))
            Te[sl] = v
    for corner, (on_h, on_v), (h_wall, v_wall) in (((0, 0), ((0, 1), (1, 0)), ("bottom", "left")),
                                                   ((0, -1), ((0, -2), (1, -1)), ("bottom", "right")),
                                                   ((-1, 0), ((-1, 1), (-2, 0)), ("top", "left")),
                                                   ((-1, -1), ((-1, -2), (-2, -1)), ("top", "right"))):
        # A corner takes the mean of its neighbours on the walls with a prescribed value (an
        # insulating wall has no say), or of both neighbours when neither wall has one.
        given = [Te[p] for p, w in ((on_h, h_wall), (on_v, v_wall)) if w in walls]
        Te[corner] = np.mean(given) if given else 0.5 * (Te[on_h] + Te[on_v])
    xe = np.concatenate(([g.x0], g.xc, [g.x1]))
    ye = np.concatenate(([g.y0], g.yc, [g.y1]))
    x = np.clip(np.asarray(x, dtype=float), g.x0, g.x1)
    y = np.clip(np.asarray(y, dtype=float), g.y0, g.y1)
    i = np.clip(np.searchsorted(xe, x, side="right") - 1, 0, mx)
    j = np.clip(np.searchsorted(ye, y, side="right") - 1, 0, my)
    tx = (x - xe[i]) / (xe[i + 1] - xe[i])
    ty = (y - ye[j]) / (ye[j + 1] - ye[j])
    return ((1 - tx) * (1 - ty) * Te[j, i] + tx * (1 - ty) * Te[j, i + 1]
            + (1 - tx) * ty * Te[j + 1, i] + tx * ty * Te[j + 1, i + 1])


def wall_temperatures(bcs, grid: Grid) -> dict[str, np.ndarray]:
    """The prescribed temperature of each ``fixed`` side, at its face midpoints.

    Parameters
    ----------
    bcs : fdmm.boundary.TemperatureBCs
    grid : Grid

    Returns
    -------
    dict
        ``side -> values`` for the fixed sides only (the input of :func:`temperature_at_markers`).
    """
    g = grid
    where = {"left": (np.full(g.ny - 1, g.x0), g.yc), "right": (np.full(g.ny - 1, g.x1), g.yc),
             "bottom": (g.xc, np.full(g.nx - 1, g.y0)), "top": (g.xc, np.full(g.nx - 1, g.y1))}
    out = {}
    for side, (x, y) in where.items():
        bc = getattr(bcs, side)
        if bc.kind == "fixed":
            out[side] = bc.evaluate(x, y, side)
    return out


def relaxation(T_markers: np.ndarray, T_grid_at_markers: np.ndarray, dt: float, tdiff: np.ndarray,
               d: float) -> np.ndarray:
    """The subgrid change ``(T_grid,m - T_m) (1 - exp(-d dt / tdiff_m))`` of each marker.

    Parameters
    ----------
    T_markers, T_grid_at_markers : ndarray
        The markers' temperature and the grid temperature interpolated to them.
    dt : float
        Time step (>= 0).
    tdiff : ndarray
        Diffusion time of a cell at each marker (:func:`diffusion_time`).
    d : float
        Subgrid diffusion coefficient (>= 0).

    Returns
    -------
    ndarray
    """
    return (T_grid_at_markers - T_markers) * -np.expm1(-d * dt / tdiff)


def increment_to_markers(change: np.ndarray, markers: Markers, grid: Grid, interpolator,
                         sweeps: int = 0) -> tuple[np.ndarray, float]:
    """The markers' share of a grid change, corrected so that the grid sees the change again.

    With ``sweeps = 0`` it is ``interpolator.to_markers(change)``, whose grid view
    ``to_grid(to_markers(change))`` is a smoothed ``change``. Each sweep adds the
    interpolated defect, ``delta <- delta + to_markers(change - to_grid(delta))``, so the grid
    view approaches ``change`` (each sweep multiplies the defect by ``1 - R``, ``R`` the round
    trip: small on the smooth part). A
    sweep that grows the largest defect more than :data:`DIVERGING` times is not taken, and
    the iteration stops.

    Parameters
    ----------
    change : ndarray, shape ``grid.shape("centres")``
        The grid change to carry to the markers.
    markers : Markers
    grid : Grid
    interpolator : interpolators.base.Interpolator
    sweeps : int
        Defect-correction sweeps (>= 0); each is two passes over the markers, and the
        first needs one more (the plain transfer's defect).

    Returns
    -------
    values : ndarray, shape ``(len(markers),)``
        The change of each marker.
    defect : float
        The largest ``|change - to_grid(values)|`` (NaN with ``sweeps = 0``, where it is not computed).
    """
    if isinstance(sweeps, bool) or int(sweeps) != sweeps or sweeps < 0:
        raise SubgridError(f"increment correction sweeps must be an integer >= 0, got {sweeps!r}")
    change = np.asarray(change, dtype=float)
    values = interpolator.to_markers(change, grid, LOCATION, markers)
    if sweeps == 0:
        return values, math.nan
    defect = change - interpolator.to_grid(markers, values, grid, LOCATION)
    size = float(np.abs(defect).max())
    for _ in range(int(sweeps)):
        trial = values + interpolator.to_markers(defect, grid, LOCATION, markers)
        trial_defect = change - interpolator.to_grid(markers, trial, grid, LOCATION)
        trial_size = float(np.abs(trial_defect).max())
        if not trial_size <= DIVERGING * size:  # the round trip amplifies this defect: keep what we have
            break
        values, defect, size = trial, trial_defect, trial_size
    return values, size


def subgrid_update(markers: Markers, T_markers: np.ndarray, T_grid: np.ndarray, dT_grid: np.ndarray, dt: float,
                   rhocp: np.ndarray, k: np.ndarray, grid: Grid, interpolator, d: float,
                   rhocp_grid: np.ndarray | None = None, walls: dict | None = None, sweeps: int = 0) -> SubgridResult:
    """The markers' temperature change over one step, with subgrid diffusion.

    Parameters
    ----------
    markers : Markers
        The markers (positions of the start of the step, before advection).
    T_markers : ndarray, shape ``(len(markers),)``
        Their temperature at the start of the step.
    T_grid : ndarray, shape ``grid.shape("centres")``
        Grid temperature interpolated from the markers at the start of the step
        (the energy solver's ``T_old``).
    dT_grid : ndarray, shape ``grid.shape("centres")``
        The change the energy solver computed.
    dt : float
        The step.
    rhocp, k : ndarray, shape ``(len(markers),)``
        Volumetric heat capacity and conductivity of each marker.
    grid : Grid
    interpolator : interpolators.base.Interpolator
        The model's marker <-> grid scheme.
    d : float
        Subgrid diffusion coefficient; 0 gives the plain ``to_markers(dT_grid)``.
    rhocp_grid : ndarray, shape ``grid.shape("centres")``, optional
        ``interpolator.to_grid(markers, rhocp, grid, "centres")`` when the caller has it
        already (the time step does: it is the energy solver's ``rhoCp``); saves one pass.
    walls : dict, optional
        Wall temperatures (:func:`wall_temperatures`). When given (even empty), the
        grid temperature at the markers is :func:`temperature_at_markers`, which
        honours the walls; when ``None``, ``interpolator.to_markers(T_grid)``.
    sweeps : int
        Defect-correction sweeps of the remaining change (:func:`increment_to_markers`).

    Returns
    -------
    SubgridResult

    Raises
    ------
    SubgridError
        Negative or non-finite ``d`` or ``dt``, or arrays of the wrong shape, or
        non-positive ``rhocp`` / ``k``.
    """
    n = len(markers)
    d = float(d)
    dt = float(dt)
    if not (np.isfinite(d) and d >= 0):
        raise SubgridError(f"subgrid diffusion coefficient must be a finite number >= 0, got {d!r}")
    if not (np.isfinite(dt) and dt >= 0):
        raise SubgridError(f"dt must be a finite number >= 0, got {dt!r}")
    shape = grid.shape(LOCATION)
    for name, a, want in (("T_markers", T_markers, (n,)), ("rhocp", rhocp, (n,)), ("k", k, (n,)),
                          ("T_grid", T_grid, shape), ("dT_grid", dT_grid, shape)):
        if np.shape(a) != want:
            raise SubgridError(f"{name} has shape {np.shape(a)}, expected {want}")
    if d == 0.0 or dt == 0.0:
        zeros_m, zeros_g = np.zeros(n), np.zeros(shape)
        values, defect = increment_to_markers(dT_grid, markers, grid, interpolator, sweeps)
        return SubgridResult(values, zeros_m, zeros_g, np.array(dT_grid, dtype=float, copy=True), defect)
    rhocp = np.asarray(rhocp, dtype=float)
    k = np.asarray(k, dtype=float)
    if not (np.all(rhocp > 0) and np.all(k > 0)):
        raise SubgridError("rhocp and k must be positive on every marker")
    tdiff = diffusion_time(rhocp, k, grid)
    if walls is None:
        T_at_markers = interpolator.to_markers(T_grid, grid, LOCATION, markers)
    else:
        T_at_markers = temperature_at_markers(T_grid, grid, markers.x, markers.y, walls)
    dT_sub = relaxation(np.asarray(T_markers, dtype=float), T_at_markers, dt, tdiff, d)
    if rhocp_grid is None:
        rhocp_grid = interpolator.to_grid(markers, rhocp, grid, LOCATION)
    elif np.shape(rhocp_grid) != shape:
        raise SubgridError(f"rhocp_grid has shape {np.shape(rhocp_grid)}, expected {shape}")
    dT_sub_grid = interpolator.to_grid(markers, rhocp * dT_sub, grid, LOCATION) / rhocp_grid
    dT_rem = np.asarray(dT_grid, dtype=float) - dT_sub_grid
    values, defect = increment_to_markers(dT_rem, markers, grid, interpolator, sweeps)
    return SubgridResult(dT_sub + values, dT_sub, dT_sub_grid, dT_rem, defect)


def markers_temperature_step(model, fields, props: dict, res, dt: float) -> dict[str, float]:
    """The energy step's change carried to a model's markers (paper step 8), in place.

    Without subgrid diffusion (``markers.subgrid_diffusion = 0``) the grid change ``dT`` is
    interpolated to the markers; with it, :func:`subgrid_update` splits it into the markers'
    own relaxation and the remaining change. ``markers.increment_correction`` sweeps correct the
    interpolated change so that the grid sees the solved one (:func:`increment_to_markers`).
    Returns the diagnostics columns: the subgrid part's largest change (``subgrid_max_change``,
    with subgrid diffusion) and the largest change the grid does not see (``increment_defect``,
    with correction sweeps).
    """
    m, grid = model.markers, model.grid
    d, sweeps = model.config.markers.subgrid_diffusion, model.config.markers.increment_correction
    if d <= 0:
        values, defect = increment_to_markers(res.dT, m, grid, model.interpolator, sweeps)
        m.fields["T"][:] += values
        return {} if sweeps == 0 else {"increment_defect": defect}
    sub = subgrid_update(m, m.fields["T"], fields.T, res.dT, dt, model.materials.rho_cp(m.fields["phase"], props),
                         props["conductivity"], grid, model.interpolator, d, rhocp_grid=fields.rhocp,
                         walls=wall_temperatures(model.energy.bcs, grid), sweeps=sweeps)
    m.fields["T"][:] += sub.dT_markers
    row = {"subgrid_max_change": float(np.abs(sub.dT_subgrid_markers).max())}
    return row if sweeps == 0 else {**row, "increment_defect": sub.defect}


__all__ = ["LOCATION", "SubgridError", "SubgridResult", "diffusion_time", "increment_to_markers", "relaxation",
           "subgrid_update",
           "markers_temperature_step",
           "temperature_at_markers", "wall_temperatures"]
