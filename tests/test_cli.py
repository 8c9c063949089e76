"""The command line as a shell uses it."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fdmm import __version__
from fdmm.cli import main


def test_output_into_a_closed_pipe_ends_without_a_traceback():
    # ``fdmm run --list | head -1``: the reader stops after one line
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from fdmm.cli import main; sys.exit(main())",
                             "run", "--list"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
    first = proc.stdout.read(20)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert first
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"fdmm {__version__}" != "fdmm unknown"


@pytest.mark.parametrize("argv,words", [
    (["--steps", "-5"], "--steps must be a whole number >= 0, got -5"),
    (["--end-time", "nan Myr"], "time 'nan Myr' is not finite"),
    (["--end-time", "-1"], "--end-time must be a finite model time >= 0, got '-1'"),
    (["--end-time", "inf"], "--end-time must be a finite model time >= 0, got 'inf'"),
    (["--out", ""], "--out must name a folder"),
    (["--set", "output.directory=/tmp/elsewhere"], "output.directory: must be a path relative to where the run"),
    (["--set", "output.directory=../up"], "without '..'"),
])
def test_bad_run_arguments_are_refused(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "falling-block", *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())  # nothing written


def test_end_time_as_a_bare_number_is_model_time(tmp_path, capsys):
    # a nondimensional (Rayleigh-number) model takes its end time as a bare number
    small = ["domain.nx=9", "domain.ny=9", "markers.per_cell=4", "output.png=false", "output.paraview=false"]
    assert main(["run", "blankenbach-1a", *[f"--set={s}" for s in small], "--end-time", "0.001", "--quiet",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "end time 0.001 reached" in out


@pytest.mark.parametrize("where", ["file", "under-file"])
def test_an_unusable_output_folder_is_one_line(tmp_path, capsys, where):
    f = tmp_path / "plain.txt"
    f.write_text("x")
    out = f if where == "file" else f / "sub"
    assert main(["run", "falling-block", "--out", str(out), "--quiet"]) in (1, 2)
    err = capsys.readouterr().err
    assert err.startswith("fdmm: error: ") and str(f) in err and "Traceback" not in err
    with pytest.raises(OSError if where == "under-file" else ValueError):
        main(["--debug", "run", "falling-block", "--out", str(out), "--quiet"])


def _coarse_run(tmp_path):
    small = ["domain.nx=9", "domain.ny=9", "markers.per_cell=16", "output.png=false", "output.paraview=false",
             "output.checkpoint_every=2"]
    assert main(["run", "blankenbach-1a", *[f"--set={s}" for s in small], "--steps", "2", "--quiet",
                 "--out", str(tmp_path / "coarse")]) == 0
    return tmp_path / "coarse" / "checkpoint_000002.npz"


def test_refill_fills_a_finer_grid_once(tmp_path, capsys):
    """``--refill N`` fills every cell of the new grid to N markers before the first step; the model's own
    minimum (per_cell // 4 = 4) holds afterwards, so the count does not keep growing as with
    ``--set markers.min_per_cell=16``."""
    ck = _coarse_run(tmp_path)
    capsys.readouterr()
    assert main(["run", "--restart", str(ck), "--set", "domain.nx=17", "--set", "domain.ny=17", "--refill", "16",
                 "--steps", "1", "--quiet", "--out", str(tmp_path / "fine")]) == 0
    out = capsys.readouterr().out
    assert "filled to 16 a cell once; markers.min_per_cell = 4 from here on" in out
    import csv
    with open(tmp_path / "fine" / "diagnostics.csv") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    assert int(rows[-1]["markers"]) >= 16 * 16 * 16 - int(rows[-1]["markers_removed"])


@pytest.mark.parametrize("extra,words", [
    ([], "--refill 16: the restart is on the checkpoint's own grid"),
    (["--set", "domain.nx=17", "--refill", "0"], "--refill must be a whole number >= 1, got 0"),
])
def test_bad_refills_are_refused(tmp_path, capsys, extra, words):
    ck = _coarse_run(tmp_path)
    capsys.readouterr()
    argv = ["run", "--restart", str(ck), *extra, "--quiet", "--out", str(tmp_path / "next")]
    if not extra:
        argv += ["--refill", "16"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not (tmp_path / "next").exists()


def test_refill_without_a_restart_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "falling-block", "--refill", "16"]) == 2
    assert "--refill applies to a restart on another grid" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
