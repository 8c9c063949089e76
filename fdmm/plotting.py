"""Snapshots of a model run, drawn straight into pixels (numpy and Pillow). Numerics never import this module.

A run's snapshots are small fixed pictures: colour-mapped fields with axes, colour bars, arrows,
isotherms and a title. Drawing them with matplotlib cost a run more than its steps: importing it
took 0.54 s, laying out the first figure 0.3 s, and each later frame 0.18 s on a reused figure
(51 x 51 nodes), all of it holding the GIL that the time loop needs. Here a frame is a colour
lookup, a nearest-neighbour resize, a few lines and strings on a background that is drawn once
per layout (axes, ticks, labels) and a PNG encoding; figures in docs/performance.md.

:class:`SnapshotPlotter` keeps that background between frames, so that a background writer
thread may own one plotter per run. The colour maps are matplotlib's perceptually uniform
``viridis``, ``cividis``, ``magma`` and ``inferno`` (CC0), stored as 256-entry tables in
``fdmm/data/colormaps.npz`` (:func:`colormaps_from_matplotlib` regenerates them; a test
compares). Isotherms come from contourpy (the contouring library matplotlib itself uses).
The verification figures live in :mod:`fdmm.verification.plots` and use matplotlib.
"""

from __future__ import annotations

import functools
import math
import os
import struct
import zlib
from dataclasses import dataclass
from importlib import resources

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from fdmm.io import atomic_file
from fdmm.snapshot_frame import Panel, SnapshotFrame, snapshot_frame

#: Colour maps of the snapshot panels, in ``fdmm/data/colormaps.npz``.
COLORMAPS = ("viridis", "cividis", "magma", "inferno")
LONG_SIDE = 340  # pixels of a panel's longer side
MARGIN = {"left": 62, "right": 96, "top": 26, "bottom": 44, "title": 30}
BAR_WIDTH, BAR_GAP = 14, 12
NAN_COLOUR = (128, 128, 128)


def colour_limits(values: np.ndarray) -> tuple[float, float]:
    """The finite range of ``values``, widened by 1 % of the value where it is one value ((0, 1) if none)."""
    finite = values[np.isfinite(values)]
    if not finite.size:
        return 0.0, 1.0
    lo, hi = float(finite.min()), float(finite.max())
    if not hi > lo:
        pad = 0.01 * max(abs(lo), 1e-300)
        lo, hi = lo - pad, hi + pad
    return lo, hi


def nice_ticks(lo: float, hi: float, most: int = 6) -> np.ndarray:
    """Round values (1, 2, 2.5 or 5 times a power of ten apart) inside ``[lo, hi]``, at most ``most + 1`` of them."""
    span = hi - lo
    if not (np.isfinite(span) and span > 0):
        return np.array([lo]) if np.isfinite(lo) else np.zeros(0)
    raw = span / max(most, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * power >= raw * (1 - 1e-9))
    first = math.ceil(lo / step - 1e-9) * step
    ticks = first + step * np.arange(int(math.floor((hi - first) / step + 1e-9)) + 1)
    return np.where(np.abs(ticks) < 1e-12 * step, 0.0, ticks)


def _label(value: float) -> str:
    return f"{value:.4g}"


@functools.cache
def _tables() -> dict[str, np.ndarray]:
    with resources.files("fdmm").joinpath("data/colormaps.npz").open("rb") as fh, np.load(fh) as data:
        return {name: data[name] for name in data.files}


def colormap(name: str) -> np.ndarray:
    """The 256 x 3 ``uint8`` table of colour map ``name`` (one of :data:`COLORMAPS`)."""
    tables = _tables()
    if name not in tables:
        raise ValueError(f"unknown colour map {name!r}; allowed: {', '.join(sorted(tables))}")
    return tables[name]


def colormaps_from_matplotlib() -> dict[str, np.ndarray]:
    """The tables of :data:`COLORMAPS` computed by matplotlib (to regenerate ``fdmm/data/colormaps.npz``)."""
    import matplotlib

    return {name: np.round(matplotlib.colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)
            for name in COLORMAPS}


@functools.cache
def _font(size: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size)


def coloured(values: np.ndarray, table: np.ndarray, limits: tuple[float, float]) -> np.ndarray:
    """RGB pixels of ``values`` (row 0 at the bottom, as the grid's y) through ``table``: row 0 at the top."""
    lo, hi = limits
    v = np.asarray(values, dtype=float)[::-1]
    finite = np.isfinite(v)
    idx = np.clip(((np.where(finite, v, lo) - lo) / (hi - lo) * 255.0 + 0.5).astype(np.int64), 0, 255)
    rgb = table[idx]
    rgb[~finite] = NAN_COLOUR
    return rgb


@dataclass
class _Box:
    """Where one panel's image sits in the picture (pixels) and the data extent it shows."""

    left: int
    top: int
    width: int
    height: int
    extent: tuple[float, float, float, float]

    def pixels(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Picture pixel coordinates (float) of the data points ``x, y``."""
        x0, x1, y0, y1 = self.extent
        px = self.left + (np.asarray(x, dtype=float) - x0) / (x1 - x0) * self.width
        py = self.top + (y1 - np.asarray(y, dtype=float)) / (y1 - y0) * self.height
        return px, py

    @property
    def bar(self) -> tuple[int, int, int, int]:
        """The colour bar's rectangle ``left, top, right, bottom``."""
        left = self.left + self.width + BAR_GAP
        return left, self.top, left + BAR_WIDTH, self.top + self.height


def _layout(frame: SnapshotFrame) -> tuple[tuple[int, int], list[_Box]]:
    """The picture size and one box per panel: in a row, or in a column for domains wider than 1.6:1."""
    x0, x1, y0, y1 = frame.panels[0].extent
    aspect = (x1 - x0) / (y1 - y0)
    column = aspect > 1.6
    long_side = 2 * LONG_SIDE if column else LONG_SIDE
    w, h = (long_side, max(round(long_side / aspect), 8)) if aspect >= 1 else (max(round(long_side * aspect), 8),
                                                                                  long_side)
    cell_w = MARGIN["left"] + w + MARGIN["right"]
    cell_h = MARGIN["top"] + h + MARGIN["bottom"]
    boxes = []
    for k, panel in enumerate(frame.panels):
        col, row = (0, k) if column else (k, 0)
        boxes.append(_Box(col * cell_w + MARGIN["left"], MARGIN["title"] + row * cell_h + MARGIN["top"], w, h,
                          panel.extent))
    n = len(frame.panels)
    size = (cell_w, MARGIN["title"] + n * cell_h) if column else (n * cell_w, MARGIN["title"] + cell_h)
    return size, boxes


def _background(size: tuple[int, int], boxes: list[_Box], frame: SnapshotFrame) -> Image.Image:
    """What every frame of this layout shares: panel titles, frames, ticks and their labels, axis labels."""
    img = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(img)
    tick, small = _font(11), _font(12)
    for box, panel in zip(boxes, frame.panels):
        x0, x1, y0, y1 = box.extent
        right, bottom = box.left + box.width, box.top + box.height
        draw.rectangle((box.left - 1, box.top - 1, right, bottom), outline="black")
        draw.text((box.left + box.width / 2, box.top - 6), panel.title, fill="black", font=small, anchor="md")
        for value in nice_ticks(x0, x1, 5):
            px = float(box.pixels(value, y0)[0])
            draw.line((px, bottom, px, bottom + 4), fill="black")
            draw.text((px, bottom + 6), _label(value), fill="black", font=tick, anchor="ma")
        for value in nice_ticks(y0, y1, 5):
            py = float(box.pixels(x0, value)[1])
            draw.line((box.left - 5, py, box.left - 1, py), fill="black")
            draw.text((box.left - 7, py), _label(value), fill="black", font=tick, anchor="rm")
        draw.text((box.left + box.width / 2, bottom + 24), frame.xlabel, fill="black", font=small, anchor="ma")
        _vertical_text(img, (box.left - MARGIN["left"] + 10, box.top + box.height // 2), frame.ylabel, small)
        bl, bt, br, bb = box.bar
        gradient = np.linspace(255, 0, bb - bt).round().astype(np.int64)
        img.paste(Image.fromarray(np.repeat(colormap(panel.cmap)[gradient][:, None], br - bl, axis=1)), (bl, bt))
        draw.rectangle((bl - 1, bt - 1, br, bb), outline="black")
        unit = f" ({panel.unit})" if panel.unit else ""
        _vertical_text(img, (br + MARGIN["right"] - BAR_GAP - BAR_WIDTH - 12, (bt + bb) // 2), f"{panel.title}{unit}",
                       tick)
    return img


def _vertical_text(img: Image.Image, centre: tuple[int, int], text: str, font) -> None:
    """``text`` read bottom to top, centred on ``centre`` (axis and colour-bar labels)."""
    left, top, right, bottom = font.getbbox(text)
    label = Image.new("L", (right - left + 2, bottom - top + 2), 0)
    ImageDraw.Draw(label).text((1 - left, 1 - top), text, fill=255, font=font)
    label = label.rotate(90, expand=True)
    img.paste((0, 0, 0), (centre[0] - label.width // 2, centre[1] - label.height // 2), label)


def _arrows(rgb: np.ndarray, box: _Box, arrows) -> None:
    """Velocity directions, white: the longest arrow one twentieth of the panel's width long.

    Each shaft and the two strokes of its head are sampled at every pixel of their length and set
    at once (numpy), instead of three line calls per arrow.
    """
    x, y, u, v = (np.asarray(a, dtype=float) for a in arrows)
    X, Y = np.meshgrid(x, y)
    px, py = (c.ravel() for c in box.pixels(X, Y))
    u, v = u.ravel(), v.ravel()
    length = box.width / 20.0
    speed = np.hypot(u, v)
    ok = np.isfinite(speed) & (speed * length >= 1.0)
    px, py, u, v, speed = px[ok], py[ok], u[ok], v[ok], speed[ok]
    dx, dy = u / speed, -v / speed  # unit direction in pixels (y down)
    ex, ey = px + u * length, py - v * length
    head = np.minimum(4.0, 0.4 * speed * length)
    strokes = [(px, py, ex, ey)] + [(ex, ey, ex - head * (dx - side * 0.5 * dy), ey - head * (dy + side * 0.5 * dx))
                                    for side in (1.0, -1.0)]
    t = np.linspace(0.0, 1.0, int(math.ceil(length)) + 2)[:, None]
    for a, b, c, d in strokes:
        sx, sy = (a + t * (c - a)).ravel(), (b + t * (d - b)).ravel()
        ix, iy = np.round(sx).astype(np.int64), np.round(sy).astype(np.int64)
        inside = (ix >= box.left) & (ix < box.left + box.width) & (iy >= box.top) & (iy < box.top + box.height)
        rgb[iy[inside], ix[inside]] = 255


def _dots(rgb: np.ndarray, box: _Box, markers) -> None:
    """The markers as single pixels on the density panel: grey by phase, 35 % opaque."""
    x, y, phase = markers
    px, py = box.pixels(x, y)
    ix = np.clip((px - box.left).astype(np.int64), 0, box.width - 1)
    iy = np.clip((py - box.top).astype(np.int64), 0, box.height - 1)
    phase = np.asarray(phase, dtype=float)
    lo, hi = colour_limits(phase)
    grey = 255.0 * (1.0 - np.clip((phase - lo) / (hi - lo), 0.0, 1.0))  # matplotlib's "Greys": low white
    iy, ix = iy + box.top, ix + box.left
    rgb[iy, ix] = (0.65 * rgb[iy, ix] + 0.35 * grey[:, None]).astype(np.uint8)


def _isotherms(draw: ImageDraw.ImageDraw, box: _Box, points, values: np.ndarray) -> None:
    """About ten isotherms at round temperatures (contourpy), black."""
    import contourpy

    lo, hi = colour_limits(values)
    generator = contourpy.contour_generator(points[0], points[1], values)
    for level in nice_ticks(lo, hi, 11):
        if not lo < level < hi:
            continue
        for line in generator.lines(float(level)):
            px, py = box.pixels(line[:, 0], line[:, 1])
            draw.line(list(zip(px.tolist(), py.tolist())), fill="black", width=1)


def png_bytes(rgb: np.ndarray, level: int = 1) -> bytes:
    """An 8-bit RGB PNG of ``rgb`` (``height x width x 3``, ``uint8``): no row filter, zlib at ``level``.

    Pillow's PNG encoder picks a filter per row adaptively, which cost 26-36 ms for a 1494 x 440
    snapshot at every compression level; unfiltered rows with zlib level 1 took 7.6 ms and 117 kB,
    level 3 10 ms and 90 kB (Pillow's level 6: 46 ms, 77 kB). zlib runs without the GIL, beside
    the time loop.
    """
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"png_bytes needs a height x width x 3 array, got shape {rgb.shape}")
    h, w, _ = rgb.shape
    rows = np.empty((h, 1 + 3 * w), dtype=np.uint8)
    rows[:, 0] = 0  # filter type "None"
    rows[:, 1:] = rgb.reshape(h, 3 * w)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)  # 8 bits, RGB, deflate, no filter method, no interlace
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows, level))
            + chunk(b"IEND", b""))


class SnapshotPlotter:
    """Draws frames as PNGs, the background of a layout drawn once and kept (see the module docstring).

    Attributes
    ----------
    limits : dict
        Panel key -> the colour limits ``(lo, hi)`` of the last frame drawn.
    """

    def __init__(self):
        self._layout: tuple | None = None  # what the background was drawn for
        self._background: np.ndarray | None = None  # the layout's pixels (kept as an array: copied per frame)
        self._boxes: list[_Box] = []
        self.limits: dict[str, tuple[float, float]] = {}

    def plot(self, path: str | os.PathLike, frame: SnapshotFrame) -> None:
        """Write ``frame`` as a PNG at ``path`` (atomically)."""
        rgb = self.render(frame)
        with atomic_file(path) as fh:
            fh.write(png_bytes(rgb))

    def render(self, frame: SnapshotFrame) -> np.ndarray:
        """The pixels of ``frame`` (``height x width x 3``, ``uint8``); a new layout draws its background first."""
        layout = (tuple((p.key, p.title, p.cmap, p.values.shape, p.extent) for p in frame.panels), frame.xlabel,
                  frame.ylabel)
        if layout != self._layout:
            size, self._boxes = _layout(frame)
            self._background = np.asarray(_background(size, self._boxes, frame))
            self._layout = layout
        return np.asarray(self._draw(frame))

    def boxes(self) -> list[tuple[int, int, int, int]]:
        """``left, top, width, height`` of each panel's image in the last layout (pixels)."""
        return [(b.left, b.top, b.width, b.height) for b in self._boxes]

    def _draw(self, frame: SnapshotFrame) -> Image.Image:
        rgb = self._background.copy()
        for box, panel in zip(self._boxes, frame.panels):
            self.limits[panel.key] = limits = colour_limits(panel.values)
            pixels = Image.fromarray(coloured(panel.values, colormap(panel.cmap), limits))
            rgb[box.top:box.top + box.height, box.left:box.left + box.width] = np.asarray(
                pixels.resize((box.width, box.height), Image.Resampling.NEAREST))
            if panel.key == "rho" and frame.markers is not None:
                _dots(rgb, box, frame.markers)
            if panel.key == "v":
                _arrows(rgb, box, frame.arrows)
        img = Image.fromarray(rgb)
        draw = ImageDraw.Draw(img)
        tick = _font(11)
        for box, panel in zip(self._boxes, frame.panels):
            self._bar_labels(draw, box, panel, tick)
            if panel.key == "T" and frame.contour is not None:
                _isotherms(draw, box, frame.contour, panel.values)
            if frame.surface is not None:
                px, py = box.pixels(*frame.surface)
                draw.line(list(zip(px.tolist(), py.tolist())), fill="white", width=1)
        draw.text((img.width / 2, 8), frame.title, fill="black", font=_font(14), anchor="ma")
        return img

    def _bar_labels(self, draw: ImageDraw.ImageDraw, box: _Box, panel: Panel, font) -> None:
        lo, hi = self.limits[panel.key]
        bl, bt, br, bb = box.bar
        for value in nice_ticks(lo, hi, 6):
            py = bb - (value - lo) / (hi - lo) * (bb - bt)
            draw.line((br, py, br + 4, py), fill="black")
            draw.text((br + 6, py), _label(value), fill="black", font=font, anchor="lm")


def plot_snapshot(path: str | os.PathLike, model, nodes: dict, centres: dict, time: float,
                  max_markers: int = 20000) -> None:
    """One snapshot on a plotter of its own (:func:`snapshot_frame`, :class:`SnapshotPlotter`)."""
    SnapshotPlotter().plot(path, snapshot_frame(model, nodes, centres, time, max_markers))
