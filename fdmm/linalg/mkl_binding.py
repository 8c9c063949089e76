"""A minimal :mod:`ctypes` binding of oneMKL PARDISO (LP64, 32-bit integers).

``pypardiso`` is used only to locate and load ``mkl_rt``; :func:`pardiso_functions`
gives the ``pardiso`` and ``pardisoinit`` entry points with their argument types set,
:func:`mkl_max_threads` the number of threads MKL would use, :data:`PARDISO_ERRORS` the
meaning of PARDISO's error codes.
"""

from __future__ import annotations

import ctypes
import functools
import os
from typing import Any

#: PARDISO error codes (oneMKL developer reference, "pardiso" error parameter).
PARDISO_ERRORS: dict[int, str] = {
    -1: "input inconsistent",
    -2: "not enough memory",
    -3: "reordering problem",
    -4: "zero pivot, numerical factorisation or iterative refinement problem "
        "(singular matrix)",
    -5: "unclassified (internal) error",
    -6: "reordering failed",
    -7: "diagonal matrix is singular",
    -8: "32-bit integer overflow problem",
    -9: "not enough memory for out-of-core",
    -10: "error opening out-of-core files",
    -11: "read/write error with out-of-core files",
    -12: "pardiso_64 called from 32-bit library",
    -13: "interrupted by the (mkl_progress) callback",
}
#: Error codes that mean a singular matrix.
PARDISO_SINGULAR: tuple[int, ...] = (-4, -7)


@functools.lru_cache(maxsize=1)
def load_mkl() -> tuple[Any, str | None]:
    """Load ``mkl_rt`` the way ``pypardiso`` does.

    Returns
    -------
    library, reason : tuple
        ``(library, None)`` when ``mkl_rt`` loads and has ``pardiso`` and
        ``pardisoinit``, else ``(None, reason)``.
    """
    layer = os.environ.get("MKL_INTERFACE_LAYER", "")
    if "ILP64" in layer.upper():
        return None, (
            f"MKL_INTERFACE_LAYER={layer!r} selects 64-bit integers; fdmm's PARDISO "
            "binding passes 32-bit integers (LP64)"
        )
    try:
        from pypardiso import PyPardisoSolver
    except ImportError as err:
        return None, f"pypardiso is not installed ({err}); pip install 'fdmm[pardiso]'"
    except Exception as err:  # pypardiso loads mkl_rt at import time: OSError if it cannot
        return None, f"pypardiso could not load the MKL runtime (mkl_rt): {err}"
    try:
        lib = PyPardisoSolver().libmkl
        lib["pardiso"], lib["pardisoinit"]  # noqa: B018 - both symbols must exist
    except Exception as err:  # ImportError, OSError, AttributeError
        return None, f"MKL runtime (mkl_rt) could not be loaded: {err}"
    return lib, None


def pardiso_functions(lib: Any) -> tuple[Any, Any]:
    """The ``pardiso`` and ``pardisoinit`` entry points of ``lib`` with their LP64 argument types.

    Parameters
    ----------
    lib : ctypes library
        The loaded ``mkl_rt`` (from :func:`load_mkl`).

    Returns
    -------
    pardiso, pardisoinit : ctypes function pointers
        Fresh pointers (indexing the library returns a new one), so the argument
        types set here stay ours.
    """
    pint = ctypes.POINTER(ctypes.c_int32)
    fn = lib["pardiso"]
    fn.argtypes = [
        ctypes.POINTER(ctypes.c_int64),  # pt
        pint, pint, pint, pint, pint,  # maxfct, mnum, mtype, phase, n
        ctypes.c_void_p, pint, pint,  # a, ia, ja
        pint, pint, pint, pint,  # perm, nrhs, iparm, msglvl
        ctypes.c_void_p, ctypes.c_void_p,  # b, x
        pint,  # error
    ]
    fn.restype = None
    init = lib["pardisoinit"]
    init.argtypes = [ctypes.POINTER(ctypes.c_int64), pint, pint]
    init.restype = None
    return fn, init


def mkl_max_threads(lib: Any) -> int:
    """The number of threads MKL uses now (``mkl_get_max_threads``).

    Parameters
    ----------
    lib : ctypes library
        The loaded ``mkl_rt`` (from :func:`load_mkl`).

    Returns
    -------
    int
        At least 1; it follows ``MKL_NUM_THREADS`` (else ``OMP_NUM_THREADS``, else the
        number of cores), as read when MKL first ran.
    """
    fn = lib["mkl_get_max_threads"]
    fn.argtypes = []
    fn.restype = ctypes.c_int
    return max(1, int(fn()))


def mkl_set_threads(lib: Any, n: int) -> None:
    """Make MKL use ``n`` threads from now on (``MKL_Set_Num_Threads``).

    A PARDISO handle analysed with more threads must be analysed again before its next numerical
    factorisation (:class:`fdmm.linalg.pardiso.PardisoSolver` does so): MKL crashes otherwise.
    """
    fn = lib["MKL_Set_Num_Threads"]
    fn.argtypes = [ctypes.c_int]
    fn.restype = None
    fn(int(n))
