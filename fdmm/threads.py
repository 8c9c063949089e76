"""How many threads the marker kernels (numba) and the direct solver (MKL's PARDISO) use.

Both libraries start with one thread per core. On a small grid that is slower than one thread:
the work per parallel region is too small to pay for waking the threads, and on a shared machine
the second core is often busy. Measured on the two-core test machine (``benchmarks/threads.py``,
median step of the falling block, two threads against one, docs/performance.md): 0.81x-1.77x the
one-thread time at 33 x 33 and 65 x 65 nodes, 1.07x-1.11x at 129, 0.90x-1.08x at 201, 0.75x at 301.

So :func:`configure` gives a model one thread below :data:`SERIAL_BELOW_CELLS` cells and every
core the process may use above it, in both libraries alike (they run one after the other in a
step, never at once). What a user asks for wins: ``fdmm run --threads N`` (:func:`request`), then
``FDMM_THREADS``; a library whose own variable is set (``NUMBA_NUM_THREADS``; ``MKL_NUM_THREADS``
or ``OMP_NUM_THREADS``) is left as that variable says.

Thread counts are process-wide: a model built later sets them for every model in the process.
PARDISO redoes its analysis when it finds fewer threads than it was analysed for
(:class:`fdmm.linalg.pardiso.PardisoSolver`), which MKL does not survive otherwise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

#: Below this many cells a model runs on one thread (see the module docstring for the measurements).
SERIAL_BELOW_CELLS = 25_000
#: The environment variable that fixes the thread count of every model (a whole number >= 1).
ENV_VAR = "FDMM_THREADS"
#: Variables with which a user sets a library's threads directly; :func:`configure` leaves that library alone.
NUMBA_VARS = ("NUMBA_NUM_THREADS",)
MKL_VARS = ("MKL_NUM_THREADS", "OMP_NUM_THREADS")

_requested: dict[str, int | None] = {"threads": None}


class ThreadsError(ValueError):
    """A thread count that is not a whole number >= 1 (names where it came from)."""


@dataclass(frozen=True)
class Choice:
    """What :func:`configure` chose: the numba and MKL thread counts (None: left alone) and why."""

    numba: int | None
    mkl: int | None
    reason: str

    def describe(self) -> str:
        """``"1 thread (...)"`` for messages and run summaries."""
        counts = {c for c in (self.numba, self.mkl) if c is not None}
        what = f"{counts.pop()} thread(s)" if len(counts) == 1 else \
            f"numba {self.numba or 'as set'}, MKL {self.mkl or 'as set'} thread(s)"
        return f"{what} ({self.reason})"


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the system tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover  (not Linux)
        return max(1, os.cpu_count() or 1)


def _whole(value, where: str) -> int:
    try:
        n = int(str(value).strip())
    except ValueError:
        n = 0
    if n < 1:
        raise ThreadsError(f"{where} must be a whole number >= 1 (threads), got {value!r}")
    return n


def request(threads: int | None) -> None:
    """Fix the thread count of the models built from now on (``fdmm run --threads``); None: choose again."""
    _requested["threads"] = None if threads is None else _whole(threads, "--threads")


def choose(cells: int) -> Choice:
    """The thread counts for a model of ``cells`` cells, without applying them (see the module docstring)."""
    if _requested["threads"] is not None:
        n, reason = _requested["threads"], "--threads"
    elif os.environ.get(ENV_VAR, "").strip():
        n, reason = _whole(os.environ[ENV_VAR], ENV_VAR), ENV_VAR
    elif cells < SERIAL_BELOW_CELLS:
        n, reason = 1, f"{cells} cells, below {SERIAL_BELOW_CELLS}"
    else:
        n, reason = cores(), f"{cells} cells, one per core"
    if reason in ("--threads", ENV_VAR):
        return Choice(n, n, reason)
    numba_set = any(os.environ.get(v, "").strip() for v in NUMBA_VARS)
    mkl_set = any(os.environ.get(v, "").strip() for v in MKL_VARS)
    if numba_set or mkl_set:
        reason += "; " + ", ".join(v for v in (*NUMBA_VARS, *MKL_VARS) if os.environ.get(v, "").strip()) + " as set"
    return Choice(None if numba_set else n, None if mkl_set else n, reason)


def configure(cells: int) -> Choice:
    """Choose the thread counts for a model of ``cells`` cells and apply them (numba, then MKL).

    Returns
    -------
    Choice
        What was applied; a count is capped at what the library allows (numba: the number of threads
        it started with), and MKL is set only where it is installed.
    """
    chosen = choose(cells)
    numba_n = mkl_n = None
    if chosen.numba is not None:
        numba_n = _set_numba(chosen.numba)
    if chosen.mkl is not None:
        mkl_n = _set_mkl(chosen.mkl)
    return Choice(numba_n, mkl_n, chosen.reason)


def current() -> dict[str, int | None]:
    """The thread counts now: ``{"numba": n, "mkl": n or None where MKL is not installed}``."""
    import numba

    lib = _mkl()
    if lib is None:
        return {"numba": int(numba.get_num_threads()), "mkl": None}
    from fdmm.linalg.mkl_binding import mkl_max_threads

    return {"numba": int(numba.get_num_threads()), "mkl": mkl_max_threads(lib)}


def _set_numba(n: int) -> int:
    import numba

    n = max(1, min(int(n), int(numba.config.NUMBA_NUM_THREADS)))
    numba.set_num_threads(n)
    return n


def _mkl():
    """The loaded ``mkl_rt``, or None where it is not installed."""
    try:
        from fdmm.linalg.mkl_binding import load_mkl

        return load_mkl()[0]
    except Exception:  # noqa: BLE001  (no MKL: nothing to set)
        return None


def _set_mkl(n: int) -> int | None:
    lib = _mkl()
    if lib is None:
        return None
    from fdmm.linalg.mkl_binding import mkl_set_threads

    mkl_set_threads(lib, n)
    return int(n)
