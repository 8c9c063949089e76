"""The time loop: restarts repeat bit for bit, Ctrl-C checkpoints, outputs are complete and atomic."""

import multiprocessing as mp
import re
import os
import signal
import time

import numpy as np
import pytest

from fdmm.checkpoint import load_checkpoint
from fdmm.cli import main
from fdmm.config import load_model
from fdmm.io import atomic_path, write_text
from fdmm.output import read_csv
from fdmm.runner import Runner
from fdmm.stepping import Model

SMALL = ["domain.nx=21", "domain.ny=21", "markers.per_cell=9", "markers.layout=random", "output.every=2"]


def _cfg(extra=()):
    return load_model("falling-block-1e27", overrides=SMALL + list(extra))


def _by_id(markers):
    o = np.argsort(markers.ids)
    return markers.ids[o], markers.x[o], markers.y[o]


TIMING = {"t_properties", "t_to_grid", "t_solve", "t_energy", "t_to_markers", "t_advect", "t_population", "t_output"}


def test_restart_is_bit_for_bit(tmp_path):
    n = 3
    # Tight population limits so markers are added and removed (exercising the saved RNG state);
    # checkpoints every n steps in both runs (each checkpoint restarts the solver analysis).
    extra = ["markers.min_per_cell=8", "markers.max_per_cell=10", f"output.checkpoint_every={n}"]
    one = Runner(Model(_cfg(extra)), tmp_path / "one").run(steps=2 * n, quiet=True)
    first = Runner(Model(_cfg(extra)), tmp_path / "two").run(steps=n, quiet=True)
    assert first.last_checkpoint.name == f"checkpoint_{n:06d}.npz"
    second = Runner.from_checkpoint(first.last_checkpoint).run(steps=n, quiet=True)
    assert second.steps == 2 * n
    a = load_checkpoint(one.last_checkpoint)
    b = load_checkpoint(second.last_checkpoint)
    ia, xa, ya = _by_id(a.markers)
    ib, xb, yb = _by_id(b.markers)
    np.testing.assert_array_equal(ia, ib)
    np.testing.assert_array_equal(xa, xb)  # bit for bit
    np.testing.assert_array_equal(ya, yb)
    assert sum(r["markers_added"] + r["markers_removed"] for r in one.rows) > 0
    for ra, rb in zip(one.rows, second.rows, strict=True):
        assert {k: v for k, v in ra.items() if k not in TIMING} == {k: v for k, v in rb.items() if k not in TIMING}
    # diagnostics.csv of the restarted folder has all 2n rows
    assert len(read_csv(tmp_path / "two" / "diagnostics.csv")) == 2 * n


def test_restart_on_a_finer_grid(tmp_path):
    # The markers carry the state, so a checkpoint continues on another grid; raising min_per_cell
    # refills the finer cells (new markers copy the nearest marker's fields).
    coarse = _cfg(["output.checkpoint_every=2", "output.every=100"])
    first = Runner(Model(coarse), tmp_path / "coarse").run(steps=2, quiet=True)
    fine = Runner.from_checkpoint(first.last_checkpoint, tmp_path / "fine",
                                  ["domain.nx=41", "domain.ny=41", "markers.min_per_cell=9"])
    assert fine.model.grid.nx == 41 and fine.model.step == 2
    assert fine.regrid_report.added > 0 and len(fine.model.markers) >= 40 * 40 * 9  # refilled before step 3
    n_before = len(load_checkpoint(first.last_checkpoint).markers)
    phases = set(np.unique(fine.model.markers.fields["phase"]))
    summary = fine.run(steps=2, quiet=True)
    assert summary.steps == 4 and len(summary.rows) == 4
    m = fine.model.markers
    assert len(m) >= 40 * 40 * 9 > n_before  # every fine cell holds at least 9 markers
    ix, iy = fine.model.grid.cell_of(m.x, m.y)
    assert np.bincount(iy * 40 + ix, minlength=1600).min() >= 9
    assert set(np.unique(m.fields["phase"])) == phases  # copies, no new values
    assert summary.rows[-1]["stokes_residual"] < 1e-8
    # the same checkpoint on its own grid is continued as it is
    assert Runner.from_checkpoint(first.last_checkpoint, tmp_path / "same").regrid_report is None


def test_diagnostics_appended_per_step_equal_a_full_rewrite(tmp_path):
    from fdmm.output import write_csv
    from fdmm.output_units import units_line
    from fdmm.stepping import DIAGNOSTIC_COLUMNS

    runner = Runner(Model(_cfg(["output.checkpoint_every=2", "output.every=100"])), tmp_path / "a")
    summary = runner.run(steps=3, quiet=True)
    write_csv(tmp_path / "full.csv", summary.rows, DIAGNOSTIC_COLUMNS, units_line(DIAGNOSTIC_COLUMNS, True))
    assert (tmp_path / "a" / "diagnostics.csv").read_bytes() == (tmp_path / "full.csv").read_bytes()
    # A line appended after the checkpoint (a crash mid-run) is dropped when the run restarts from it.
    ck = tmp_path / "a" / "checkpoint_000002.npz"
    with open(tmp_path / "a" / "diagnostics.csv", "a") as fh:
        fh.write("3,partial")
    again = Runner.from_checkpoint(ck)
    again.run(steps=1, quiet=True)
    rows = read_csv(tmp_path / "a" / "diagnostics.csv")
    assert [int(r["step"]) for r in rows] == [1, 2, 3]
    first = read_csv(tmp_path / "full.csv")[2]
    assert {k: v for k, v in rows[2].items() if k not in TIMING} == {k: v for k, v in first.items() if k not in TIMING}


def test_ctrl_c_writes_checkpoint_and_stops(tmp_path, monkeypatch):
    model = Model(_cfg())
    original = model.advance
    calls = []

    def advance(*a, **k):
        r = original(*a, **k)
        calls.append(1)
        if len(calls) == 2:
            signal.raise_signal(signal.SIGINT)  # as if the user pressed Ctrl-C during step 2
        return r

    monkeypatch.setattr(model, "advance", advance)
    summary = Runner(model, tmp_path).run(steps=10, quiet=True)
    assert summary.interrupted and summary.steps == 2
    assert (tmp_path / "checkpoint_000002.npz").exists()
    assert load_checkpoint(tmp_path / "checkpoint_000002.npz").step == 2


def test_outputs_written(tmp_path, capsys):
    assert main(["run", "falling-block", "--out", str(tmp_path), "--steps", "3", "--quiet"] +
                [a for s in SMALL for a in ("--set", s)]) == 0
    assert "finished at step 3" in capsys.readouterr().out
    for name in ("fields.pvd", "markers.pvd", "diagnostics.csv", "model.toml", "fields_000000.vti",
                 "fields_000002.vti", "markers_000002.vtp", "snapshot_000000.png", "checkpoint_000003.npz"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = read_csv(tmp_path / "diagnostics.csv")
    assert [int(r["step"]) for r in rows] == [1, 2, 3]
    assert all(float(r["dt"]) > 0 and float(r["vrms"]) > 0 for r in rows)
    pvd = (tmp_path / "fields.pvd").read_text()
    assert 'file="fields_000000.vti"' in pvd and 'file="fields_000002.vti"' in pvd
    import pyvista as pv

    grid = pv.read(tmp_path / "fields_000002.vti")
    assert grid.dimensions == (21, 21, 1)
    assert {"rho", "eta_s", "velocity"} <= set(grid.point_data.keys()) and "p" in grid.cell_data.keys()
    # The effective model file is itself a valid model with the overrides applied.
    assert load_model(str(tmp_path / "model.toml")).domain.nx == 21


def test_run_list_and_bad_model(capsys, tmp_path):
    assert main(["run", "--list"]) == 0
    assert "falling-block-1e27" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text('[domain]\nnx = 2\n')
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "domain" in err and "Traceback" not in err


def _slow_writer(path, started):
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write("partial " * 1000)
            fh.flush()
            started.set()
            time.sleep(30)  # killed here


def test_killed_write_leaves_previous_file_intact(tmp_path):
    target = tmp_path / "diagnostics.csv"
    write_text(target, "step,time\n1,0.5\n")
    ctx = mp.get_context("fork")
    started = ctx.Event()
    p = ctx.Process(target=_slow_writer, args=(target, started))
    p.start()
    assert started.wait(20)
    os.kill(p.pid, signal.SIGKILL)
    p.join()
    assert target.read_text() == "step,time\n1,0.5\n"


def test_failed_write_cleans_up(tmp_path):
    target = tmp_path / "f.txt"
    write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("new but broken")
            raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_steps_on_a_restart_are_more_steps(tmp_path, capsys):
    # The README's example: a restart with --steps N continues for N more steps, past the model's time.steps.
    out = tmp_path / "run"
    assert main(["run", "falling-block-1e27", *[f"--set={s}" for s in SMALL], "--set=time.steps=2",
                 "--set=output.png=false", "--set=output.paraview=false", "--quiet", "--out", str(out)]) == 0
    assert "time.steps = 2 reached" in capsys.readouterr().out
    assert main(["run", "--restart", str(out / "checkpoint_000002.npz"), "--steps", "3", "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "finished at step 5" in said and "3 step(s) as asked (--steps)" in said
    assert [int(r["step"]) for r in read_csv(out / "diagnostics.csv")] == [1, 2, 3, 4, 5]
    assert main(["run", "--restart", str(out / "checkpoint_000005.npz"), "--steps", "-5"]) == 2
    assert "--steps must be a whole number >= 0, got -5" in capsys.readouterr().err


def test_end_time_is_named_as_the_reason(small_config, tmp_path):
    cfg = small_config("falling-block-1e27", ["time.end_time='3 Myr'", "time.steps=1000", "output.png=false",
                                              "output.paraview=false"])
    summary = Runner(Model(cfg), tmp_path).run(quiet=True)
    assert summary.reason == "end time 3 Myr reached"
    assert summary.time == pytest.approx(3e6 * 365.25 * 86400, rel=1e-12)


def test_stale_temporary_files_are_removed_when_a_run_starts(small_config, tmp_path):
    stale = [tmp_path / ".snapshot_000010.png.k2j4_9xq.png", tmp_path / ".checkpoint_000020.npz.abcdefgh.npz",
             tmp_path / ".diagnostics.csv.0a1b2c3d.csv"]
    keep = [tmp_path / ".keep", tmp_path / "notes.txt"]
    for p in stale + keep:
        p.write_text("x")
    Runner(Model(small_config("falling-block-1e27")), tmp_path)
    assert not any(p.exists() for p in stale)
    assert all(p.exists() for p in keep)


def test_output_fields_choose_what_paraview_files_hold(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "falling-block", *[f"--set={s}" for s in SMALL], "--set=time.steps=1",
                 "--set=output.png=false", "--set=output.fields=['p', 'vx']", "--quiet", "--out", str(out)]) == 0
    text = (out / "fields_000000.vti").read_text(errors="replace")
    names = set(re.findall(r'Name="([^"]+)"', text))
    assert {"p", "velocity"} <= names and not names & {"rho", "phase", "eta_s", "log10_eta_s", "eta_n"}, names


@pytest.mark.parametrize("outputs,solves", [(["output.png=false", "output.paraview=false"], 0),
                                            (["output.png=false"], 1)])
def test_the_final_state_is_solved_for_only_when_grid_outputs_show_it(small_config, tmp_path, monkeypatch, outputs,
                                                                       solves):
    calls = []
    snapshot = Model.snapshot
    monkeypatch.setattr(Model, "snapshot", lambda self: calls.append(self.step) or snapshot(self))
    cfg = small_config("falling-block", ["output.every=2", *outputs])
    summary = Runner(Model(cfg), tmp_path).run(steps=3, quiet=True)
    assert summary.steps == 3 and calls == [3] * solves  # the outputs of steps 0 and 2 come from the steps
    assert (tmp_path / "fields_000003.vti").exists() == bool(solves)
