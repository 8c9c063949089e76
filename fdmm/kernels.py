"""Parallel numba kernels with a serial twin, taken when numba runs on one thread.

A ``parallel=True`` kernel costs about a second more to compile than the same loop compiled
serially (numba's parfor passes; measured on the RK4 advection kernel: 2.1 s against 1.1 s), and
small models run on one thread anyway (:mod:`fdmm.threads`), where the parallel version only adds
its scheduling. :func:`parallel_njit` compiles the function both ways, each lazily on its first
call and cached on disk under its own name, and every call takes the parallel one only while numba
has more than one thread. The first run of the built-in falling block (65 x 65 nodes) compiles
only serial kernels.

Use it in place of ``numba.njit(parallel=True, cache=True, ...)`` for a kernel called from Python
(a twin is a Python-level dispatcher: numba code cannot call it; inner helpers stay plain
``njit``)::

    from fdmm.kernels import parallel_njit

    @parallel_njit(fastmath=True)
    def scale(a, s):
        for i in numba.prange(a.size):
            a[i] *= s
"""

from __future__ import annotations

import functools
import types
from collections.abc import Callable
from typing import Any

import numba


class ParallelKernel:
    """A kernel compiled parallel and serial; calls go to the parallel one when numba has threads.

    Attributes
    ----------
    parallel, serial : numba dispatcher
        The two compilations (``parallel=True`` and not), each compiled on its first call.
    """

    def __init__(self, func: Callable, options: dict[str, Any]):
        # nogil: the kernels touch no Python object, and a run's output thread (fdmm.output_writer)
        # may then encode and compress while they compute
        options = {"nogil": True, **options}
        self.parallel = numba.njit(parallel=True, cache=True, **options)(func)
        # numpy's error model, as inside the parallel version's loops: a division by zero gives inf or
        # nan (which the callers check for) instead of raising ZeroDivisionError
        self.serial = numba.njit(cache=True, **{"error_model": "numpy", **options})(_twin(func))
        functools.update_wrapper(self, func)

    def __call__(self, *args):
        if numba.get_num_threads() > 1:
            return self.parallel(*args)
        return self.serial(*args)

    @property
    def py_func(self) -> Callable:
        """The Python function both compilations come from."""
        return self.parallel.py_func


def parallel_njit(**options: Any) -> Callable[[Callable], ParallelKernel]:
    """Decorator: ``numba.njit(parallel=True, cache=True, **options)`` plus a serial twin (see the module)."""
    for key in ("parallel", "cache"):
        if key in options:
            raise TypeError(f"parallel_njit sets {key!r} itself")
    return lambda func: ParallelKernel(func, options)


def _twin(func: Callable) -> Callable:
    """A copy of ``func`` under the name ``<name>_serial``: numba keys its disk cache on the qualified
    name, so the serial compilation must not share the parallel one's cache entry."""
    twin = types.FunctionType(func.__code__, func.__globals__, f"{func.__name__}_serial", func.__defaults__,
                              func.__closure__)
    twin.__qualname__ = f"{func.__qualname__}_serial"
    twin.__module__ = func.__module__
    twin.__doc__ = func.__doc__
    twin.__kwdefaults__ = func.__kwdefaults__
    return twin
