"""A run's output files written by a worker thread while the next steps compute.

:class:`BackgroundWriter` runs the jobs it is given one at a time, in the order given, on one
thread. The runner gives it every write of the time loop (fields, markers, snapshots, the
diagnostics lines), so the files are written in the order of the run and the first write that
fails is the one reported; checkpoints are written by the run itself once the writer is idle.
A job gets copies of what it writes (the caller takes them: the markers move in the next
step), writes each file atomically (:mod:`fdmm.io`) and only then records it (a ParaView
collection entry), so what a reader or a checkpoint sees is whole and listed. At most
:attr:`BackgroundWriter.depth` jobs with copies of fields or markers wait; a further
:meth:`~BackgroundWriter.submit` of one blocks until one is done, which bounds the memory the copies
take. Light jobs (a diagnostics line) never block the run: with the built-in falling block's
diagnostics rows counted, the run waited 24-37 ms in submit while the writer waited for the first
snapshot.

A job's error (a full disk: ``OSError`` naming the path) is raised in the calling thread at a
fixed point of the run (:meth:`~BackgroundWriter.start_batch`, :meth:`~BackgroundWriter.wait`), and the
jobs queued after it are dropped: nothing is written out of order after a failure. The runner
waits for the writer before each checkpoint and at the end of a run, so a checkpoint never
refers to a file still being written.

The kernels release the GIL (:mod:`fdmm.kernels`) and PARDISO does in its ``ctypes`` calls, so on
two cores the writer's encoding and compression overlap with the step. Drawing a snapshot is
partly Python code that holds the GIL, so the runner has it drawn in a child process
(:mod:`fdmm.render_process`) and only writes the bytes here. Measured with the built-in falling
block (51 x 51 nodes, 20 steps, 5 outputs, ``benchmarks/outputs.py``, best of three): drawn in this
thread, the run took 0.61 s against 0.54 s without outputs (+13 %, of which about 0.1 s in
slower steps beside the drawing); drawn in the child, 0.57 s against 0.52 s (+9.6 %): what is
left is the run's own copies and the final snapshot, which the run must wait for.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable


class BackgroundWriter:
    """One worker thread for a run's output jobs (see the module docstring).

    Jobs are grouped in batches, one per output step (:meth:`start_batch`): a batch's jobs may run
    while the steps up to the next output step compute, and a failure is raised at a fixed point of
    the run, whatever the thread timing: by the next :meth:`wait`, or by the :meth:`start_batch` one
    output step later.

    Parameters
    ----------
    depth : int
        Jobs that may wait before :meth:`submit` blocks.

    Attributes
    ----------
    busy_s : float
        Seconds the worker spent in jobs.
    """

    def __init__(self, depth: int = 4):
        self.depth = max(1, int(depth))
        self.busy_s = 0.0
        self._jobs: queue.Queue = queue.Queue()
        self._slots = threading.Semaphore(self.depth)  # one per waiting job that is not light
        self._batch = 0
        self._pending: dict[int, int] = {}  # batch -> jobs not done
        self._failure: tuple[int, BaseException] | None = None  # the first failed job's batch and error
        self._thread: threading.Thread | None = None
        self._cond = threading.Condition()

    def start_batch(self) -> None:
        """Open the next batch, after waiting for (and raising the errors of) the batches before the last one."""
        self._wait(self._batch)  # the open batch is the last one; the ones below it go first
        self._batch += 1

    def submit(self, job: Callable[[], None], light: bool = False) -> None:
        """Queue ``job`` in the current batch; unless it is ``light`` (holds no large copies), block while
        :attr:`depth` such jobs wait."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="fdmm-output", daemon=True)
            self._thread.start()
        if not light:
            self._slots.acquire()
        with self._cond:
            self._pending[self._batch] = self._pending.get(self._batch, 0) + 1
        self._jobs.put((self._batch, job, light))

    def wait(self) -> None:
        """Block until every queued job is done; raises the first error of one."""
        self._wait(self._batch + 1)

    def close(self) -> None:
        """Wait for the queued jobs (errors are left to :meth:`wait`) and stop the thread."""
        if self._thread is None:
            return
        self._jobs.put(None)
        self._thread.join()
        self._thread = None

    def discard(self) -> BaseException | None:
        """Forget a failure (after the caller has dealt with it) and return it; later jobs run again."""
        with self._cond:
            failure, self._failure = self._failure, None
        return None if failure is None else failure[1]

    def _wait(self, below: int) -> None:
        """Wait for the jobs of the batches ``< below``; raise the first error of one of them."""
        with self._cond:
            while any(b < below for b in self._pending):
                self._cond.wait()
            failure = self._failure
        if failure is not None and failure[0] < below:
            raise failure[1]

    def _work(self) -> None:
        while True:
            item = self._jobs.get()
            if item is None:
                return
            batch, job, light = item
            if not light:  # no longer waiting
                self._slots.release()
            with self._cond:
                failed = self._failure is not None
            t = time.perf_counter()
            error = None
            if not failed:  # after a failure nothing more is written (the caller hears of it)
                try:
                    job()
                except BaseException as exc:  # noqa: BLE001  (handed to the calling thread)
                    error = exc
            self.busy_s += time.perf_counter() - t
            with self._cond:
                if error is not None and self._failure is None:
                    self._failure = (batch, error)
                self._pending[batch] -= 1
                if not self._pending[batch]:
                    del self._pending[batch]
                self._cond.notify_all()
