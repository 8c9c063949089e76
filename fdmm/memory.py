"""The memory a model needs, estimated before anything is allocated, and the memory available.

A grid or a marker count too large for the machine would otherwise fail somewhere deep in
numpy or the sparse solver (a ``MemoryError``, or the kernel's out-of-memory killer).
:func:`check_fits` refuses such a model up front with the estimate and what is available.

The estimate is a **lower bound** built from rules of thumb, so that no model that fits is
refused; it was measured with SuperLU (``/usr/bin/time``-style peak resident memory of
one step, ``resource.getrusage``) on the falling block:

=========================  ==================  ==============================================
part                       rule                measured
=========================  ==================  ==============================================
grid fields                60 float64 a node   (small beside the rest)
Stokes matrix              300 bytes an        about 9 nonzeros a row, held as triplets
                           unknown             (20 bytes) and CSR (12 bytes) while assembled
Stokes factorisation       7 n log2(n)         SuperLU's factor nonzeros / (n log2 n): 7.4 at
                           nonzeros of 12      n = 4.9e3 unknowns (41 x 41 nodes), 8.3 at
                           bytes               7.4e3 (51 x 51), 9.8 at
                                               3.0e4, 11.5 at 1.2e5, 12.7 at 2.7e5 (301 x 301);
                                               PARDISO (nested dissection) not measured
energy factorisation       the same rule, n =  (thermal models only)
                           the cells
markers                    9 float64 a marker  1e6 markers, 21 x 21 nodes: 70 bytes a marker
                           (25 when thermal)   over one step (200 bytes when thermal)
=========================  ==================  ==============================================

At 301 x 301 nodes with 16 markers per cell the estimate is 0.6 GiB against a measured peak
of 1.2 GiB (0.13 GiB of it the interpreter and libraries); at 801 x 801 nodes with 16 markers
per cell it is 4.65 GiB (6.8 GiB thermal), so such a model is not refused on a 24 GiB machine.
The threshold is the memory available (``MemAvailable`` of ``/proc/meminfo``, else
``SC_AVPHYS_PAGES``): a model whose lower bound exceeds it cannot run.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

#: float64 values held per grid node (material fields, solution, assembly work arrays).
GRID_VALUES_PER_NODE = 60
#: Bytes per Stokes unknown while the matrix is assembled (triplets and CSR of ~9 nonzeros a row).
MATRIX_BYTES_PER_UNKNOWN = 300
#: Factor nonzeros per unknown and per log2(unknowns): the least measured with SuperLU (module docstring).
FILL_PER_LOG2 = 7.0
#: Bytes per factor nonzero (a float64 value and an int32 index).
FACTOR_BYTES_PER_NONZERO = 12
#: float64 values per marker during a step: mechanical and thermal models (module docstring).
MARKER_VALUES = {False: 9, True: 25}


class ModelTooLargeError(ValueError):
    """The model needs more memory than the machine has available."""


@dataclass(frozen=True)
class MemoryEstimate:
    """A lower bound of the memory one step of a model needs, in bytes, by part.

    Attributes
    ----------
    grid, stokes_matrix, stokes_factor, energy_factor, markers : int
        Bytes of each part (``energy_factor`` is 0 for a mechanical model).
    markers_count : int
        The markers the estimate is for.
    """

    grid: int
    stokes_matrix: int
    stokes_factor: int
    energy_factor: int
    markers: int
    markers_count: int

    @property
    def total(self) -> int:
        """All parts together (bytes)."""
        return self.grid + self.stokes_matrix + self.stokes_factor + self.energy_factor + self.markers

    def parts(self) -> str:
        """The largest parts, for a message: ``"Stokes factorisation 3.14 GiB, markers 703 MiB, ..."``."""
        named = [("Stokes factorisation", self.stokes_factor), ("Stokes matrix", self.stokes_matrix),
                 ("energy factorisation", self.energy_factor), ("markers", self.markers),
                 ("grid fields", self.grid)]
        return ", ".join(f"{name} {format_bytes(b)}" for name, b in sorted(named, key=lambda p: -p[1]) if b)


def _factor_bytes(n: int) -> int:
    return int(FILL_PER_LOG2 * n * math.log2(max(n, 2)) * FACTOR_BYTES_PER_NONZERO)


def estimate(nx: int, ny: int, markers: int, thermal: bool = False) -> MemoryEstimate:
    """The lower bound of the memory of one step on ``nx x ny`` basic nodes with ``markers`` markers.

    Parameters
    ----------
    nx, ny : int
        Basic nodes in x and y.
    markers : int
        Markers in the model.
    thermal : bool
        Whether the energy equation is solved too.

    Returns
    -------
    MemoryEstimate
    """
    nx, ny, markers = int(nx), int(ny), int(markers)
    unknowns = (nx - 1) * ny + nx * (ny - 1) + (nx - 1) * (ny - 1)  # vx, vy, p
    cells = (nx - 1) * (ny - 1)
    return MemoryEstimate(
        grid=8 * GRID_VALUES_PER_NODE * nx * ny,
        stokes_matrix=MATRIX_BYTES_PER_UNKNOWN * unknowns,
        stokes_factor=_factor_bytes(unknowns),
        energy_factor=_factor_bytes(cells) if thermal else 0,
        markers=8 * MARKER_VALUES[bool(thermal)] * markers,
        markers_count=markers,
    )


def available_bytes() -> int | None:
    """The memory available to a new allocation: ``MemAvailable`` (Linux), else free pages; None if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def format_bytes(b: float) -> str:
    """``1.5 GiB``, ``320 MiB``, ``58.2 TiB``: binary units, three significant digits."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if b < 1024 or unit == "PiB":
            return f"{b:.3g} {unit}" if unit != "B" else f"{int(b)} B"
        b /= 1024
    raise AssertionError("unreachable")


def check_fits(config, markers=None, available: int | None = None) -> MemoryEstimate:
    """Refuse a model whose memory estimate exceeds the memory available, before it allocates anything.

    Parameters
    ----------
    config : fdmm.config.ModelConfig
        The model (its ``[domain]`` grid, ``markers.per_cell`` and ``physics.energy``).
    markers : sized, optional
        The markers it starts from (a restart: at least ``markers.min_per_cell`` in every cell
        after the refill); default: ``markers.per_cell`` in every cell.
    available : int, optional
        Bytes available (default :func:`available_bytes`; unknown: nothing is refused).

    Returns
    -------
    MemoryEstimate

    Raises
    ------
    ModelTooLargeError
        Naming the grid, the markers, the estimate by part and the memory available.
    """
    d = config.domain
    cells = (d.nx - 1) * (d.ny - 1)
    # a restart carries its markers; on a finer grid population control fills each cell to its minimum
    count = cells * config.markers.per_cell if markers is None else max(len(markers), cells * config.markers.limits[0])
    est = estimate(d.nx, d.ny, count, bool(config.physics.energy))
    have = available_bytes() if available is None else available
    if have is not None and est.total > have:
        raise ModelTooLargeError(
            f"domain.nx x domain.ny = {d.nx} x {d.ny} nodes with {count:,} markers (markers.per_cell = "
            f"{config.markers.per_cell}) needs at least {format_bytes(est.total)} of memory ({est.parts()}), "
            f"more than the {format_bytes(have)} available: use a coarser grid or fewer markers per cell")
    return est


__all__ = ["MemoryEstimate", "ModelTooLargeError", "available_bytes", "check_fits", "estimate", "format_bytes"]
