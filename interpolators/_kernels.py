"""Numba kernels shared by the interpolators (pure functions writing into ``out`` arrays).

Two kinds live here:

* ordinary ``@njit(cache=True)`` helpers (value checks, permutation, nearest
  marker search, NaN counting);
* **loop templates** compiled with ``inline="always"``: :func:`sph_to_grid`,
  :func:`sph_to_markers`, :func:`sph_to_markers_4x4` (and its row-wise and
  :func:`sph_to_markers_4x4_separable` forms) take the kernel profile as a function of
  ``q^2`` (``shape2``; the Gaussian then needs no square root).
  :func:`sph_entry_points` wraps them, for one scheme's profile, in the scheme's three
  ``@parallel_njit()`` entry points, so numba inlines the loop *and*
  the kernel into one specialised, cacheable function per scheme and direction.

The profile handed to :func:`sph_entry_points` must be a plain Python function made
jitable with :func:`numba.extending.register_jitable` (``inline="always"``), not an
``@njit`` dispatcher: the entry points close over it (or over a ``register_jitable``
wrapper taking ``q^2``), numba's on-disk cache keys a closure by its pickled cell
contents, and plain functions pickle to the same bytes in every process (a
module-level one by reference) while a dispatcher pickles with a per-process identity
(the cache would never hit). Numba checks a cached entry point
against the time stamp of *this* file only: after editing a scheme's profile, delete
``interpolators/__pycache__/_kernels.sph_entry_points*`` (or touch this file).

Gather, not scatter: every grid point loops over the markers of the index cells
covering its support (:class:`fdmm.markers.CellIndex`, row-major index cells, so
each row of the support block is one contiguous run of sorted markers). Parallel
loops run over grid rows (to grid) or markers (to markers); each iteration writes
only its own outputs, so no atomics are needed.

Geometry convention (all kernels): a location's points are ``(xp[i], yp[j])``; in
index-cell units point ``(i, j)`` sits at ``(offx + refine*i, offy + refine*j)``,
always an integer (``refine`` is even or the location is ``nodes``).
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from fdmm.kernels import parallel_njit

#: Fast-math flags of the interpolation loops: reassociation lets LLVM vectorise the weighted
#: sums (results change at round-off level only); no ``nnan``/``ninf``, so NaN marks empty support.
FASTMATH = {"reassoc", "contract", "nsz", "arcp"}

#: Tolerance (in index cells) when turning a support radius into a block of index cells.
#: Markers closer than this to the edge of the support carry (numerically) zero weight.
BLOCK_EPS = 1e-9


@njit(inline="always")
def block_range(t, rb, nb):
    """Index cells ``lo..hi`` (inclusive) meeting ``[t - rb, t + rb]``, clipped to ``0..nb-1``."""
    lo = int(math.floor(t - rb + BLOCK_EPS))
    hi = int(math.ceil(t + rb - BLOCK_EPS)) - 1
    if lo < 0:
        lo = 0
    if hi > nb - 1:
        hi = nb - 1
    return lo, hi


@njit(inline="always")
def point_range(x, r, x0, inv_d, n):
    """Lattice indices ``lo..hi`` of points ``x0 + i*d`` strictly within ``r`` of ``x``, clipped."""
    lo = int(math.floor((x - r - x0) * inv_d)) + 1
    hi = int(math.ceil((x + r - x0) * inv_d)) - 1
    if lo < 0:
        lo = 0
    if hi > n - 1:
        hi = n - 1
    return lo, hi


# ----------------------------------------------------------------------------
# loop templates (inline into each scheme's own cached, parallel entry point)
# ----------------------------------------------------------------------------
@njit(inline="always")
def sph_to_grid(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy,
                radius, rbx, rby, inv_h2, shape2, fx, fy, out, wsum):
    """Shepard-normalised kernel sums ``sum w v / sum w`` at every grid point.

    Parameters
    ----------
    xs, ys, vs : 1-D float64
        Marker positions and values in index (sorted) order.
    cell_start : 1-D int64
        Cell index (``nbx * nby + 1`` entries).
    nbx, nby, refine : int
        Index-cell counts and index cells per grid cell.
    xp, yp : 1-D float64
        Coordinates of the location's points.
    offx, offy : int
        Index-cell offset of point ``(0, 0)``.
    radius : float
        Support radius ``R``; ``rbx, rby`` the same in index cells along x and y.
    inv_h2 : float
        ``1 / h^2``; the kernel is ``shape2(r^2 / h^2)`` for ``r < R`` and 0 beyond.
    shape2 : njit function
        Un-normalised kernel profile as a function of ``q^2``, called for ``0 <= q <= R / h`` only.
    fx, fy : 1-D float64
        Per-column and per-row factors on the offsets (:func:`interpolators.base.wall_scales`):
        the kernel of point ``(i, j)`` is that of ``(fx[i] dx, fy[j] dy)``; 1 for the
        isotropic disc, ``R / d`` to end the support at a wall ``d`` away.
    out, wsum : 2-D float64, shape ``(yp.size, xp.size)``
        Receive the normalised value (0 where empty) and ``sum w``.
    """
    r2max = radius * radius
    npx = xp.size
    for j in prange(yp.size):
        py = yp[j]
        gy = fy[j]
        by0, by1 = block_range(offy + refine * j, rby, nby)
        for i in range(npx):
            px = xp[i]
            gx = fx[i]
            bx0, bx1 = block_range(offx + refine * i, rbx, nbx)
            sw = 0.0
            swv = 0.0
            for by in range(by0, by1 + 1):
                row = by * nbx
                for k in range(cell_start[row + bx0], cell_start[row + bx1 + 1]):
                    ddx = (xs[k] - px) * gx
                    ddy = (ys[k] - py) * gy
                    r2 = ddx * ddx + ddy * ddy
                    # branch-free (vectorises): evaluate at min(r, R), then mask
                    w = shape2(min(r2, r2max) * inv_h2)
                    w = w if r2 < r2max else 0.0
                    sw += w
                    swv += w * vs[k]
            wsum[j, i] = sw
            out[j, i] = swv / sw if sw > 0.0 else 0.0


@njit(inline="always")
def sph_to_markers(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out):
    """Shepard-normalised kernel interpolation from a location's points to markers.

    ``out[m] = sum_p w_p f_p / sum_p w_p`` over the points ``p`` within ``radius`` of
    marker ``m``; NaN where no point is within reach.
    """
    r2max = radius * radius
    npx = xp.size
    npy = yp.size
    x0 = xp[0]
    y0 = yp[0]
    for m in prange(xm.size):
        x = xm[m]
        y = ym[m]
        i0, i1 = point_range(x, radius, x0, inv_dx, npx)
        j0, j1 = point_range(y, radius, y0, inv_dy, npy)
        sw = 0.0
        swf = 0.0
        for j in range(j0, j1 + 1):
            ddy = yp[j] - y
            for i in range(i0, i1 + 1):
                ddx = xp[i] - x
                r2 = ddx * ddx + ddy * ddy
                if r2 < r2max:
                    w = shape2(r2 * inv_h2)
                    sw += w
                    swf += w * field[j, i]
        out[m] = swf / sw if sw > 0.0 else np.nan


@njit(inline="always")
def block4_start(t, n):
    """First index of the 4-point block around lattice coordinate ``t``, kept inside ``0 .. n - 4``.

    The block ``floor(t) - 1 .. floor(t) + 2`` holds every lattice point closer than 2
    spacings to ``t``; shifting it inward at the ends of the lattice keeps that true for
    the points that exist (``t >= -1`` and ``t <= n``), and the extra points it then
    takes in are at least 2 spacings away, so a support of at most 2 spacings gives
    them zero weight. No per-point bounds test is needed.
    """
    i0 = int(math.floor(t)) - 1
    return min(max(i0, 0), n - 4)


@njit(inline="always")
def _masked(q2, q2max, shape2):
    """``shape2(q^2)`` inside the support (``q^2 < q2max``), 0 outside; branch-free."""
    w = shape2(min(q2, q2max))
    return w if q2 < q2max else 0.0


@njit(inline="always")
def _scaled_lattice(field, xp, yp, inv_dx, inv_dy, radius, inv_h2):
    """Flat field, lattice size and origin, spacings in units of ``h`` and ``(R / h)^2``."""
    npy, npx = field.shape
    hinv = math.sqrt(inv_h2)
    return (field.reshape(field.size), npx, npy, xp[0], yp[0], hinv / inv_dx, hinv / inv_dy,
            radius * radius * inv_h2)


@njit(inline="always")
def _block_offsets(x, y, x0, y0, inv_dx, inv_dy, sx, sy, npx, npy):
    """Flat index of the 4 x 4 block's first point and the marker's offsets from it in units of ``h``."""
    tx = (x - x0) * inv_dx
    ty = (y - y0) * inv_dy
    i0 = block4_start(tx, npx)
    j0 = block4_start(ty, npy)
    return j0 * npx + i0, (tx - i0) * sx, (ty - j0) * sy


@njit(inline="always")
def _squares4(u, s):
    """``(u - a s)^2`` for the block's 4 columns (or rows) ``a = 0..3``."""
    return u * u, (u - s) * (u - s), (u - 2.0 * s) * (u - 2.0 * s), (u - 3.0 * s) * (u - 3.0 * s)


@njit(inline="always")
def _row(ff, r, a0, a1, a2, a3, c, q2max, shape2):
    """``sum w`` and ``sum w f`` over one block row: points ``r .. r + 3``, squared offsets ``a_i + c``."""
    w0 = _masked(a0 + c, q2max, shape2)
    w1 = _masked(a1 + c, q2max, shape2)
    w2 = _masked(a2 + c, q2max, shape2)
    w3 = _masked(a3 + c, q2max, shape2)
    return (w0 + w1) + (w2 + w3), (w0 * ff[r] + w1 * ff[r + 1]) + (w2 * ff[r + 2] + w3 * ff[r + 3])


@njit(inline="always")
def sph_to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out):
    """As :func:`sph_to_markers` when ``radius <= 2 min(dx, dy)`` and the lattice has 4 x 4 points or more.

    Every point within reach of a marker is then in the 4 x 4 block of the location's
    (uniform) lattice around it, shifted inward at the lattice's ends
    (:func:`block4_start`): no per-point bounds tests, the four x offsets are computed
    once per marker, and the field is read through its flat index. The straight-line body
    lets LLVM vectorise the loop across markers.
    """
    ff, npx, npy, x0, y0, sx, sy, q2max = _scaled_lattice(field, xp, yp, inv_dx, inv_dy, radius, inv_h2)
    for m in prange(xm.size):
        base, u, v = _block_offsets(xm[m], ym[m], x0, y0, inv_dx, inv_dy, sx, sy, npx, npy)
        a0, a1, a2, a3 = _squares4(u, sx)
        sw = 0.0
        swf = 0.0
        for b in range(4):
            vb = v - b * sy
            rw, rwf = _row(ff, base + b * npx, a0, a1, a2, a3, vb * vb, q2max, shape2)
            sw += rw
            swf += rwf
        out[m] = swf / sw if sw > 0.0 else np.nan


#: Markers per chunk of :func:`sph_to_markers_4x4_rows` (its scratch rows stay in the L1 cache).
ROWS_CHUNK = 256


@njit(inline="always")
def sph_to_markers_4x4_rows(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out):
    """:func:`sph_to_markers_4x4` computed one stencil row at a time over chunks of markers.

    Same arithmetic, different loop order: per chunk of :data:`ROWS_CHUNK` markers, the
    x offsets go into scratch rows, then each of the 4 stencil rows is one loop over the
    chunk's markers with a 4-point body, which LLVM vectorises across markers. For
    profiles whose whole 16-point body LLVM declines to vectorise (measured: cubic,
    quintic), this is about 1.4x faster; for those it does vectorise (quadratic,
    Gaussian) the per-marker form is faster.
    """
    ff, npx, npy, x0, y0, sx, sy, q2max = _scaled_lattice(field, xp, yp, inv_dx, inv_dy, radius, inv_h2)
    n = xm.size
    CH = ROWS_CHUNK
    for c in prange((n + CH - 1) // CH):
        m0 = c * CH
        L = min(n, m0 + CH) - m0
        # separate arrays (not rows of one): LLVM then knows they do not alias and vectorises
        A0 = np.empty(CH)
        A1 = np.empty(CH)
        A2 = np.empty(CH)
        A3 = np.empty(CH)
        V = np.empty(CH)
        sw = np.zeros(CH)
        swf = np.zeros(CH)
        base = np.empty(CH, np.int64)
        for k in range(L):
            base[k], u, V[k] = _block_offsets(xm[m0 + k], ym[m0 + k], x0, y0, inv_dx, inv_dy, sx, sy, npx, npy)
            A0[k], A1[k], A2[k], A3[k] = _squares4(u, sx)
        for b in range(4):
            for k in range(L):
                vb = V[k] - b * sy
                rw, rwf = _row(ff, base[k] + b * npx, A0[k], A1[k], A2[k], A3[k], vb * vb, q2max, shape2)
                sw[k] += rw
                swf[k] += rwf
        for k in range(L):
            out[m0 + k] = swf[k] / sw[k] if sw[k] > 0.0 else np.nan


@njit(inline="always")
def sph_to_markers_4x4_separable(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out):
    """As :func:`sph_to_markers_4x4` for a profile with ``shape2(a + b) = shape2(a) shape2(b)`` (the Gaussian).

    The 16 weights are products of 4 + 4 one-dimensional factors (the truncation
    ``q^2 < q2max`` still applies to the sum), so the profile is evaluated 8 times per
    marker instead of 16.
    """
    ff, npx, npy, x0, y0, sx, sy, q2max = _scaled_lattice(field, xp, yp, inv_dx, inv_dy, radius, inv_h2)
    for m in prange(xm.size):
        base, u, v = _block_offsets(xm[m], ym[m], x0, y0, inv_dx, inv_dy, sx, sy, npx, npy)
        a0, a1, a2, a3 = _squares4(u, sx)
        e0 = shape2(min(a0, q2max))
        e1 = shape2(min(a1, q2max))
        e2 = shape2(min(a2, q2max))
        e3 = shape2(min(a3, q2max))
        sw = 0.0
        swf = 0.0
        for b in range(4):
            vb = v - b * sy
            c = vb * vb
            ec = shape2(min(c, q2max))
            r = base + b * npx
            w0 = e0 * ec if a0 + c < q2max else 0.0
            w1 = e1 * ec if a1 + c < q2max else 0.0
            w2 = e2 * ec if a2 + c < q2max else 0.0
            w3 = e3 * ec if a3 + c < q2max else 0.0
            sw += (w0 + w1) + (w2 + w3)
            swf += (w0 * ff[r] + w1 * ff[r + 1]) + (w2 * ff[r + 2] + w3 * ff[r + 3])
        out[m] = swf / sw if sw > 0.0 else np.nan


class SPHEntryPoints(NamedTuple):
    """The three compiled entry points of one SPH scheme (see :func:`sph_entry_points`).

    Attributes
    ----------
    to_grid : numba dispatcher
        ``(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, radius, rbx, rby,
        inv_h2, fx, fy, out, wsum)``: :func:`sph_to_grid`.
    to_markers : numba dispatcher
        ``(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, out)``: :func:`sph_to_markers`.
    to_markers_4x4 : numba dispatcher
        Same arguments, the fixed 4 x 4 stencil (``radius <= 2 min(dx, dy)``).
    """

    to_grid: Any
    to_markers: Any
    to_markers_4x4: Any


def sph_entry_points(profile: Callable[[float], float], stencil_4x4: str = "block",
                     argument: str = "q") -> SPHEntryPoints:
    """Compile-on-first-call, cached entry points of an SPH scheme with the given kernel profile.

    Parameters
    ----------
    profile : function
        The un-normalised profile, a plain Python function decorated with
        ``numba.extending.register_jitable(inline="always")`` (see the module docstring
        for why not an ``@njit`` one).
    stencil_4x4 : {"block", "rows", "separable"}
        The form of the fixed 4 x 4 to-markers loop: :func:`sph_to_markers_4x4`,
        :func:`sph_to_markers_4x4_rows` or :func:`sph_to_markers_4x4_separable`
        (whichever LLVM vectorises best for the profile).
    argument : {"q", "q2"}
        What ``profile`` is a function of: ``q`` (the templates then call
        ``profile(sqrt(q^2))``) or ``q^2`` (called as it is; the Gaussian needs no root).

    Returns
    -------
    SPHEntryPoints
    """
    if argument == "q2":
        shape2 = profile
    elif argument == "q":
        @register_jitable(inline="always")
        def shape2(q2):
            return profile(math.sqrt(q2))
    else:
        raise ValueError(f"unknown profile argument {argument!r}; allowed: 'q', 'q2'")

    @parallel_njit(fastmath=FASTMATH)
    def to_grid(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, radius, rbx, rby, inv_h2, fx, fy,
                out, wsum):
        sph_to_grid(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, radius, rbx, rby, inv_h2,
                    shape2, fx, fy, out, wsum)

    @parallel_njit(fastmath=FASTMATH)
    def to_markers(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, out):
        sph_to_markers(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out)

    # One definition per loop form: a closure over the chosen template (a dispatcher) would not cache.
    if stencil_4x4 == "block":
        @parallel_njit(fastmath=FASTMATH)
        def to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, out):
            sph_to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out)
    elif stencil_4x4 == "rows":
        @parallel_njit(fastmath=FASTMATH)
        def to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, out):
            sph_to_markers_4x4_rows(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out)
    elif stencil_4x4 == "separable":
        @parallel_njit(fastmath=FASTMATH)
        def to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, out):
            sph_to_markers_4x4_separable(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, shape2, out)
    else:
        raise ValueError(f"unknown 4 x 4 stencil form {stencil_4x4!r}; allowed: 'block', 'rows', 'separable'")
    return SPHEntryPoints(to_grid, to_markers, to_markers_4x4)


# ----------------------------------------------------------------------------
# ordinary helpers
# ----------------------------------------------------------------------------
@parallel_njit(fastmath={"reassoc"})
def nonfinite_probe(v):
    """0.0 if every entry of ``v`` is finite, NaN otherwise (one vectorised pass: ``sum(v * 0)``)."""
    s = 0.0
    for i in prange(v.size):
        s += v[i] * 0.0
    return s


@parallel_njit()
def take(src, order, dst):
    """``dst[k] = src[order[k]]``."""
    for k in prange(order.size):
        dst[k] = src[order[k]]


@parallel_njit()
def count_nan(a):
    """Number of NaN entries of a 1-D array."""
    n = 0
    for i in prange(a.size):
        if np.isnan(a[i]):
            n += 1
    return n


@njit(cache=True)
def nearest_marker(xs, ys, cell_start, nbx, nby, x0, y0, bdx, bdy, qx, qy):
    """Sorted position of the marker nearest to ``(qx, qy)`` (ring search over index cells).

    Returns -1 when there are no markers.
    """
    tx = (qx - x0) / bdx
    ty = (qy - y0) / bdy
    cx = 0 if tx < 0.0 else (nbx - 1 if tx >= nbx else int(tx))
    cy = 0 if ty < 0.0 else (nby - 1 if ty >= nby else int(ty))
    best = -1
    best_d2 = np.inf
    step = min(bdx, bdy)
    rmax = max(nbx, nby)
    for r in range(rmax + 1):
        for by in range(max(0, cy - r), min(nby - 1, cy + r) + 1):
            edge_row = by == cy - r or by == cy + r
            bx = max(0, cx - r)
            while bx <= min(nbx - 1, cx + r):
                b = by * nbx + bx
                for k in range(cell_start[b], cell_start[b + 1]):
                    ddx = xs[k] - qx
                    ddy = ys[k] - qy
                    d2 = ddx * ddx + ddy * ddy
                    if d2 < best_d2:
                        best_d2 = d2
                        best = k
                if edge_row or bx == cx + r:
                    bx += 1
                else:
                    bx = cx + r  # interior of the ring row: jump to its right edge
        # cells of ring r+1 are at least r*step away from the query (it lies inside cell (cx, cy))
        if best >= 0 and math.sqrt(best_d2) <= r * step:
            break
    return best
