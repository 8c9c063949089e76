"""Snapshots of a model run (matplotlib, no display needed). Numerics never import this module.

A run draws every snapshot on one figure: :class:`SnapshotPlotter` lays it out at the first frame
and afterwards only replaces the data of its artists (images, arrows, markers, colour limits,
title), so a frame costs one draw and one PNG encoding. Measured at 65 x 65 nodes with 16,641
markers: 0.6-1.1 s a frame for a fresh figure with ``tight_layout`` (most of it laying out the
ticks twice), against the figures in docs/performance.md for a reused one. The plotter uses
matplotlib's object interface only (no ``pyplot`` state), so a background writer thread may own it.

The verification figures live in :mod:`fdmm.verification.plots`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from fdmm.io import atomic_file


@dataclass
class Panel:
    """One image of a snapshot: a field on a uniform lattice of points."""

    key: str
    title: str
    unit: str
    values: np.ndarray
    cmap: str
    extent: tuple[float, float, float, float]
    """Edges of the outermost cells around the points (for ``imshow``)."""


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


def _limits(image, values: np.ndarray) -> None:
    """Colour limits: the finite range of ``values``, widened by 1 % of the value where it is one value."""
    finite = values[np.isfinite(values)]
    if finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        if not hi > lo:
            pad = 0.01 * max(abs(lo), 1e-300)
            lo, hi = lo - pad, hi + pad
        image.set_clim(lo, hi)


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


class SnapshotPlotter:
    """Draws frames on one figure, laid out at the first frame and reused (see the module docstring)."""

    def __init__(self):
        self._fig: Figure | None = None
        self._layout: tuple | None = None  # what the figure was laid out for: the panels and overlays
        self._artists: dict = {}

    def plot(self, path: str | os.PathLike, frame: SnapshotFrame) -> None:
        """Write ``frame`` as a PNG at ``path`` (atomically)."""
        layout = (tuple((p.key, p.values.shape, p.extent) for p in frame.panels), frame.markers is not None,
                  frame.surface is not None, frame.arrows[2].shape)
        if layout != self._layout:
            self._build(frame)
            self._layout = layout
        else:
            self._update(frame)
        canvas = self._canvas
        canvas.restore_region(self._background)
        for artist in self._dynamic():
            self._fig.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        with atomic_file(path) as fh:
            Image.fromarray(rgba[..., :3]).save(fh, format="png", compress_level=6)

    def _dynamic(self) -> list:
        """The artists that change from frame to frame, drawn over the saved static background."""
        art = self._artists
        out = [*art["images"].values(), *(bar.ax for bar in art["bars"].values()), art["quiver"], art["title"]]
        out += [art["dots"]] if "dots" in art else []
        out += art.get("surface", [])
        out += [art["contour"]] if art["contour"] is not None else []
        return out

    def _build(self, frame: SnapshotFrame) -> None:
        n = len(frame.panels)
        fig = Figure(figsize=(4.6 * n, 4.4))
        axes = fig.subplots(1, n)
        art: dict = {"axes": {}, "images": {}, "bars": {}, "contour": None}
        for ax, panel in zip(np.atleast_1d(axes), frame.panels):
            im = ax.imshow(panel.values, origin="lower", extent=panel.extent, cmap=panel.cmap,
                           interpolation="nearest", aspect="equal")
            _limits(im, panel.values)
            bar = fig.colorbar(im, ax=ax, shrink=0.8)
            bar.set_label(f"{panel.title} ({panel.unit})" if panel.unit else panel.title, fontsize=8)
            art["axes"][panel.key], art["images"][panel.key], art["bars"][panel.key] = ax, im, bar
            ax.set_xlabel(frame.xlabel)
            ax.set_ylabel(frame.ylabel)
            ax.set_title(panel.title, fontsize=9)
        x, y, u, v = frame.arrows
        # the longest arrow as long as the spacing of about 20 arrows across, in every frame
        art["quiver"] = art["axes"]["v"].quiver(x, y, u, v, color="w", width=0.004, scale=20.0, scale_units="width")
        if frame.markers is not None:
            mx, my, phase = frame.markers
            art["dots"] = art["axes"]["rho"].scatter(mx, my, s=0.3, c=phase, cmap="Greys", alpha=0.35, linewidths=0)
        if frame.surface is not None:
            art["surface"] = [art["axes"][p.key].plot(*frame.surface, color="w", linewidth=0.8)[0]
                              for p in frame.panels]
        art["title"] = fig.suptitle(frame.title, fontsize=10)
        self._fig, self._artists = fig, art
        self._draw_contour(frame)
        fig.tight_layout()  # once: the positions stay for the frames that follow
        # Everything else (axes, their ticks and labels) is drawn once and kept as the background
        # that each frame starts from: the ticks were two thirds of a full draw.
        self._canvas = FigureCanvasAgg(fig)
        for artist in self._dynamic():
            artist.set_animated(True)
        self._canvas.draw()
        self._background = self._canvas.copy_from_bbox(fig.bbox)

    def _update(self, frame: SnapshotFrame) -> None:
        art = self._artists
        for panel in frame.panels:
            im = art["images"][panel.key]
            im.set_data(panel.values)
            _limits(im, panel.values)
        art["quiver"].set_UVC(frame.arrows[2], frame.arrows[3])
        if frame.markers is not None:
            mx, my, phase = frame.markers
            art["dots"].set_offsets(np.column_stack([mx, my]))
            art["dots"].set_array(phase)
        if frame.surface is not None:
            for line in art["surface"]:
                line.set_data(*frame.surface)
        art["title"].set_text(frame.title)
        self._draw_contour(frame)

    def _draw_contour(self, frame: SnapshotFrame) -> None:
        art = self._artists
        if art["contour"] is not None:
            art["contour"].remove()
            art["contour"] = None
        if frame.contour is not None:
            values = next(p.values for p in frame.panels if p.key == "T")
            art["contour"] = art["axes"]["T"].contour(*frame.contour, values, levels=10, colors="k",
                                                      linewidths=0.5)
            art["contour"].set_animated(True)


def plot_snapshot(path: str | os.PathLike, model, nodes: dict, centres: dict, time: float,
                  max_markers: int = 20000) -> None:
    """One snapshot on a figure of its own (:func:`snapshot_frame`, :class:`SnapshotPlotter`)."""
    SnapshotPlotter().plot(path, snapshot_frame(model, nodes, centres, time, max_markers))

