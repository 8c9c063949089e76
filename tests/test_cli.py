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
