"""MPI runs: rank 0 runs the model, every rank takes part in the distributed linear solves.

``mpiexec -n N fdmm run MODEL`` starts N copies of fdmm. Rank 0 does everything a serial run
does (markers, assembly, time loop, outputs, so outputs are written once); ranks 1..N-1 wait in
:func:`serve` for the solver commands of :mod:`fdmm.linalg.petsc`, which distributes the rows of
each matrix over all ranks, factorises or iterates collectively, and gathers the solution back
to rank 0. docs/scaling.md says why 2-D assembly and markers stay on rank 0 (measured: they cost
less than the solve they feed at every size where distribution helps).

Failure semantics (no rank is ever left waiting):

* a solver failure that every rank detects alike (a factorisation's error code, an iteration
  that did not converge) is agreed on by all ranks (:func:`agree`) and raised on rank 0 as
  :class:`fdmm.linalg.SolverError`; the run then goes on or stops as a serial run would, and
  :func:`shutdown` releases the waiting ranks;
* any other error on any rank (which may leave the others inside a collective operation) prints
  ``fdmm (rank r of N): error: ...`` and aborts every rank (``MPI_Abort``), so ``mpiexec``
  returns non-zero with that message;
* rank 0 always releases the other ranks on the way out (:func:`run`).

Whether fdmm runs under MPI is read from the launcher's environment (``PMI_SIZE`` from MPICH's
Hydra, ``OMPI_COMM_WORLD_SIZE`` from Open MPI, ...), so serial runs never import mpi4py.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable
from typing import Any

#: Environment variables in which MPI launchers give the number of ranks.
SIZE_VARIABLES: tuple[str, ...] = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MV2_COMM_WORLD_SIZE", "PMIX_SIZE")

#: Message tag of the commands rank 0 sends to the waiting ranks.
COMMAND_TAG = 7301

#: Seconds a waiting rank sleeps between looks for a command (a blocking receive would spin a core).
POLL_S = 0.0005

_HANDLERS: dict[str, Callable[[Any], None]] = {}
_state: dict[str, Any] = {"comm": None, "released": False}


class CollectiveError(RuntimeError):
    """A collective operation failed on at least one rank; the message names each failing rank."""


def launched_size() -> int:
    """Number of ranks the MPI launcher started (1 when fdmm was not started by one)."""
    for name in SIZE_VARIABLES:
        value = os.environ.get(name, "").strip()
        if value.isdigit() and int(value) > 0:
            return int(value)
    return 1


def comm() -> Any:
    """``MPI.COMM_WORLD`` (mpi4py); imports mpi4py on first use.

    Raises
    ------
    RuntimeError
        mpi4py is not installed although a launcher started several ranks.
    """
    if _state["comm"] is None:
        try:
            from mpi4py import MPI
        except ImportError as exc:
            raise RuntimeError(
                f"fdmm was started with {launched_size()} MPI ranks but mpi4py is not installed ({exc}); "
                "install the MPI extra: pip install 'fdmm[mpi]' (Python >= 3.12, docs/scaling.md)") from exc
        _state["comm"] = MPI.COMM_WORLD
    return _state["comm"]


def size() -> int:
    """Number of MPI ranks of this run (1 for a serial run; mpi4py is not imported then)."""
    return 1 if launched_size() <= 1 else int(comm().Get_size())


def rank() -> int:
    """This process's MPI rank (0 for a serial run)."""
    return 0 if launched_size() <= 1 else int(comm().Get_rank())


def register(op: str, handler: Callable[[Any], None]) -> None:
    """Make :func:`serve` call ``handler(payload)`` for the command ``op`` (on ranks > 0)."""
    _HANDLERS[op] = handler


def command(op: str, payload: Any = None) -> None:
    """On rank 0: tell every other rank to run the handler of ``op`` (they then join its collectives)."""
    world = comm()
    for dest in range(1, world.Get_size()):
        world.send((op, payload), dest=dest, tag=COMMAND_TAG)


def agree(action: Callable[[], Any], expected: tuple[type[BaseException], ...] = ()) -> Any:
    """Run ``action`` on this rank, then agree with every rank on whether all succeeded.

    Every rank of a collective operation calls this with its part. An ``expected`` error is one that
    every rank detects at the same point, after the collective work (a solver's convergence test,
    a factorisation's failure code): each rank then reaches the final exchange, and all raise. Any
    other error may leave the other ranks inside a collective operation, so it aborts every rank
    with its message (:func:`abort`); in a serial run it propagates as it is.

    Returns
    -------
    The value of ``action``.

    Raises
    ------
    CollectiveError
        On every rank, when ``action`` raised an ``expected`` error on any rank; the message is that
        error's when every rank failed alike, else it lists each failing rank with its error.
    """
    world = comm()
    result, failure = None, None
    try:
        result = action()
    except expected as exc:
        failure = str(exc)
    except BaseException as exc:  # noqa: BLE001  (the other ranks may wait in a collective: end them all)
        if world.Get_size() == 1:
            raise
        abort(exc)
    every = world.allgather(failure)
    failures = [(r, f) for r, f in enumerate(every) if f is not None]
    if failures:
        if len(failures) == len(every) and len(set(every)) == 1:  # the usual case: one finding, seen by all
            raise CollectiveError(every[0] + (f" (on all {len(every)} ranks)" if len(every) > 1 else ""))
        raise CollectiveError("; ".join(f"rank {r}: {f}" for r, f in failures))
    return result


def _wait_for_command(world: Any) -> tuple[str, Any]:
    request = world.irecv(source=0, tag=COMMAND_TAG)
    while True:
        done, message = request.test()
        if done:
            return message
        time.sleep(POLL_S)


def serve() -> int:
    """On ranks > 0: run rank 0's commands until it releases this rank; returns the exit status 0.

    A :class:`CollectiveError` (already reported to rank 0) lets the rank wait for the next
    command; any other error aborts every rank with its message. The commands are those
    :func:`register`-ed (by :mod:`fdmm.linalg.petsc_ranks`, which :func:`run`'s ``prepare`` imports).
    """
    world = comm()
    while True:
        op, payload = _wait_for_command(world)
        if op == "stop":
            return 0
        try:
            handler = _HANDLERS.get(op)
            if handler is None:
                raise RuntimeError(f"unknown command {op!r} from rank 0; known: {sorted(_HANDLERS)}")
            handler(payload)
        except CollectiveError:
            continue
        except BaseException as exc:  # noqa: BLE001  (any failure here must end every rank, not hang them)
            abort(exc)


#: Seconds an aborting rank waits after printing its error, for the launcher to forward it.
ABORT_GRACE_S = 0.5


def abort(exc: BaseException) -> None:
    """Print ``fdmm (rank r): <error>`` (and the traceback with ``FDMM_DEBUG``) and abort every rank."""
    world = comm()
    message = f"fdmm (rank {world.Get_rank()} of {world.Get_size()}): error: {type(exc).__name__}: {exc}"
    if os.environ.get("FDMM_DEBUG"):
        traceback.print_exception(exc)
    print(message, file=sys.stderr, flush=True)
    # MPI_Abort makes the launcher kill every rank at once; MPICH's launcher then drops whatever
    # it has not yet forwarded from the ranks' pipes (the message above, seen lost in 1 run of 4).
    time.sleep(ABORT_GRACE_S)
    world.Abort(1)


def shutdown() -> None:
    """On rank 0 of an MPI run: release the waiting ranks (once); nothing in a serial run."""
    if launched_size() <= 1 or _state["released"] or rank() != 0:
        return
    _state["released"] = True
    command("stop")


def run(main: Callable[[], int], prepare: Callable[[], None] | None = None) -> int:
    """Run ``main`` as this rank should: rank 0 runs it, the others :func:`serve` until released.

    ``prepare`` runs first on every rank of an MPI run (the collective initialisation of the
    solver library, the registration of its commands: :func:`fdmm.linalg.petsc_ranks.initialise`).
    Returns ``main``'s exit status on rank 0 and 0 on the others. Rank 0 releases the other
    ranks however ``main`` ends; an exception escaping ``main`` on rank 0 aborts every rank after
    printing it, since a waiting rank may be inside a collective operation.
    """
    if launched_size() <= 1:
        return main()
    if prepare is not None:
        prepare()
    if rank() != 0:
        return serve()
    try:
        status = main()
    except SystemExit:  # argparse's --help and usage errors: nothing collective is under way
        shutdown()
        raise
    except BaseException as exc:  # noqa: BLE001  (see the docstring)
        abort(exc)
        raise  # pragma: no cover  (Abort does not return)
    shutdown()
    return status
