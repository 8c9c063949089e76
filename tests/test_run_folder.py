"""One run per output folder: a lock while it runs, and no silent mixing of two runs' files."""

from __future__ import annotations

import os

import pytest

from fdmm.cli import main
from fdmm.run_folder import LOCK_NAME, RunFolderError, claim

SMALL = ["domain.nx=9", "domain.ny=9", "markers.per_cell=4", "time.steps=2", "output.png=false"]


def _run(out, *extra, model="falling-block-1e27"):
    return main(["run", model, *[f"--set={s}" for s in SMALL], "--quiet", "--out", str(out), *extra])


def test_a_folder_with_another_runs_outputs_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(out) == 0
    before = sorted(p.name for p in out.iterdir())
    assert _run(out, model="falling-block") == 2
    err = capsys.readouterr().err
    assert "holds another run's outputs" in err and "--overwrite" in err and "--restart" in err
    assert sorted(p.name for p in out.iterdir()) == before  # nothing touched


def test_overwrite_replaces_the_old_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(out, "--set=time.steps=3", "--set=output.checkpoint_every=1") == 0
    assert (out / "checkpoint_000001.npz").exists()
    assert _run(out, "--overwrite", model="falling-block") == 0
    assert not (out / "checkpoint_000001.npz").exists()  # the older run's files are gone
    assert 'name = "falling-block"' in (out / "model.toml").read_text()


def test_a_restart_continues_in_its_own_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(out, "--set=time.end_time='1e9 Myr'") == 0
    assert main(["run", "--restart", str(out / "checkpoint_000002.npz"), "--steps", "1", "--quiet"]) == 0
    assert (out / "checkpoint_000003.npz").exists()
    elsewhere = tmp_path / "other"
    assert _run(elsewhere) == 0
    # into a folder holding another run's outputs: refused like a fresh run
    assert main(["run", "--restart", str(out / "checkpoint_000003.npz"), "--steps", "1", "--quiet",
                 "--out", str(elsewhere)]) == 2
    assert "holds another run's outputs" in capsys.readouterr().err


def test_a_folder_in_use_is_refused_with_the_holders_pid(tmp_path, capsys):
    out = tmp_path / "busy"
    lock = claim(out)  # as a running fdmm would hold it
    try:
        with pytest.raises(RunFolderError, match=rf"in use by another run \(pid {os.getpid()}\)"):
            claim(out)
        assert _run(out) == 2
        assert f"in use by another run (pid {os.getpid()})" in capsys.readouterr().err
    finally:
        lock.close()
    assert (out / LOCK_NAME).exists()
    claim(out).close()  # released with its holder
