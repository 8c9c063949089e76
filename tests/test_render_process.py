"""Snapshots drawn in a child process: the same pixels as in the run's process, errors raised in the run."""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np
import pytest

from fdmm.output_writer import BackgroundWriter
from fdmm.plotting import SnapshotPlotter, png_bytes, snapshot_frame
from fdmm.render_process import RenderProcess
from fdmm.runner import output_fields
from fdmm.stepping import Model


@pytest.fixture
def frames(small_config):
    model = Model(small_config("falling-block", nodes=13, per_cell=9))
    first = snapshot_frame(model, *output_fields(model, model.advance()), model.time)
    for _ in range(3):
        result = model.advance()
    return first, snapshot_frame(model, *output_fields(model, result), model.time)


def test_the_child_draws_the_bytes_the_plotter_draws_here(frames):
    here, child = SnapshotPlotter(), RenderProcess()
    try:
        for frame in frames:  # the second frame on the child's kept background
            assert child.png(frame) == png_bytes(here.render(frame))
    finally:
        child.close()


def test_an_error_while_drawing_is_raised_in_the_run_and_the_child_goes_on(frames):
    first, second = frames
    broken = dataclasses.replace(first, panels=[dataclasses.replace(first.panels[0], cmap="no-such-map")])
    child = RenderProcess()
    try:
        with pytest.raises(Exception) as err:
            child.png(broken)
        assert "no-such-map" in str(err.value)
        assert child.png(second)[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        child.close()


def test_a_child_that_dies_is_an_os_error_with_its_exit_code(frames):
    child = RenderProcess()
    child.start()
    child._proc.kill()
    child._proc.wait()
    with pytest.raises(ChildProcessError, match=r"renderer process ended \(exit code -9\)"):
        child.png(frames[0])
    child.close()


def test_light_jobs_never_wait_for_a_slot():
    writer, gate, done = BackgroundWriter(depth=1), threading.Event(), []
    writer.submit(gate.wait)  # taken by the worker, which then blocks
    time.sleep(0.05)
    writer.submit(lambda: done.append("heavy"))  # fills the one slot
    for i in range(10):  # would block at the first without light=True
        writer.submit(lambda i=i: done.append(i), light=True)
    gate.set()
    writer.wait()
    writer.close()
    assert done == ["heavy", *range(10)]
