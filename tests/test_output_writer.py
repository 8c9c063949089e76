"""The background writer: order, back-pressure, errors handed to the run, and a run's outputs written beside its steps."""

from __future__ import annotations

import errno
import threading
import time

import pytest

from fdmm.cli import main
from fdmm.output_writer import BackgroundWriter
from fdmm.runner import Runner
from fdmm.stepping import Model


def test_jobs_run_in_order_on_another_thread():
    writer, done = BackgroundWriter(depth=2), []
    for i in range(6):
        writer.submit(lambda i=i: done.append((i, threading.current_thread().name)))
    writer.wait()
    assert [i for i, _ in done] == list(range(6))
    assert {name for _, name in done} == {"fdmm-output"}
    writer.close()


def test_submit_blocks_while_depth_jobs_wait():
    writer, gate = BackgroundWriter(depth=1), threading.Event()
    writer.submit(gate.wait)  # taken by the worker, which then blocks
    time.sleep(0.05)
    writer.submit(lambda: None)  # waits in the queue
    blocked = threading.Thread(target=writer.submit, args=(lambda: None,))
    blocked.start()
    time.sleep(0.1)
    assert blocked.is_alive()  # the queue is full
    gate.set()
    blocked.join(timeout=5)
    assert not blocked.is_alive()
    writer.close()


def test_an_error_is_raised_at_a_fixed_point_and_nothing_later_is_written():
    writer, done = BackgroundWriter(), []
    full = OSError(errno.ENOSPC, "No space left on device", "/out/fields_000005.vti")

    def fail():
        raise full

    writer.start_batch()  # output step 1
    writer.submit(fail)
    writer.submit(lambda: done.append("after"))
    time.sleep(0.1)  # the failure has happened; it is raised only where the run asks
    writer.start_batch()  # output step 2: waits for the batches before step 1's, none
    writer.submit(lambda: done.append("step 2"))
    with pytest.raises(OSError) as err:
        writer.start_batch()  # output step 3: step 1's batch must be done, and it failed
    assert err.value is full and done == []
    with pytest.raises(OSError):
        writer.wait()
    assert writer.discard() is full
    writer.submit(lambda: done.append("again"))
    writer.wait()
    assert done == ["again"]
    writer.close()


def test_a_run_counts_its_outputs_and_the_checkpoint_lists_only_whole_files(small_config, tmp_path):
    cfg = small_config("falling-block", ["output.every=1", "output.png=true", "output.checkpoint_every=2"])
    runner = Runner(Model(cfg), tmp_path / "out")
    summary = runner.run(steps=4, quiet=True)
    assert summary.wall_s > 0 and 0 < summary.output_s < summary.wall_s and summary.writer_s > 0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    for step in range(5):
        assert f"fields_{step:06d}.vti" in names and f"snapshot_{step:06d}.png" in names
        assert f"markers_{step:06d}.vtp" in names
    assert len(runner.pvd["fields"].entries) == len(runner.pvd["markers"].entries) == 5
    assert not [n for n in names if n.startswith(".") and n != ".fdmm.lock"]


def test_fdmm_run_prints_the_time_on_outputs(capsys, tmp_path):
    assert main(["run", "falling-block", "--set", "domain.nx=11", "--set", "domain.ny=11", "--steps", "2",
                 "--out", str(tmp_path / "o"), "--quiet"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("run ") and "of which outputs" in line and "thread(s)" in line, line
    assert "Stokes solver " in line
