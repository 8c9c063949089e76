"""The run loop of ``fdmm run``: steps, outputs, checkpoints, progress and clean interruption.

Output folder layout::

    OUT/model.toml                the effective model file (after --set overrides)
    OUT/diagnostics.csv           one row per step (fdmm.stepping.DIAGNOSTIC_COLUMNS; appended per step,
                                  rewritten atomically at each checkpoint); its first line gives the units
    OUT/nonlinear.csv             models that iterate (creep laws, plasticity): one row per nonlinear
                                  iterate of every step (NONLINEAR_COLUMNS: its method, step length,
                                  GMRES iterations and residuals), written like diagnostics.csv
    OUT/fields.pvd, markers.pvd   ParaView collections (open these; times in model time units, s in SI)
    OUT/fields_<step>.vti         grid fields: nodes as point data, centres as cell data
    OUT/markers_<step>.vtp        markers with their fields
    OUT/snapshot_<step>.png       density, log10 viscosity, velocity (+ markers; T if thermal)
    OUT/checkpoint_<step>.npz     restart files

A failed write (a full disk) ends the run with an :class:`OSError` naming the file; first a
checkpoint of the steps taken since the last one is tried (atomic too: if it does not fit,
the folder is left as it was). Every file is written atomically, except that
``diagnostics.csv`` grows by one appended line per step between its atomic rewrites
(rewriting it every step costs time quadratic in the run's length: 0.37 s for 7,600 rows,
against 0.2 ms for one appended line); a failed append is cut back, a killed one can leave
a partial last line, which a restart replaces (it rewrites the file from its checkpoint).
Ctrl-C finishes the step in progress, writes a checkpoint and returns; a second Ctrl-C
aborts at once. With ``time.steady_tolerance`` set the run also stops once the Nusselt
numbers and vrms have stopped changing
(:mod:`fdmm.steady`; column ``steady_change`` of ``diagnostics.csv``).
"""

from __future__ import annotations

import contextlib
import functools
import re
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdmm.checkpoint import CheckpointError, checkpoint_name, load_checkpoint, save_checkpoint
from fdmm.fields import written_arrays
from fdmm.config import load_model
from fdmm.io import atomic_file, write_text
from fdmm.output_writer import BackgroundWriter
from fdmm.output_units import (GRID_ARRAY_UNITS, MARKER_ARRAY_UNITS, NONLINEAR_UNITS, SURFACE_ARRAY_UNITS, metadata,
                               units_line)
from fdmm.output import (PVDCollection, append_csv_row, append_csv_rows, read_csv, write_csv, write_grid_vti,
                         write_markers_vtp, write_surface)
from fdmm.render_process import RenderProcess
from fdmm.run_folder import claim
from fdmm.snapshot_frame import SNAPSHOT_ARRAYS, snapshot_frame
from fdmm.steady import SteadyStateDetector
from fdmm.stepping import DIAGNOSTIC_COLUMNS, Model, StepResult


@dataclass
class RunSummary:
    """What a run did (``steady``: it stopped because a steady state was reached, :mod:`fdmm.steady`).

    ``reason`` says why the run stopped, in words (the step count, the end time, a steady
    state or an interrupt).
    """

    out: Path
    steps: int
    time: float
    interrupted: bool
    rows: list
    last_checkpoint: Path | None
    steady: bool = False
    reason: str = ""
    signal: int | None = None
    wall_s: float = 0.0
    """Seconds the run took (its steps, outputs and checkpoints)."""
    output_s: float = 0.0
    """Seconds of :attr:`wall_s` spent on outputs: preparing them and waiting for the background writer."""
    writer_s: float = 0.0
    """Seconds the background writer spent writing (:mod:`fdmm.output_writer`), mostly beside the steps."""


#: The columns of ``nonlinear.csv`` (:meth:`fdmm.nonlinear.PicardResult.history`, with the step).
NONLINEAR_COLUMNS = ["step", "iterate", "method", "step_length", "gmres", "residual", "absolute"]

#: Temporary files of the atomic writes (fdmm.io.atomic_path) of a run's outputs: ``.<name>.<8 chars><suffix>``.
_TEMPORARY = re.compile(r"^\.((fields|markers|snapshot|checkpoint)_\d+\.\w+|diagnostics\.csv|nonlinear\.csv|model\.toml|"
                        r"(fields|markers)\.pvd)\.[a-z0-9_]{8}(\.\w+)?$")


def _remove_stale_temporaries(out: Path) -> list[Path]:
    """Remove what a killed writer left of its temporary files in the output folder ``out``."""
    stale = [p for p in out.iterdir() if _TEMPORARY.match(p.name) and p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


class _Interrupt:
    """SIGINT and SIGTERM handler: the first signal asks the loop to stop after this step (a checkpoint
    follows), a second SIGINT aborts at once; ``signal`` records which one came (for the exit status)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested = False
        self.signal: int | None = None
        self._old: dict = {}

    def __enter__(self):
        for sig in self.SIGNALS:
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not in the main thread
                break
        return self

    def _handle(self, signum, frame):
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True
        self.signal = self.signal or signum

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


def output_fields(model: Model, result: StepResult, names=None) -> tuple[dict, dict]:
    """Node and centre fields written to ParaView and the snapshots (units: :mod:`fdmm.output_units`).

    ``p`` is the total pressure referenced to the top surface, ``p_dynamic`` the total minus the
    lithostatic pressure (:mod:`fdmm.pressure`); ``e_II`` and ``tau_II`` the second invariants of the
    strain rate and of the stress at the centres (:mod:`fdmm.invariants`; elastic models: of the markers'
    stress), with ``plastic_strain`` and ``yielding`` in plastic models (:mod:`fdmm.rheology`).
    ``names`` (a set of those array names; default all) limits the work to the arrays asked for: an
    output step pays only for what it writes or draws.
    """
    want = (lambda *keys: True) if names is None else (lambda *keys: any(k in names for k in keys))
    g, m, it = model.grid, model.markers, model.interpolator
    f = result.fields
    sol = result.solution
    nodes = {}
    if want("phase"):
        nodes["phase"] = it.to_grid(m, m.fields["phase"].astype(float), g, "nodes")
    if want("rho"):
        nodes["rho"] = it.to_grid(m, model.marker_properties()["density"], g, "nodes")
    nodes.update(eta_s=f.eta_s, log10_eta_s=np.log10(f.eta_s))
    if want("velocity"):
        nodes["velocity"] = np.stack(sol.velocity_at_nodes(), axis=-1)
    centres = {"eta_n": f.eta_n}
    if want("p", "p_dynamic"):
        p_total, p_lith = model.pressures(f, sol)
        centres.update(p=p_total, p_dynamic=p_total - p_lith)
    if want("e_II", "tau_II"):
        inv = model.invariants(sol, f)
        centres.update(e_II=inv.e_II_centres, tau_II=inv.tau_II_centres)
    if model.rheology is not None and want("plastic_strain", "yielding"):
        centres.update(model.rheology.output_fields(model))
    if model.thermal:
        centres["T"] = f.T_new
        centres["k"] = f.k
    return nodes, centres


class Runner:
    """Runs a model into an output folder.

    Parameters
    ----------
    model : Model
    out : path-like
        Output folder (created).
    rows : list, optional
        Diagnostics rows of the earlier part of a restarted run.
    collections : dict, optional
        ParaView collection entries of the earlier part of a restarted run.
    continuing : bool
        The folder's outputs are this run's own (a restart into its folder).
    overwrite : bool
        Remove another run's outputs from the folder instead of refusing it.
    nonlinear_rows : list, optional
        ``nonlinear.csv`` rows of the earlier part of a restarted run (rows after the model's step are dropped).

    Raises
    ------
    fdmm.run_folder.RunFolderError
        The folder is in use by a live run, or holds another run's outputs (:func:`fdmm.run_folder.claim`).
    """

    def __init__(self, model: Model, out, rows: list | None = None, collections: dict | None = None, *,
                 continuing: bool = False, overwrite: bool = False, nonlinear_rows: list | None = None):
        self.model = model
        self.out = Path(out)
        self._lock = claim(self.out, continuing=continuing, overwrite=overwrite)
        self.rows = list(rows or [])
        #: The rows of ``nonlinear.csv`` so far (models that iterate; a restart: those up to its checkpoint).
        self.nonlinear_rows = [r for r in (nonlinear_rows or []) if int(r["step"]) <= model.step]
        self._history: list = []  # the rows of the step just taken, for nonlinear.csv
        # One unit system in every output: the model's own (SI: coordinates in m, time stamps in s).
        self.si = model.config.units.si
        self.pvd = {name: PVDCollection(self.out / f"{name}.pvd") for name in ("fields", "markers", "surface")}
        for name, entries in (collections or {}).items():
            if name in self.pvd:
                self.pvd[name].entries = [tuple(e) for e in entries]
                self.pvd[name].truncate(model.time)
        self.steady = SteadyStateDetector.from_config(model.config.time)
        if self.steady is not None:
            self.steady.prime(self.rows)
        #: What :meth:`from_checkpoint` added and removed when the grid changed (a PopulationReport), else None.
        self.regrid_report = None
        self._saved_step = model.step  # the state a checkpoint or the model file already holds
        self._checkpoint_failed = False  # a checkpoint write failed: not retried (_checkpoint_after_failed_write)
        self._unrecorded: dict | None = None
        self._renderer = RenderProcess()  # the snapshots' drawing process, started by the writer thread
        self._writer = BackgroundWriter()
        self._output_s = 0.0  # this run()'s seconds on outputs in the calling thread (RunSummary.output_s)
        try:
            _remove_stale_temporaries(self.out)
            write_text(self.out / "model.toml", model.config.to_toml())
        except BaseException:  # a full disk: the folder is not this run's after all
            self._lock.close()
            raise

    @classmethod
    def from_checkpoint(cls, path, out=None, overrides=None, *, refill_to: int | None = None,
                        history: bool = True, overwrite: bool = False) -> "Runner":
        """Continue the run saved in checkpoint ``path`` (in its folder unless ``out`` is given).

        ``overrides`` (``"key=value"`` strings) change the model on the way; a changed
        ``[domain]`` (e.g. a finer grid) continues with the checkpoint's markers, refilled
        by population control before the first step to ``refill_to`` markers per cell
        (default ``markers.min_per_cell``); ``regrid_report`` then holds what was added.
        ``history=False`` starts the diagnostics and ParaView collections afresh (a new
        resolution's own table), keeping the checkpoint's step and time.
        """
        state = load_checkpoint(path)
        saved = load_model(state.config_toml)
        cfg = load_model(state.config_toml, overrides=overrides) if overrides else saved
        model = Model(cfg, markers=state.markers, rng_state=state.rng_state)
        model.step, model.time = state.step, state.time
        regrid = cfg.domain != saved.domain
        for name in ("pressure", "strain_rate", "strain_rate_xx", "strain_rate_xy"):
            # absent or regridded: the lithostatic pressure, e_ref, no flow
            value = getattr(state, name)
            if value is None or regrid:
                continue
            if value.shape != model.grid.shape("centres"):
                raise CheckpointError(f"checkpoint {str(path)!r} is damaged: its {name.replace('_', ' ')} has "
                                      f"shape {value.shape}, its grid has {model.grid.shape('centres')} cells")
            setattr(model, name, value)
        if state.surface is not None and model.free_surface is not None:
            model.free_surface.restore(**state.surface)
        report = model.refill_markers(refill_to) if regrid else None
        out = Path(out) if out is not None else Path(path).parent
        own = out.resolve() == Path(path).resolve().parent
        collections = state.collections
        if state.collection_time_scale is None:  # an older checkpoint: time stamps in the display unit
            scale = saved.units.time_scale if saved.units.si else 1.0
            collections = {k: [(t * scale, f) for t, f in v] for k, v in collections.items()}
        earlier = Path(path).parent / "nonlinear.csv"  # not in the checkpoint: read from the run's own folder
        nonlinear_rows = read_csv(earlier) if history and model.iterates and earlier.is_file() else None
        runner = cls(model, out, state.rows if history else None, collections if history else None,
                     continuing=own, overwrite=overwrite, nonlinear_rows=nonlinear_rows)
        if regrid:
            runner.regrid_report = report
            # the steady-state test starts afresh on the new grid (earlier rows are another resolution)
            runner.steady = SteadyStateDetector.from_config(cfg.time)
        return runner

    # --------------------------------------------------------------- outputs
    def _write_markers(self) -> None:
        m = self.model
        path, t = self.out / f"markers_{m.step:06d}.vtp", m.time
        fields = {k: np.array(v) for k, v in {"id": m.markers.ids, **m.markers.fields}.items()}
        x, y, meta = np.array(m.markers.x), np.array(m.markers.y), metadata(fields, MARKER_ARRAY_UNITS, self.si)

        def job():
            write_markers_vtp(path, x, y, fields, metadata=meta)
            self.pvd["markers"].add(t, path)

        self._writer.submit(job)

    def _write_surface(self) -> None:
        """The free surface at the current state (models with ``[free_surface]``): CSV and ParaView."""
        fs = self.model.free_surface
        if fs is None:
            return
        s, m = fs.surface, self.model
        args = (self.out, m.step, np.array(s.x), np.array(s.height), np.array(s.topography), m.time,
                m.config.output.paraview, metadata(["height", "topography"], SURFACE_ARRAY_UNITS, self.si))

        def job():
            vtp = write_surface(*args)
            if vtp is not None:
                self.pvd["surface"].add(args[5], vtp)

        self._writer.submit(job)

    def _write_fields(self, result: StepResult, step: int, t: float) -> None:
        m = self.model
        cfg = m.config.output
        keep = written_arrays(cfg.fields) if cfg.paraview else set()  # [output] fields
        nodes, centres = output_fields(m, result, keep | SNAPSHOT_ARRAYS if cfg.png else keep)
        node_fields = {k: np.array(v) for k, v in nodes.items() if k in keep}
        cell_fields = {k: np.array(v) for k, v in centres.items() if k in keep}
        meta = metadata([*node_fields, *cell_fields], GRID_ARRAY_UNITS, self.si)

        def job():
            path = self.out / f"fields_{step:06d}.vti"
            write_grid_vti(path, m.grid, node_fields, cell_fields, metadata=meta)
            self.pvd["fields"].add(t, path)

        if cfg.paraview:
            self._writer.submit(job)
        if cfg.png:
            frame = snapshot_frame(m, nodes, centres, t, max_markers=cfg.markers_in_png)  # copies
            self._writer.submit(functools.partial(self._draw, self.out / f"snapshot_{step:06d}.png", frame))

    def _draw(self, path: Path, frame) -> None:
        """One snapshot (writer thread): drawn by the renderer process (:mod:`fdmm.render_process`), written here."""
        data = self._renderer.png(frame)
        with atomic_file(path) as fh:
            fh.write(data)

    def _write_diagnostics(self) -> None:
        write_csv(self.out / "diagnostics.csv", self.rows, DIAGNOSTIC_COLUMNS, units_line(DIAGNOSTIC_COLUMNS, self.si))
        if self.model.iterates:
            write_csv(self.out / "nonlinear.csv", self.nonlinear_rows, NONLINEAR_COLUMNS,
                      units_line(NONLINEAR_COLUMNS, self.si, NONLINEAR_UNITS))

    def checkpoint(self) -> Path:
        """Write ``checkpoint_<step>.npz`` now (and ``diagnostics.csv`` in full, atomically), once the
        outputs queued before it are on disk (it lists them)."""
        c = time.perf_counter()
        self._writer.wait()
        self._output_s += time.perf_counter() - c
        self._write_diagnostics()
        return self._save_checkpoint()

    def _save_checkpoint(self) -> Path:
        """``checkpoint_<step>.npz`` alone."""
        path = self.out / checkpoint_name(self.model.step)
        try:
            save_checkpoint(path, self.model, self.rows,
                            {k: [list(e) for e in v.entries] for k, v in self.pvd.items()})
        except OSError:
            self._checkpoint_failed = True
            raise
        self._saved_step, self._checkpoint_failed = self.model.step, False
        self.model.reset_solver_analysis()
        return path

    def _checkpoint_after_failed_write(self) -> Path | None:
        """After an output write failed (a full disk), a checkpoint of the steps taken since the last one, if it fits.

        It cannot make things worse: the checkpoint is written atomically (one that does not
        fit leaves the folder as it was, and its error is dropped: the failed write's is the one
        reported), and it is not tried when the failed write was a checkpoint, when no step was
        taken since the last one, or when the rows do not describe the model's state.
        """
        m, rows = self.model, self.rows
        if self._checkpoint_failed or m.step == self._saved_step:
            return None
        pending = self._unrecorded  # the row of a step whose field write failed
        if pending is not None and pending.get("step") == m.step and (not rows or rows[-1].get("step") != m.step):
            rows.append(pending)
            if m.iterates and self._history and self._history[0]["step"] == m.step:
                self.nonlinear_rows.extend(self._history)
        if rows and rows[-1].get("step") != m.step:
            return None
        try:
            path = self._save_checkpoint()  # first: it holds the rows too (a restart rewrites diagnostics.csv)
        except OSError:
            return None
        with contextlib.suppress(OSError):
            self._write_diagnostics()
        return path

    # ------------------------------------------------------------------ loop
    def run(self, steps: int | None = None, end_time: float | None = None, quiet: bool = False,
            progress: bool | None = None) -> RunSummary:
        """Run until the model's end (``time.steps`` / ``time.end_time``), or for ``steps`` more steps.

        Parameters
        ----------
        steps : int, optional
            Take this many steps now, from where the model stands (a restart continues for
            ``steps`` more), in place of the model's ``time.steps``; ``end_time`` still applies.
        end_time : float, optional
            Overrides the model's ``time.end_time``.
        quiet : bool
            No progress bar.
        progress : bool, optional
            Force the progress bar on or off (default: on when stderr is a terminal).
        """
        m = self.model
        tc = m.config.time
        end_time = tc.end_time if end_time is None else end_time
        if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 0):
            raise ValueError(f"steps must be a whole number >= 0, got {steps!r}")
        total = tc.steps if steps is None else m.step + steps
        if total is None and end_time is None:
            raise ValueError("the run has no end: give time.steps or time.end_time (or --steps / --end-time)")
        if self._lock is None:  # a second run() of this runner: its folder, its outputs
            self._lock = claim(self.out, continuing=True)
        start, self._output_s, busy = time.perf_counter(), 0.0, self._writer.busy_s
        if m.config.output.png:  # its libraries load on the writer's core while the first steps compute
            self._writer.submit(self._renderer.start, light=True)
        try:
            summary = self._loop(total, steps, end_time, quiet, progress)
        except OSError:  # a failed write (a full disk): save what can be saved, then report the write's error
            self._writer.close()  # the writes queued before the failure end first (theirs was raised, or none)
            self._writer.discard()
            self._checkpoint_after_failed_write()
            raise
        finally:
            self._writer.close()
            self._renderer.close()
            self._lock.close()
            self._lock = None
        summary.wall_s, summary.output_s = time.perf_counter() - start, self._output_s
        summary.writer_s = self._writer.busy_s - busy
        return summary

    def _loop(self, total: int | None, steps: int | None, end_time: float | None, quiet: bool,
              progress: bool | None) -> RunSummary:
        """The steps of :meth:`run`, in the folder this runner holds."""
        m = self.model
        ocfg = m.config.output
        bar = self._progress_bar(total, quiet, progress)
        interrupted = steady = False
        # The rows so far, atomically (a restart drops any rows written after its checkpoint);
        # then one appended line per step, and an atomic rewrite at every checkpoint.
        self._write_diagnostics()
        with _Interrupt() as stop:  # also over the final writes: a signal then still ends in a checkpoint
            while (total is None or m.step < total) and (end_time is None or m.time < end_time * (1 - 1e-12)):
                try:
                    row = self._step(end_time)
                except RuntimeError as exc:  # a failed solve; the model still holds the state before the step
                    raise self._failed_step(exc) from exc
                if self.steady is not None:
                    steady = self.steady.update(row)
                    row["steady_change"] = self.steady.change
                self.rows.append(row)
                # through the writer, after the step's outputs: one thread writes, in the order of the run,
                # so the first write that fails is the one reported
                self._writer.submit(functools.partial(append_csv_row, self.out / "diagnostics.csv", dict(row),
                                                      DIAGNOSTIC_COLUMNS), light=True)
                if self.model.iterates:
                    self.nonlinear_rows.extend(self._history)
                    self._writer.submit(functools.partial(append_csv_rows, self.out / "nonlinear.csv",
                                                          list(self._history), NONLINEAR_COLUMNS), light=True)
                if ocfg.checkpoint_every and m.step % ocfg.checkpoint_every == 0:
                    self.checkpoint()
                if bar is not None:
                    bar.update(1)
                    scale = m.config.units.time_scale if m.config.units.si else 1.0
                    bar.set_postfix_str(f"t={m.time / scale:.4g} {m.config.units.time if m.config.units.si else ''}"
                                        f" dt={row['dt'] / scale:.3g}")
                interrupted = stop.requested
                if interrupted or steady:
                    break
            if getattr(self, "_last_output", None) != m.step:
                # The final state: one more Stokes solve for its fields, outputs labelled with the final time.
                c = time.perf_counter()
                if ocfg.paraview:
                    self._write_markers()
                self._write_surface()
                if ocfg.paraview or ocfg.png:  # no grid outputs: no solve for them
                    self._write_fields(m.snapshot(), m.step, m.time)
                self._output_s += time.perf_counter() - c
                self._last_output = m.step
            last_ck = self.checkpoint()
            interrupted = interrupted or stop.requested
        if bar is not None:
            bar.close()
        reason = self._stop_reason(interrupted, steady, total, steps, end_time, stop.signal)
        return RunSummary(self.out, m.step, m.time, interrupted, self.rows, last_ck, steady, reason, stop.signal)

    def _failed_step(self, exc: RuntimeError) -> RuntimeError:
        """The error of a step whose solve failed, after checkpointing the state before it.

        A failure inside :meth:`Model.advance` leaves the markers, the time and the random state as
        they were at the step's start, so that state is written (unless it is the run's first step,
        or the last checkpoint already holds it) and the message says where, for a restart with
        changed settings (``--restart CHECKPOINT --set ...``).
        """
        step = self.model.step
        if step == self._saved_step:  # nothing taken since the start or the last checkpoint
            said = str(exc) if str(exc).startswith(f"step {step + 1}:") else f"{exc} (step {step + 1})"
        else:
            path = self.checkpoint()
            said = (f"{exc} (step {step + 1}; the state before it is in {path}: "
                    f"fdmm run --restart {path} --set ... continues from it)")
        try:
            return type(exc)(said)
        except TypeError:  # an error type with another signature
            return RuntimeError(said)

    def _step(self, end_time: float | None) -> dict:
        """One step with the outputs due at its start; its diagnostics row (with ``t_output``)."""
        m = self.model
        step0, t0 = m.step, m.time
        write_now = step0 % max(int(m.config.output.every), 1) == 0  # outputs show the state at the step's start
        c = time.perf_counter()
        if write_now:  # the outputs before the last ones are on disk now (or their error is raised here)
            self._writer.start_batch()
        if write_now and m.config.output.paraview:
            self._write_markers()
        if write_now:
            self._write_surface()
        t_out = time.perf_counter() - c
        result = m.advance(end_time)
        # This step's rows only: a step without iterations must not repeat the last one's.
        self._history = [{"step": m.step, **h} for h in result.nonlinear.history()] \
            if m.iterates and result.nonlinear is not None else []
        c = time.perf_counter()
        if write_now:
            try:
                self._write_fields(result, step0, t0)
            except OSError:
                self._unrecorded = result.row  # the step is taken: a checkpoint after the failure keeps its row
                raise
            self._last_output = step0
        result.row["t_output"] = t_out + time.perf_counter() - c
        self._output_s += result.row["t_output"]
        return result.row

    def _progress_bar(self, total: int | None, quiet: bool, progress: bool | None):
        """A tqdm bar on stderr (when it is a terminal, unless ``quiet``; ``progress`` forces it), or None."""
        if quiet or not (sys.stderr.isatty() if progress is None else progress):
            return None
        from tqdm import tqdm

        return tqdm(total=(total - self.model.step) if total is not None else None, unit="step",
                    dynamic_ncols=True, file=sys.stderr)

    def _stop_reason(self, interrupted: bool, steady: bool, total: int | None, steps: int | None,
                     end_time: float | None, signum: int | None = None) -> str:
        """Why the loop ended, in words, for the summary line."""
        m = self.model
        if interrupted:
            name = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
            return f"interrupted ({name}): a checkpoint was written"
        if steady:
            return f"steady state reached (time.steady_tolerance): {self.steady.report()}"
        if total is not None and m.step >= total:
            return f"{steps} step(s) as asked (--steps)" if steps is not None else f"time.steps = {total} reached"
        units = m.config.units
        scale, unit = (units.time_scale, f" {units.time}") if units.si else (1.0, "")
        return f"end time {end_time / scale:.6g}{unit} reached"

