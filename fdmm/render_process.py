"""Snapshot frames rendered to PNG bytes in a child process, so that drawing never holds the run's GIL.

A background writer thread (:mod:`fdmm.output_writer`) hides file writes behind the steps, but
drawing a snapshot is partly Python code (Pillow's text and lines, the colour lookups) that holds
the GIL: each time the time loop came back from a kernel or a PARDISO call it could wait for the
drawing thread. On the built-in falling block (51 x 51 nodes, 20 steps, five snapshots of 21 ms
each) the steps took 100 ms longer beside the drawing thread than without outputs.
:class:`RenderProcess` moves the drawing to a process of its own: the writer thread sends it a
:class:`~fdmm.snapshot_frame.SnapshotFrame` (numpy arrays, pickled through a pipe) and gets the
PNG's bytes back, then writes them itself, atomically and through :mod:`fdmm.io` like every other
output (so a full disk is reported as for any file, and nothing the child does touches the run's
folder). The child imports only numpy, Pillow, contourpy and :mod:`fdmm.plotting` (0.18 s,
beside the steps) and keeps one :class:`~fdmm.plotting.SnapshotPlotter`, so a frame redraws only
what changes. It ends when its input closes: at the end of a run, or when the run's process dies.

Run as ``python -m fdmm.render_process`` by :class:`RenderProcess` only.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
import tempfile
import threading
from typing import BinaryIO

_LENGTH = struct.Struct(">Q")


def _send(stream: BinaryIO, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_LENGTH.pack(len(data)))
    stream.write(data)
    stream.flush()


def _receive(stream: BinaryIO):
    """The next message, or ``EOFError`` when the other side has closed the pipe."""
    head = stream.read(_LENGTH.size)
    if len(head) < _LENGTH.size:
        raise EOFError
    size = _LENGTH.unpack(head)[0]
    data = stream.read(size)
    if len(data) < size:
        raise EOFError
    return pickle.loads(data)


class RenderProcess:
    """A child process that turns snapshot frames into PNG bytes, one at a time.

    The child starts at the first :meth:`png` (or :meth:`start`) and stays for the run, keeping its
    plotter's background between frames. Only one thread may use an instance (the run's writer).

    Raises
    ------
    ChildProcessError
        From :meth:`png`, when the child exited (its error output is quoted); an ``OSError`` like a
        failed write, so the run saves a checkpoint and reports it.
    """

    def __init__(self):
        self._proc: subprocess.Popen | None = None
        self._stderr = None  # the child's error output (a temporary file: a pipe could fill and stall it)
        self._lock = threading.Lock()

    def start(self) -> None:
        """Start the child now (it imports its libraries while the caller goes on)."""
        with self._lock:
            if self._proc is not None:
                return
            env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
            self._stderr = tempfile.TemporaryFile()
            self._proc = subprocess.Popen([sys.executable, "-m", "fdmm.render_process"], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, stderr=self._stderr, env=env)

    def png(self, frame) -> bytes:
        """The PNG of ``frame`` (:class:`~fdmm.snapshot_frame.SnapshotFrame`) as the child draws it.

        An error raised while drawing is raised here again (the child goes on with the next frame).
        """
        self.start()
        proc = self._proc
        try:
            _send(proc.stdin, frame)
            ok, value = _receive(proc.stdout)
        except (EOFError, OSError) as exc:
            raise ChildProcessError(f"the snapshot renderer process ended (exit code {proc.wait()}): "
                                    f"{self._stderr_tail() or exc!r}") from None
        if not ok:
            raise value
        return value

    def close(self) -> None:
        """End the child: close its input, and reap it on a thread of its own (the run does not wait for its exit)."""
        with self._lock:
            proc, self._proc = self._proc, None
            stderr, self._stderr = self._stderr, None
        if proc is None:
            return
        try:
            proc.stdin.close()
        except OSError:
            pass
        threading.Thread(target=_reap, args=(proc, stderr), name="fdmm-render-reap", daemon=True).start()

    def _stderr_tail(self) -> str:
        try:
            self._stderr.seek(0)
            return self._stderr.read().decode(errors="replace").strip()[-2000:]
        except (OSError, ValueError):
            return ""


def _reap(proc: subprocess.Popen, stderr) -> None:
    """Wait for a child whose input is closed (it ends after its last frame), killing one that hangs."""
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    proc.stdout.close()
    stderr.close()


def _serve(inp: BinaryIO, out: BinaryIO) -> None:
    """The child's loop: a frame in, ``(True, png bytes)`` or ``(False, the error)`` out, until EOF."""
    from fdmm.plotting import SnapshotPlotter, png_bytes

    plotter = SnapshotPlotter()
    while True:
        try:
            frame = _receive(inp)
        except EOFError:
            return
        try:
            reply = (True, png_bytes(plotter.render(frame)))
        except Exception as exc:  # noqa: BLE001  (raised again in the run)
            try:
                pickle.dumps(exc)
            except Exception:  # noqa: BLE001  (an error that does not pickle: its text)
                exc = RuntimeError(f"{type(exc).__name__}: {exc}")
            reply = (False, exc)
        _send(out, reply)


if __name__ == "__main__":
    _replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what a library prints goes to the error output, not into the replies
    _serve(sys.stdin.buffer, _replies)
