"""What a run's snapshot shows, copied out of the model: :class:`SnapshotFrame` and :func:`snapshot_frame`.

The runner builds a frame in its own thread (numpy only, a few milliseconds) and hands it to the
background writer, which draws it with :class:`fdmm.plotting.SnapshotPlotter`; this module imports
no drawing library, so a run pays for Pillow and contourpy in the writer thread, not in its steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The output arrays (:func:`fdmm.runner.output_fields`) a frame draws.
SNAPSHOT_ARRAYS = frozenset({"rho", "log10_eta_s", "velocity", "T"})

@dataclass
class Panel:
    """One image of a snapshot: a field on a uniform lattice of points."""

    key: str
    title: str
    unit: str
    values: np.ndarray
    cmap: str
    extent: tuple[float, float, float, float]
    """Edges of the outermost cells around the points (``x0, x1, y0, y1``)."""


@dataclass
class SnapshotFrame:
    """Everything one snapshot shows, copied out of the model (so that another thread may draw it)."""

    title: str
    xlabel: str
    ylabel: str
    panels: list[Panel]
    arrows: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    """``x, y, u, v`` of the velocity arrows (drawn on the ``"v"`` panel), ``u, v`` divided by the largest speed."""
    markers: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    """``x, y, phase`` of the markers drawn on the density panel, or None."""
    surface: tuple[np.ndarray, np.ndarray] | None = None
    """``x, height`` of the free surface, or None."""
    contour: tuple[np.ndarray, np.ndarray] | None = None
    """``x, y`` of the temperature panel's points when isotherms are drawn, else None."""


def _extent(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    hx = 0.5 * (x[1] - x[0]) if x.size > 1 else 0.5
    hy = 0.5 * (y[1] - y[0]) if y.size > 1 else 0.5
    return float(x[0] - hx), float(x[-1] + hx), float(y[0] - hy), float(y[-1] + hy)


def snapshot_frame(model, nodes: dict, centres: dict, time: float, max_markers: int = 20000) -> SnapshotFrame:
    """The frame of one output step: density, log10 viscosity and velocity (plus temperature in thermal models).

    Parameters
    ----------
    model : fdmm.stepping.Model
    nodes, centres : dict
        Output fields (:func:`fdmm.runner.output_fields`).
    time : float
        Model time of the fields (s in SI models).
    max_markers : int
        Up to this many markers (a fixed, evenly spaced subset) are drawn as dots.
    """
    grid, units = model.grid, model.config.units
    si = units.si
    ls, lu = (units.length_scale, units.length) if si else (1.0, "")
    ts, tu = (units.time_scale, units.time) if si else (1.0, "")
    vs, vu = (units.velocity_scale, units.velocity) if si else (1.0, "")
    xv, yv, xc, yc = grid.xv / ls, grid.yv / ls, grid.xc / ls, grid.yc / ls
    vel = nodes["velocity"] / vs
    ev, ec = _extent(xv, yv), _extent(xc, yc)
    panels = [Panel("rho", "density", "kg/m^3" if si else "", np.array(nodes["rho"]), "cividis", ev),
              Panel("eta", "log10 viscosity", "log10 Pa s" if si else "", np.array(nodes["log10_eta_s"]), "viridis", ev),
              Panel("v", "velocity magnitude", vu, np.hypot(vel[..., 0], vel[..., 1]), "magma", ev)]
    contour = None
    if "T" in centres:
        panels.append(Panel("T", "temperature", "K" if si else "", np.array(centres["T"]), "inferno", ec))
        if len(np.unique(np.round(centres["T"], 6))) > 1:
            contour = (xc, yc)
    s = max(1, grid.nx // 20)
    u, v = vel[::s, ::s, 0], vel[::s, ::s, 1]
    top = float(np.nanmax(np.hypot(u, v))) if u.size else 0.0
    scale = 1.0 / top if np.isfinite(top) and top > 0 else 1.0  # the arrows show directions, the panel speeds
    arrows = (xv[::s], yv[::s], u * scale, v * scale)
    m = model.markers
    markers = None
    if max_markers > 0 and len(m):
        step = max(1, len(m) // max(int(max_markers), 1))
        markers = (m.x[::step] / ls, m.y[::step] / ls, np.array(m.fields["phase"][::step]))
    surface = None
    if model.free_surface is not None:
        sf = model.free_surface.surface
        surface = (np.array(sf.x) / ls, np.array(sf.height) / ls)
    title = (f"{model.config.model.name}: t = {time / ts:.4g} {tu}, {grid.nx} x {grid.ny} nodes, "
             f"{len(m)} markers, interpolator {model.interpolator.name}")
    return SnapshotFrame(title, f"x ({lu})" if lu else "x", f"y ({lu})" if lu else "y", panels, arrows,
                         markers, surface, contour)
