"""Faults a run must survive or report: a full disk while it writes, a SIGKILL in the middle of a write.

A full disk is injected at the lowest write layer, :func:`fdmm.io._open` (every file a run
writes is opened there): :class:`Disk` makes the ``nth`` file whose name matches a pattern
fail with ``ENOSPC`` after ``after`` of its bytes, as a real disk does (a short write, then
the error); ``stays_full`` makes every later write fail too. ``tests/test_disk_full.py``
also fills a real (tmpfs) file system where the machine allows it.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import io
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from unittest import mock

from reliability import Case, _run_here, run_args

#: A temporary file of fdmm.io.atomic_path: ``.<final name>.<8 characters><suffix>``.
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}(\.\w+)?$")


def final_name(path) -> str:
    """The name a file written through ``path`` ends under (a temporary file's destination)."""
    name = Path(path).name
    m = _TEMPORARY.match(name)
    return m.group("name") if m else name


class _Filling(io.RawIOBase):
    """A raw file that takes ``room`` more bytes, then fails each write with ENOSPC (or stalls)."""

    def __init__(self, raw, disk: "Disk", name: str, room: int):
        super().__init__()
        self.raw, self.disk, self.name, self.room = raw, disk, name, room

    def writable(self):
        return True

    def seekable(self):
        return self.raw.seekable()

    def seek(self, pos, whence=0):
        return self.raw.seek(pos, whence)

    def tell(self):
        return self.raw.tell()

    def fileno(self):
        return self.raw.fileno()

    def write(self, b):
        data = memoryview(b).cast("B")
        if self.disk.full or len(data) > self.room:
            if self.room > 0:  # a short write first, as from a real disk
                n = self.raw.write(data[:self.room])
                self.room -= n
                return n
            self.disk.failed(self.name)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = self.raw.write(data)
        self.room -= n
        return n

    def close(self):
        self.raw.close()
        super().close()


class Disk:
    """A disk that fills while a run writes (patches :func:`fdmm.io._open` while :meth:`installed`).

    Parameters
    ----------
    pattern : str
        Shell pattern of the final file names it applies to (``"markers_*.vtp"``).
    nth : int
        The ``nth`` file opened under a matching name (counting appends) is the one that fills.
    after : int
        Bytes of that file that still fit.
    stays_full : bool
        After the first failure every write of every file fails (no space comes back).
    stall : path, optional
        Instead of failing: create this file and sleep (a parent process kills this one).
    """

    def __init__(self, pattern: str, nth: int = 1, after: int = 0, stays_full: bool = False, stall=None):
        self.pattern, self.nth, self.after, self.stays_full, self.stall = pattern, nth, after, stays_full, stall
        self.opened = 0
        self.full = False
        self.hits: list[str] = []

    def failed(self, name: str) -> None:
        self.hits.append(name)
        if self.stall is not None:
            # written whole, then renamed: the parent polls for the flag and reads it at once, and a
            # plain write_text let it see the file created but still empty (a rare CI failure)
            tmp = Path(f"{self.stall}.part")
            tmp.write_text(name)
            os.replace(tmp, self.stall)
            time.sleep(120)  # killed here
        self.full = self.stays_full

    def _open(self, real, path, append=False):
        raw = real(path, append)
        name = final_name(path)
        if self.full:
            return _Filling(raw, self, name, 0)
        if fnmatch.fnmatch(name, self.pattern):
            self.opened += 1
            if self.opened == self.nth:
                return _Filling(raw, self, name, self.after)
        return raw

    @contextlib.contextmanager
    def installed(self):
        import fdmm.io

        real = fdmm.io._open
        with mock.patch.object(fdmm.io, "_open", lambda path, append=False: self._open(real, path, append)):
            yield self


def _rows(*sets: str, steps: int = 3) -> list[str]:
    """``fdmm run falling-block`` on a coarse grid, outputs every step, no PNG, with ``--set`` ``sets``."""
    return run_args("falling-block", "output.every=1", "output.png=false", *sets, steps=steps)


def _full(pattern: str, nth: int, *sets: str, after: int = 100, stays_full: bool = False):
    """A ``run`` driver: the row's command line, in this process, on a disk that fills at the ``nth`` ``pattern``."""
    def run(tmp: Path) -> tuple[int, str]:
        argv = [a.replace("{tmp}", str(tmp)) for a in _rows(*sets)]
        with Disk(pattern, nth, after, stays_full).installed() as disk:
            code, out = _run_here(argv)
        assert disk.hits, f"no write to {pattern} filled the disk:\n{out}"
        return code, out
    return run


def check_folder(out: Path, restart: bool = True, killed: bool = False) -> list[Path]:
    """No temporary file left, every file under a final name whole, the last checkpoint loads (and restarts).

    ``killed``: the writer was killed, so its temporary files may be there (a run removes them
    when it starts). Returns the checkpoints, oldest first.
    """
    from xml.etree import ElementTree

    from fdmm.checkpoint import load_checkpoint
    from fdmm.config import load_model
    from fdmm.output import read_csv
    from fdmm.run_folder import LOCK_NAME

    left = [p.name for p in out.iterdir() if p.name.startswith(".") and p.name != LOCK_NAME]
    assert killed or not left, f"temporary files left in {out}: {left}"
    for p in out.glob("[!.]*.pvd"):
        listed = [e.get("file") for e in ElementTree.parse(p).iter("DataSet")]
        assert all((out / f).is_file() for f in listed), (p.name, listed)
    final = [p for p in out.iterdir() if not p.name.startswith(".")]
    for p in (p for p in final if p.suffix in (".vti", ".vtp")):
        _vtk_whole(p)
    for p in (p for p in final if p.suffix == ".png"):
        from PIL import Image

        with Image.open(p) as im:
            im.verify()
    if (out / "model.toml").exists():
        load_model(str(out / "model.toml"))
    rows = read_csv(out / "diagnostics.csv") if (out / "diagnostics.csv").exists() else []
    assert all(None not in r.values() and r["step"].isdigit() for r in rows), "a partial line in diagnostics.csv"
    checkpoints = sorted(p for p in final if p.suffix == ".npz")
    for ck in checkpoints:
        state = load_checkpoint(ck)
        assert [r["step"] for r in state.rows] == list(range(1, state.step + 1)), ck.name
    if restart and checkpoints:
        code, said = _run_here(["run", "--restart", str(checkpoints[-1]), "--steps", "1", "--quiet"])
        assert code == 0 and f"finished at step {load_checkpoint(checkpoints[-1]).step + 1}" in said, said
    return checkpoints


def _vtk_whole(path: Path) -> None:
    """The appended block of a ``.vti`` / ``.vtp`` holds every array its header announces, and the closing tags."""
    data = path.read_bytes()
    head, sep, rest = data.partition(b'<AppendedData encoding="raw">\n   _')
    assert sep, f"{path.name}: no appended data"
    pos = 0
    for _ in re.findall(rb'format="appended"', head):
        size = int.from_bytes(rest[pos:pos + 8], "little")
        pos += 8 + size
    assert rest[pos:] == b"\n  </AppendedData>\n</VTKFile>\n", f"{path.name} is truncated or has extra bytes"


def _check(*checkpoint_steps: int, restart: bool = True):
    """A ``check``: the folder is whole and holds checkpoints of exactly these steps."""
    def check(tmp: Path, output: str) -> None:
        said = [line for line in output.splitlines() if line.startswith("fdmm:")]
        assert len(said) == 1 and said[0].startswith("fdmm: error: "), output  # one line of error
        got = [int(p.stem.split("_")[1]) for p in check_folder(tmp / "out", restart)]
        assert got == list(checkpoint_steps), got
    return check


# --------------------------------------------------------------------------- SIGKILL during a write
def _child_main() -> None:
    """In a child process: ``PATTERN NTH AFTER FLAG -- fdmm args``; stall mid-write of that file."""
    pattern, nth, after, flag = sys.argv[1:5]
    from fdmm.cli import main

    with Disk(pattern, int(nth), int(after), stall=flag).installed():
        sys.exit(main(sys.argv[6:]))


def killed_during(tmp: Path, pattern: str, nth: int, after: int, argv: list[str], timeout: float = 120) -> str:
    """Run ``fdmm argv`` in a child that stalls after ``after`` bytes of the ``nth`` ``pattern`` file; SIGKILL it.

    Returns the name of the file it was writing.
    """
    flag = tmp / "writing"
    tests = str(Path(__file__).resolve().parent.parent)
    code = f"import sys; sys.path.insert(0, {tests!r}); from reliability.faults import _child_main; _child_main()"
    proc = subprocess.Popen([sys.executable, "-c", code, pattern, str(nth), str(after), str(flag), "--", *argv],
                            cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + timeout
        while not flag.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert flag.exists(), f"the child never reached the write (exit {proc.poll()}):\n{proc.communicate()[0]}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        proc.kill()
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    return flag.read_text()


def _killed(pattern: str, nth: int):
    """A ``run`` driver: SIGKILL mid-write of the ``nth`` ``pattern`` file, then restart from the last checkpoint."""
    def run(tmp: Path) -> tuple[int, str]:
        argv = [a.replace("{tmp}", str(tmp)) for a in _rows("output.checkpoint_every=1", steps=4)]
        writing = killed_during(tmp, pattern, nth, 200, argv)
        out = tmp / "out"
        assert not (out / writing).exists(), f"{writing} exists after a kill during its first write"
        assert [p for p in out.iterdir() if final_name(p) == writing], "no temporary file: the kill came too late"
        checkpoints = check_folder(out, restart=False, killed=True)
        return _run_here(["run", "--restart", str(checkpoints[-1]), "--steps", "1", "--quiet"])
    return run


def _after_kill(tmp: Path, output: str) -> None:
    check_folder(tmp / "out", restart=False)


NO_SPACE = "No space left on device"

CASES = [
    Case("full-disk-fields", "`fdmm run` (outputs every step): the disk fills while `fields_000001.vti` is written (after step 2); checkpoints "
         "every step", exit=1, words=[NO_SPACE, "out/fields_000001.vti"],
         run=_full("fields_*.vti", 2, "output.checkpoint_every=1"), check=_check(1, 2),
         gets=f"`{NO_SPACE}: .../fields_000001.vti`; checkpoint 2 (written after the failure) loads and restarts; "
              "no temporary file"),
    Case("full-disk-markers", "the disk fills while `markers_000001.vtp` is written (no checkpoints asked)", exit=1,
         words=[NO_SPACE, "out/markers_000001.vtp"], run=_full("markers_*.vtp", 2), check=_check(3),
         gets=f"`{NO_SPACE}: .../markers_000001.vtp`, raised when the run waits for its background writer (here at "
              "the end, step 3); a checkpoint of step 3 is written after the failure, no output after the failed one"),
    Case("full-disk-stays-full", "the disk fills while `markers_000002.vtp` is written and stays full "
         "(checkpoints every step)", exit=1, words=[NO_SPACE, "out/markers_000002.vtp"],
         run=_full("markers_*.vtp", 3, "output.checkpoint_every=1", stays_full=True), check=_check(1, 2),
         gets=f"`{NO_SPACE}: .../markers_000002.vtp`; checkpoint 2, the last good one, intact; no temporary file"),
    Case("full-disk-checkpoint", "the disk fills while `checkpoint_000002.npz` is written", exit=1,
         words=[NO_SPACE, "out/checkpoint_000002.npz"],
         run=_full("checkpoint_*.npz", 2, "output.checkpoint_every=1", after=5000), check=_check(1),
         gets=f"`{NO_SPACE}: .../checkpoint_000002.npz`; checkpoint 1 intact, loads and restarts"),
    Case("full-disk-diagnostics", "the disk fills while step 2's line is appended to `diagnostics.csv`", exit=1,
         words=[NO_SPACE, "out/diagnostics.csv"], run=_full("diagnostics.csv", 3), check=_check(3),
         gets=f"`{NO_SPACE}: .../diagnostics.csv`; no partial line (the file is cut back); checkpoint 3 written"),
    Case("full-disk-pvd", "the disk fills while `fields.pvd` is rewritten", exit=1,
         words=[NO_SPACE, "out/fields.pvd"], run=_full("fields.pvd", 2), check=_check(3),
         gets=f"`{NO_SPACE}: .../fields.pvd`; the previous collection intact; a checkpoint of step 3"),
    Case("full-disk-png", "the disk fills while `snapshot_000001.png` is written", exit=1,
         words=[NO_SPACE, "out/snapshot_000001.png"], run=_full("snapshot_*.png", 2, "output.png=true", after=2000),
         check=_check(3, restart=False), gets=f"`{NO_SPACE}: .../snapshot_000001.png`; a checkpoint of step 3 is written"),
    Case("full-disk-model-file", "the disk is full when the run writes `model.toml`", exit=1,
         words=[NO_SPACE, "out/model.toml"], run=_full("model.toml", 1), check=_check(),
         gets=f"`{NO_SPACE}: .../model.toml`; nothing else written"),
    Case("sigkill-checkpoint", "SIGKILL while `checkpoint_000002.npz` is half written, then `--restart` from the "
         "last checkpoint", exit=0, words=["finished at step 2"], run=_killed("checkpoint_*.npz", 2),
         check=_after_kill, gets="no half-written file under a final name; checkpoint 1 restarts"),
    Case("sigkill-markers", "SIGKILL while `markers_000002.vtp` is half written, then `--restart`", exit=0,
         words=["finished at step 3"], run=_killed("markers_*.vtp", 3), check=_after_kill,
         gets="no half-written file under a final name; checkpoint 2 restarts"),
]
