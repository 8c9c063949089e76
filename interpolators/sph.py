"""The shared front of the ``sph-*`` schemes: Shepard-normalised SPH kernel interpolation.

Each scheme module (``sph_cubic.py``, ...) supplies the kernel profile, its 2-D
normalisation and the numba entry points built around the profile
(:func:`fdmm.interpolators._kernels.sph_entry_points`); everything else is here.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, Literal

import numpy as np

from fdmm.grid import Grid
from fdmm.interpolators._kernels import SPHEntryPoints
from fdmm.interpolators.base import Interpolator, Support, fixed_stencil_fits, lattice, wall_scales
from fdmm.interpolators.errors import ParameterError
from fdmm.interpolators.parameters import InterpolatorParameters


@dataclasses.dataclass(frozen=True)
class SPHParameters(InterpolatorParameters):
    """Parameters of the ``sph-*`` schemes.

    Attributes
    ----------
    h_factor : float
        To grid: smoothing length ``h = h_factor * max(dx, dy)``. Default 0.5: the compact
        kernels reach ``2h = max(dx, dy)``, the half-width of the 4-cell MIC stencil.
    h_factor_markers : float
        To markers: ``h_m = h_factor_markers * max(dx, dy)``. Default 1: support
        ``2 max(dx, dy)``. With a support of one spacing, Shepard interpolation from a
        lattice has flat spots at the points and is only first order; from about
        ``h_m = dx`` on, the lattice sums approximate the kernel's vanishing first
        moment and the interpolation is second order in the interior.
    boundary : {"symmetric", "truncated"}
        To grid, points closer to a wall than the support radius ``R`` (the first rows of
        centres, vx or vy points): ``"symmetric"`` (default) shrinks the support along that
        axis to the distance ``d`` to the wall (the kernel of ``(dx, dy R / d)``), so it
        stays symmetric about the point and inside the domain; ``"truncated"`` cuts the
        disc at the wall (one-sided: a linear field's Shepard mean is biased toward the
        interior, e.g. ``0.021 dy |grad|`` for ``sph-cubic`` at the first row of centres).
        Points on a wall keep the one-sided support either way.
    """

    h_factor: float = dataclasses.field(
        default=0.5, metadata={"doc": "to grid: smoothing length h = h_factor * max(dx, dy); support radius 2h"})
    h_factor_markers: float = dataclasses.field(
        default=1.0, metadata={"doc": "to markers: smoothing length h = h_factor_markers * max(dx, dy)"})
    boundary: Literal["symmetric", "truncated"] = dataclasses.field(
        default="symmetric",
        metadata={"doc": "to grid, next to a wall: 'symmetric' shrinks the support along that axis to the "
                         "distance to the wall (unbiased for linear fields); 'truncated' cuts the disc at the "
                         "wall (one-sided, biased toward the interior)"})

    def validate(self) -> None:
        super().validate()
        for name in ("h_factor", "h_factor_markers"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"parameter {name!r} must be positive, got {getattr(self, name)!r}", key=name)


class SPHInterpolator(Interpolator):
    """Shepard-normalised SPH kernel interpolation (the shared front of the ``sph-*`` schemes).

    To grid: ``v(x_p) = sum_i W(|x_p - x_i|, h) v_i / sum_i W(|x_p - x_i|, h)`` over the
    markers within the support radius ``R`` of the point. To markers: the same sum over
    grid points. Subclasses provide the profile ``f(q)`` (``shape``: one Python function
    that runs on NumPy arrays and is compiled by numba into the scheme's entry points,
    ``kernels``), the 2-D constant ``a_D h^2`` (``normalisation``) and the support
    ``q_max = R / h``.
    """

    Parameters: ClassVar[type[InterpolatorParameters]] = SPHParameters

    #: The numba entry points around the scheme's profile (:func:`~fdmm.interpolators._kernels.sph_entry_points`);
    #: set by each scheme module.
    kernels: ClassVar[SPHEntryPoints | None] = None

    @staticmethod
    def shape(q: np.ndarray) -> np.ndarray:
        """Un-normalised kernel profile ``f(q)``, ``q = r / h``, valid for ``0 <= q <= q_max``."""
        raise NotImplementedError

    def support_q(self) -> float:
        """Support radius in units of ``h`` (2 for the compact kernels)."""
        return 2.0

    def normalisation(self) -> float:
        """2-D constant ``a_D h^2``: ``W(r, h) = a_D f(r / h)`` integrates to 1 over the plane."""
        raise NotImplementedError

    def smoothing_length(self, grid: Grid) -> float:
        """To grid: ``h = h_factor * max(dx, dy)``."""
        return self.params.h_factor * max(grid.dx, grid.dy)

    def smoothing_length_markers(self, grid: Grid) -> float:
        """To markers: ``h_m = h_factor_markers * max(dx, dy)``."""
        return self.params.h_factor_markers * max(grid.dx, grid.dy)

    def support_radius(self, grid: Grid) -> float:
        """To-grid support radius ``R = q_max * h``."""
        return self.support_q() * self.smoothing_length(grid)

    def support(self, grid: Grid, location: str) -> Support:
        """The discs of radius ``R``, as ellipses ending at a wall ``d < R`` away with ``boundary = "symmetric"``."""
        xp, yp = grid.axes(self._check_location(location))
        radius = self.support_radius(grid)
        symmetric = self.params.boundary == "symmetric"
        return Support("ellipse", radius / wall_scales(xp, grid.x0, grid.x1, radius, symmetric),
                       radius / wall_scales(yp, grid.y0, grid.y1, radius, symmetric))

    def kernel(self, r, h: float) -> np.ndarray:
        """Normalised 2-D kernel ``W(r, h) = a_D f(r / h)`` for ``r < q_max h``, else 0."""
        q = np.asarray(r, dtype=float) / h
        return np.where(q < self.support_q(), self.normalisation() / h**2 * self.shape(q), 0.0)

    def _setup(self) -> None:
        kernels = type(self).kernels
        if kernels is None:
            raise NotImplementedError(f"{type(self).__name__} must set kernels (see _kernels.sph_entry_points)")
        self._grid_fn = kernels.to_grid
        self._marker_fn = kernels.to_markers
        self._marker_fn_4x4 = kernels.to_markers_4x4

    def _gather(self, xs, ys, vs, index, grid, location, averaging, out, wsum) -> None:
        xp, yp, offx, offy = lattice(grid, location, index.refine)
        h = self.smoothing_length(grid)
        radius = self.support_q() * h
        bdx, bdy = index.bin_size
        symmetric = self.params.boundary == "symmetric"
        fx = wall_scales(xp, grid.x0, grid.x1, radius, symmetric)
        fy = wall_scales(yp, grid.y0, grid.y1, radius, symmetric)
        self._grid_fn(xs, ys, vs, index.cell_start, index.nbx, index.nby, index.refine, xp, yp, offx, offy,
                      radius, radius / bdx, radius / bdy, 1.0 / h**2, fx, fy, out, wsum)

    def _interpolate(self, field, grid, location, x, y, out) -> None:
        xp, yp = grid.axes(location)
        h = self.smoothing_length_markers(grid)
        radius = self.support_q() * h
        fn = self._marker_fn_4x4 if fixed_stencil_fits(radius, grid, field.shape) else self._marker_fn
        fn(field, xp, yp, 1.0 / grid.dx, 1.0 / grid.dy, x, y, radius, 1.0 / h**2, out)
