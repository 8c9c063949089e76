"""Run the DOLFINx Q2P-1 solver (:mod:`verification.fe.fenicsx_q2p1`) from the venv.

DOLFINx comes from Debian's ``python3-dolfinx-real`` (DOLFINx 0.5.2, built for
``/usr/bin/python3`` with numpy 1.24), which cannot be imported into the
project's virtualenv (numpy 2). :func:`solve` therefore writes the problem to a
temporary directory (JSON plus NPZ files), runs the script under the system
Python as a subprocess (optionally under ``mpirun``), reads the results back and
computes the error norms here, against :mod:`verification.analytic`, with the
same :func:`~verification.fe.meshes.quadrature_errors` the scikit-fem solver uses.

Environment variables
---------------------
``FDMM_FENICSX_PYTHON``
    Interpreter with DOLFINx 0.5 (default ``/usr/bin/python3``).
``FDMM_MPIRUN``
    MPI launcher for ``mpi_ranks > 1`` (default ``mpirun``).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

import fdmm
import fdmm.verification
from fdmm.verification.cases import get

from .meshes import case_mesh, fe_params, quadrature_errors

__all__ = ["FEniCSxError", "SCRIPT", "available", "python_executable", "solve"]

#: The solver script run under the system Python.
SCRIPT = Path(__file__).with_name("fenicsx_q2p1.py")

_REQUIRED_SERIES = "0.5."
_STDERR_TAIL = 40


class FEniCSxError(RuntimeError):
    """The DOLFINx subprocess failed, timed out or is unavailable."""


def python_executable() -> str:
    """The interpreter that runs the DOLFINx script.

    Returns
    -------
    str
        ``$FDMM_FENICSX_PYTHON`` or ``/usr/bin/python3``.
    """
    return os.environ.get("FDMM_FENICSX_PYTHON", "/usr/bin/python3")


def _child_env(ranks: int = 1) -> dict:
    """Environment for the system Python: nothing of the venv may leak in."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP",
                        "PYTHONUSERBASE", "__PYVENV_LAUNCHER__")}
    env["PYTHONNOUSERSITE"] = "1"
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    if ranks > 1:
        env.setdefault("OMP_NUM_THREADS", "1")
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        # Open MPI refuses to start as root unless told otherwise (CI runs as root)
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return env


def _tail(text: str, lines: int = _STDERR_TAIL) -> str:
    rows = [r for r in (text or "").splitlines() if not r.startswith("INFO:")]
    return "\n".join(rows[-lines:])


@lru_cache(maxsize=4)
def _probe(python: str, timeout: float) -> tuple[bool, str]:
    if not (os.path.isfile(python) and os.access(python, os.X_OK)):
        return False, f"{python} not found (install Debian's python3-dolfinx-real)"
    code = ("import dolfinx, dolfinx.fem.petsc, ufl, basix, petsc4py, mpi4py, numpy; "
            "print(dolfinx.__version__, numpy.__version__)")
    try:
        proc = subprocess.run([python, "-c", code], capture_output=True, text=True,
                              timeout=timeout, env=_child_env(), stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return False, f"{python} -c 'import dolfinx' timed out after {timeout:g} s"
    except OSError as exc:  # pragma: no cover - exotic
        return False, f"cannot run {python}: {exc}"
    if proc.returncode != 0:
        return False, (f"{python} cannot import dolfinx (install Debian's python3-dolfinx-real): "
                       f"{_tail(proc.stderr, 3)}")
    version = proc.stdout.split()[0] if proc.stdout.split() else "?"
    if not version.startswith(_REQUIRED_SERIES):
        return False, f"DOLFINx {version} found; the script is written for DOLFINx 0.5"
    return True, f"DOLFINx {version} (numpy {proc.stdout.split()[1]}) under {python}"


def available(timeout: float = 30.0) -> tuple[bool, str]:
    """Whether the system Python can run the DOLFINx solver.

    Parameters
    ----------
    timeout : float, optional
        Seconds allowed for ``python3 -c "import dolfinx"`` (cached per process).

    Returns
    -------
    (bool, str)
        Availability and a human-readable reason (the DOLFINx version when
        available, otherwise what is missing).
    """
    return _probe(python_executable(), float(timeout))


def _package_dirs() -> dict:
    """Folders of ``fdmm`` and ``fdmm.verification``, for the script's import of the case module."""
    return {"fdmm": str(Path(fdmm.__file__).parent), "fdmm.verification": str(Path(fdmm.verification.__file__).parent)}


def _as_points(points):
    if points is None:
        return None
    if isinstance(points, dict):
        px, py = points["x"], points["y"]
    elif isinstance(points, (tuple, list)) and len(points) == 2:
        px, py = points
    else:
        arr = np.asarray(points, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValueError("points must be (x, y), {'x':, 'y':} or an (N, 2) array")
        px, py = arr[:, 0], arr[:, 1]
    px, py = np.broadcast_arrays(np.asarray(px, dtype=float), np.asarray(py, dtype=float))
    return px, py


def _run(cmd, env, timeout):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:  # pragma: no cover - already gone
            pass
        out, err = proc.communicate()
        raise FEniCSxError(f"DOLFINx solver timed out after {timeout:g} s: {' '.join(cmd)}\n"
                           f"--- stderr (tail) ---\n{_tail(err)}") from None
    return proc.returncode, out, err


def solve(case: str, n: int, mpi_ranks: int = 1, points=None, conforming: bool = False,
          quad_degree: int = 6, error_degree: int = 10, timeout: float = 600.0,
          keep_dir: str | os.PathLike | None = None, **params) -> dict:
    """Solve a benchmark with the DOLFINx Q2 x DPC1 solver in a subprocess.

    Parameters
    ----------
    case : str
        ``"solcx"``, ``"solkz"`` or ``"solvi"``.
    n : int
        Cells per side (structured mesh; for ``solvi`` with ``conforming=True`` the
        resolution of :func:`~verification.fe.meshes.solvi_fitted_mesh`).
    mpi_ranks : int, optional
        Run under ``mpirun -n mpi_ranks`` when > 1.
    points : optional
        Where to evaluate the solution: ``(x, y)`` arrays, ``{"x": , "y": }`` or an
        ``(N, 2)`` array.
    conforming : bool, optional
        Interface-fitted mesh with cell-wise viscosity (see
        :func:`verification.fe.skfem_q2p1.solve`); the fitted SolVI mesh is sent to
        the script as an NPZ file.
    quad_degree, error_degree : int, optional
        Assembly and error quadrature degrees (same tensor Gauss rules as the
        scikit-fem solver).
    timeout : float, optional
        Seconds before the subprocess is killed (default 600).
    keep_dir : path, optional
        Write the exchange files there (kept) instead of a temporary directory.
    **params
        Case parameters (``eta_b``, ``B``, ``radius``, ...).

    Returns
    -------
    dict
        ``"case"``, ``"n"``, ``"conforming"``, ``"params"``, ``"mpi_ranks"``;
        ``"errors"`` (as :meth:`verification.fe.skfem_q2p1.FESolution.errors`);
        ``"points"`` (``{"x", "y", "vx", "vy", "p"}`` arrays in the shape of the
        requested points, NaN outside the mesh, pressure with zero domain mean)
        or ``None``; ``"quadrature"`` (the gathered quadrature data ``qx``,
        ``qy``, ``qw``, ``qvx``, ``qvy``, ``qp``, ``qeta``, ``qrho``); ``"ndofs"``,
        ``"ncells"``, ``"pressure_mean"``, ``"boundary_max"`` (max ``|v.n|`` at
        free-slip DOFs, max deviation from the data at Dirichlet DOFs),
        ``"div_l2"``; ``"timings"`` with the subprocess's own phases
        (``"import"``, ``"mesh"``, ``"setup"``, ``"jit"``, ``"solve"``,
        ``"postprocess"``, ``"write"``, ``"total"``) plus ``"wall"`` (the whole
        subprocess seen from here), ``"startup"`` (``wall - total``: interpreter
        and MPI start) and ``"transfer"`` (writing inputs and reading outputs
        here); ``"versions"``.

    Raises
    ------
    FEniCSxError
        If DOLFINx is unavailable, the subprocess fails (the message carries the
        tail of its stderr) or times out.
    """
    ok, reason = available()
    if not ok:
        raise FEniCSxError(f"DOLFINx solver unavailable: {reason}")
    fc = get(case)
    prm = fe_params(fc, **params)
    qm = case_mesh(fc, int(n), conforming=conforming, **prm)
    pts = _as_points(points)
    ranks = max(1, int(mpi_ranks))

    with _workdir(keep_dir) as work:
        t0 = time.perf_counter()
        _write_inputs(work, fc, prm, qm, pts, int(n), conforming, quad_degree, error_degree)
        t_in = time.perf_counter() - t0
        info, arrays, wall, t_out = _execute(work, ranks, float(timeout))
    timings = dict(info["timings"])
    timings["wall"] = wall
    timings["startup"] = max(0.0, wall - timings.get("total", 0.0))
    timings["transfer"] = t_in + t_out
    return _results(fc, prm, int(n), conforming, ranks, pts, info, arrays, timings)


def _write_inputs(work: Path, fc, prm: dict, qm, pts, n: int, conforming: bool, quad_degree: int,
                  error_degree: int) -> None:
    """The script's ``in.json`` and the NPZ files it names (mesh, Dirichlet data, points)."""
    cfg = {
        "case": fc.name, "params": prm, "n": n, "conforming": bool(conforming),
        "domain": list(fc.domain), "boundary": fc.boundary,
        "case_module": fc.fe.ufl_materials.__module__, "packages": _package_dirs(),
        "quad_degree": int(quad_degree), "error_degree": int(error_degree),
        "mesh_npz": None, "bc_npz": None, "points_npz": None,
        "output_json": str(work / "out.json"), "output_npz": str(work / "out.npz"),
    }
    if qm.structured is None:
        cfg["mesh_npz"] = str(work / "mesh.npz")
        np.savez(cfg["mesh_npz"], nodes=qm.nodes, cells=qm.cells)
    if fc.boundary == "exact_velocity":
        bn = qm.boundary_nodes(fc.domain)
        bx, by = qm.nodes[bn, 0], qm.nodes[bn, 1]
        ex = fc.exact(bx, by, **prm)
        cfg["bc_npz"] = str(work / "bc.npz")
        np.savez(cfg["bc_npz"], points=qm.nodes[bn], vx=ex["vx"], vy=ex["vy"])
    if pts is not None:
        cfg["points_npz"] = str(work / "points.npz")
        np.savez(cfg["points_npz"], x=pts[0].ravel(), y=pts[1].ravel())
    with open(work / "in.json", "w") as fh:
        json.dump(cfg, fh, indent=1)


@contextlib.contextmanager
def _workdir(keep_dir):
    """``keep_dir`` (created, kept) or a temporary directory removed afterwards."""
    if keep_dir is not None:
        work = Path(keep_dir)
        work.mkdir(parents=True, exist_ok=True)
        yield work
        return
    with tempfile.TemporaryDirectory(prefix="fdmm-fenicsx-") as tmp:
        yield Path(tmp)


def _execute(work: Path, ranks: int, timeout: float) -> tuple[dict, dict, float, float]:
    """Run the script on ``work/in.json``; its JSON summary, arrays, wall time and read time."""
    cmd = _command(work, ranks)
    t0 = time.perf_counter()
    rc, _out, err = _run(cmd, _child_env(ranks), timeout)
    wall = time.perf_counter() - t0
    if rc != 0 or not (work / "out.json").exists() or not (work / "out.npz").exists():
        raise FEniCSxError(f"DOLFINx solver failed (exit code {rc}): {' '.join(cmd)}\n"
                           f"--- stderr (tail) ---\n{_tail(err)}")
    t0 = time.perf_counter()
    with open(work / "out.json") as fh:
        info = json.load(fh)
    with np.load(work / "out.npz") as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    return info, arrays, wall, time.perf_counter() - t0


def _command(work: Path, ranks: int) -> list[str]:
    """The system Python running the script, under ``mpirun -n ranks`` when ``ranks > 1``."""
    cmd = [python_executable(), str(SCRIPT), str(work / "in.json")]
    if ranks > 1:
        launcher = os.environ.get("FDMM_MPIRUN", "mpirun")
        if shutil.which(launcher) is None:
            raise FEniCSxError(f"{launcher} not found: cannot run with {ranks} MPI ranks")
        cmd = [launcher, "-n", str(ranks)] + cmd
    return cmd


def _results(fc, prm: dict, n: int, conforming: bool, ranks: int, pts, info: dict, arrays: dict,
             timings: dict) -> dict:
    """The result dict of :func:`solve`: errors from the quadrature data, point values reshaped."""
    quad = {k: arrays[k] for k in ("qx", "qy", "qw", "qvx", "qvy", "qp", "qeta", "qrho")}
    errors = quadrature_errors(fc, quad["qx"], quad["qy"], quad["qw"], quad["qvx"], quad["qvy"],
                               quad["qp"], **prm)
    point_vals = None
    if pts is not None:
        shape = pts[0].shape
        point_vals = {"x": pts[0], "y": pts[1]}
        for k in ("vx", "vy", "p"):
            point_vals[k] = arrays[k].reshape(shape)
    return {
        "case": fc.name, "n": n, "conforming": bool(conforming), "params": prm,
        "mpi_ranks": ranks, "errors": errors, "points": point_vals, "quadrature": quad,
        "ndofs": info["ndofs"], "ncells": info["ncells"],
        "pressure_mean": info["pressure_mean"], "boundary_max": info["boundary_max"],
        "div_l2": info["div_l2"], "timings": timings, "versions": info["versions"],
    }
