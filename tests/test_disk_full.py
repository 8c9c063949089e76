"""A full disk and a SIGKILL while a run writes: one line naming the path, nothing half-written, the checkpoint kept.

The fault is injected at fdmm.io's lowest write layer (``reliability.faults.Disk``: ENOSPC
after N bytes of the chosen file), for each writer and for whole runs; where the machine
lets this process mount a small tmpfs (root, or an unprivileged user namespace), a real full
file system is filled as well. The table rows (``tests/reliability/faults.py``) cover one
fault of each kind through the command line; these tests sweep the byte counts.
"""

from __future__ import annotations

import errno
import json
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fdmm import io as fio
from fdmm.checkpoint import load_checkpoint, save_checkpoint
from fdmm.cli import main
from fdmm.grid import Grid
from fdmm.output import PVDCollection, append_csv_row, read_csv, write_csv, write_grid_vti, write_markers_vtp
from fdmm.stepping import Model
from reliability.faults import Disk, _vtk_whole, check_folder, killed_during

SMALL = ["--set=domain.nx=11", "--set=domain.ny=11", "--set=markers.per_cell=4", "--set=output.every=1",
         "--set=output.png=false", "--quiet"]


def _no_space(err: pytest.ExceptionInfo, path: Path) -> None:
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(path), err.value


def _only(folder: Path, *names: str) -> None:
    assert sorted(p.name for p in folder.iterdir()) == sorted(names)


@pytest.mark.parametrize("after", [0, 1, 4095, fio.BUFFER + 7])
def test_atomic_file_on_a_full_disk_keeps_the_old_file(tmp_path, after):
    target = tmp_path / "f.bin"
    fio.write_bytes(target, b"old")
    with Disk("f.bin", after=after).installed() as disk, pytest.raises(OSError) as err:
        fio.write_bytes(target, b"x" * (2 * fio.BUFFER))
    assert disk.hits == ["f.bin"]
    _no_space(err, target)
    assert target.read_bytes() == b"old"
    _only(tmp_path, "f.bin")


@pytest.mark.parametrize("after", [0, 5, 27])  # the line is 28 bytes
def test_a_failed_append_is_cut_back(tmp_path, after):
    target = tmp_path / "diagnostics.csv"
    fio.write_text(target, "step\n1\n")
    with Disk("diagnostics.csv", after=after).installed(), pytest.raises(OSError) as err:
        fio.append_text(target, "2,0.5,a long line of numbers\n")
    _no_space(err, target)
    assert target.read_text() == "step\n1\n"
    fio.append_text(target, "2\n")  # the next append, with space again, continues the file
    assert target.read_text() == "step\n1\n2\n"


def test_an_error_that_names_the_temporary_file_is_given_the_destination(tmp_path):
    target = tmp_path / "t.txt"
    with pytest.raises(PermissionError) as err:
        with fio.atomic_path(target) as tmp:
            raise PermissionError(errno.EACCES, "Permission denied", str(tmp))
    assert err.value.filename == str(target)
    with pytest.raises(OSError) as err:  # a file name that is not the temporary one is kept
        with fio.atomic_path(target):
            raise OSError(errno.EIO, "Input/output error", "/dev/other")
    assert err.value.filename == "/dev/other"
    _only(tmp_path)


def _writers(tmp_path: Path, small_config):
    """``name -> (path, write)`` for every kind of file a run writes, each writing ``path`` once more."""
    g = Grid(11, 9, 0.0, 1.0, 0.0, 1.0)
    rng = np.random.default_rng(0)
    model = Model(small_config("falling-block"))
    nodes = {"rho": rng.random(g.shape("nodes")), "velocity": rng.random(g.shape("nodes") + (2,))}
    pvd = PVDCollection(tmp_path / "fields.pvd")
    cols = ["step", "time"]

    def png(path):
        from fdmm.plotting import plot_snapshot
        from fdmm.runner import output_fields

        plot_snapshot(path, model, *output_fields(model, model.snapshot()), 0.0)

    return {
        "vti": (tmp_path / "fields_000001.vti", lambda p: write_grid_vti(p, g, nodes, {"p": rng.random((8, 10))})),
        "vtp": (tmp_path / "markers_000001.vtp",
                lambda p: write_markers_vtp(p, model.markers.x, model.markers.y, dict(model.markers.fields))),
        "pvd": (pvd.path, lambda p: pvd.add(float(len(pvd.entries)), tmp_path / "fields_000001.vti")),
        "csv": (tmp_path / "diagnostics.csv", lambda p: write_csv(p, [{"step": 1, "time": 0.5}] * 50, cols)),
        "csv-append": (tmp_path / "diagnostics.csv", lambda p: append_csv_row(p, {"step": 2, "time": 1.0}, cols)),
        "npz": (tmp_path / "checkpoint_000001.npz", lambda p: save_checkpoint(p, model, [], {})),
        "png": (tmp_path / "snapshot_000001.png", png),
    }


@pytest.mark.parametrize("kind,fraction", [(k, f) for k in ("vti", "vtp", "pvd", "csv", "csv-append", "npz", "png")
                                           for f in (0, 0.5, 0.99) if k != "png" or f == 0.5])  # a PNG takes 1 s
def test_every_writer_reports_a_full_disk_and_keeps_the_previous_file(tmp_path, small_config, kind, fraction):
    path, write = _writers(tmp_path, small_config)[kind]
    write(path)
    size = path.stat().st_size
    write(path)
    size = path.stat().st_size - size if kind == "csv-append" else path.stat().st_size  # bytes of one write
    before = path.read_bytes()
    with Disk(path.name, after=int(fraction * size)).installed() as disk, pytest.raises(OSError) as err:
        write(path)
    assert set(disk.hits) == {path.name}, "the write did not reach fdmm.io's write layer"
    _no_space(err, path)
    assert path.read_bytes() == before
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("pattern,nth,after", [
    ("markers_*.vtp", 1, 0), ("markers_*.vtp", 4, 5000), ("fields_*.vti", 3, 1000), ("markers.pvd", 3, 10),
    ("diagnostics.csv", 2, 0), ("diagnostics.csv", 5, 300), ("checkpoint_*.npz", 2, 10_000),
])
@pytest.mark.parametrize("stays_full", [False, True])
def test_a_run_on_a_full_disk(tmp_path, capsys, pattern, nth, after, stays_full):
    out = tmp_path / "out"
    argv = ["run", "falling-block", *SMALL, "--set=output.checkpoint_every=2", "--steps=5", "--out", str(out)]
    with Disk(pattern, nth, after, stays_full).installed() as disk:
        assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("fdmm: error: No space left on device: ") and f"/{disk.hits[0]} (run again" in err, err
    checkpoints = check_folder(out)  # whole files, no temporaries; the last checkpoint restarts
    if stays_full or pattern.startswith("checkpoint"):  # no checkpoint after the failure
        assert all(load_checkpoint(c).step % 2 == 0 for c in checkpoints)


_FILL = """
import json, subprocess, sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from reliability import _run_here
from reliability.faults import check_folder
disk, argv, results = sys.argv[2], json.loads(sys.argv[3]), []
for size in sys.argv[4:]:
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", disk], check=True)
    try:
        code, said = _run_here(argv)
        check_folder(Path(disk) / "out", restart=False)  # here: the files go with the mount
        results.append([size, code, [line for line in said.splitlines() if line.startswith("fdmm:")]])
    finally:
        subprocess.run(["umount", "-l", disk], check=True)
print(json.dumps(results))
"""


def test_a_real_full_file_system(tmp_path):
    """Real runs on small tmpfs file systems (a private mount namespace); skipped where mounting is not permitted."""
    unshare = shutil.which("unshare")
    if unshare is None:
        pytest.skip("no unshare")
    disk = tmp_path / "disk"
    disk.mkdir()
    probe = subprocess.run([unshare, "-rm", "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {disk}"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {probe.stderr.strip()}")
    argv = ["run", "falling-block", *SMALL, "--set=output.checkpoint_every=1", "--set=output.png=true", "--steps=3",
            "--out", str(disk / "out")]
    sizes = ["8k", "24k", "48k", "96k", "160k", "4m"]  # 4m: the run fits (the control)
    proc = subprocess.run([unshare, "-rm", sys.executable, "-c", _FILL, str(Path(__file__).parent), str(disk),
                           json.dumps(argv), *sizes], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    assert [code for size, code, _ in results if size == "4m"] == [0], results
    kinds = set()
    for size, code, said in results[:-1]:
        assert code == 1 and len(said) == 1, (size, code, said)
        m = re.fullmatch(r"fdmm: error: No space left on device: (\S+) \(run again with --debug for the traceback\)",
                         said[0])
        assert m and Path(m.group(1)).parent == disk / "out", said
        kinds.add(Path(m.group(1)).suffix or Path(m.group(1)).name)
    assert len(kinds) >= 4, (kinds, results)  # the sizes fill the disk during different kinds of file


@pytest.mark.parametrize("pattern,nth", [("fields_*.vti", 2), ("fields.pvd", 2), ("model.toml", 1)])
def test_sigkill_during_a_write(tmp_path, pattern, nth):
    out = tmp_path / "out"
    argv = ["run", "falling-block", *SMALL, "--set=output.checkpoint_every=1", "--steps=4", "--out", str(out)]
    writing = killed_during(tmp_path, pattern, nth, 150, argv)
    assert writing == pattern.replace("*", f"{nth - 1:06d}")
    checkpoints = check_folder(out, restart=False, killed=True)
    if checkpoints:
        assert main(["run", "--restart", str(checkpoints[-1]), "--steps", "1", "--quiet"]) == 0
        check_folder(out, restart=False)  # the restart removed the killed writer's temporary file


def test_sigkill_during_an_append_leaves_a_line_that_the_restart_replaces(tmp_path):
    out = tmp_path / "out"
    argv = ["run", "falling-block", *SMALL, "--set=output.checkpoint_every=1", "--steps=4", "--out", str(out)]
    # opened: the rewrite when the loop starts, then per step an append and a checkpoint's rewrite: 6 is row 3's append
    killed_during(tmp_path, "diagnostics.csv", 6, 20, argv)
    text = (out / "diagnostics.csv").read_text()
    assert not text.endswith("\n")  # the documented exception: a killed append leaves part of its line
    (ck,) = [c for c in sorted(out.glob("checkpoint_*.npz"))][-1:]
    assert main(["run", "--restart", str(ck), "--steps", "1", "--quiet"]) == 0
    rows = read_csv(out / "diagnostics.csv")
    assert [int(r["step"]) for r in rows] == list(range(1, load_checkpoint(ck).step + 2))
    for p in out.glob("[!.]*.vt?"):
        _vtk_whole(p)
