"""The table of bad inputs and faults: what each one gets (exit status, words of its message).

Each module of this folder holds the rows of one area as a list ``CASES`` of :class:`Case`;
``tests/test_reliability.py`` runs every row and ``docs/reliability.md`` is generated from the
rows (``python tests/reliability --write``), so the page cannot drift from what is tested.

A row runs the command line in this process (fast: most rows stop while the model is read) or,
with ``subprocess=True``, as a child process (signals, faults). A row with its own ``run``
function drives a fault that a command line alone cannot make (a second run, a signal).
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import shlex
import subprocess
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

AREAS = ("model_files", "command_line", "checkpoints", "numerics", "runs", "faults")
"""The modules of this folder, in the order of the page."""

TITLES = {
    "model_files": "Model files",
    "command_line": "Command line",
    "checkpoints": "Checkpoints and restarts",
    "numerics": "Numerics: extreme inputs and failed solves",
    "runs": "Runs: a second run, another run's outputs, signals",
    "faults": "Faults: a full disk, a killed write",
}

SMALL = ("--set", "domain.nx=11", "--set", "domain.ny=11", "--set", "markers.per_cell=4")
"""``--set`` options that make a built-in model quick enough for a table row."""


@dataclass(frozen=True)
class Case:
    """One bad input or fault and what it must get.

    Parameters
    ----------
    id : str
        Short unique name (the test id).
    tried : str
        What was tried, one line of Markdown (the page's first column).
    argv : sequence of str
        The ``fdmm`` command line; ``{tmp}`` stands for the row's scratch folder (also the working
        folder). Unused when ``run`` is given.
    exit : int
        The exit status it must end with.
    words : sequence of str
        Words that must all appear in its output (stderr and stdout together).
    files : dict
        Files to write into the scratch folder first: name -> text (str) or content (bytes).
    prepare : callable, optional
        ``prepare(tmp)`` runs before the command (e.g. to write and then damage a checkpoint).
    check : callable, optional
        ``check(tmp, output)`` runs after it: further assertions (nothing half-written, ...).
    run : callable, optional
        ``run(tmp) -> (exit, output)`` replaces the command line (faults that need a driver).
    subprocess : bool
        Run the command as a child process instead of in this one.
    gets : str
        What it gets, said for the page when the words alone do not say it; default: the words.
    """

    id: str
    tried: str
    argv: Sequence[str] = ()
    exit: int = 2
    words: Sequence[str] = ()
    files: dict = field(default_factory=dict)
    prepare: Callable[[Path], None] | None = None
    check: Callable[[Path, str], None] | None = None
    run: Callable[[Path], tuple[int, str]] | None = None
    subprocess: bool = False
    gets: str = ""


def run_args(model: str = "falling-block", *sets: str, steps: int = 1, small: bool = True) -> list[str]:
    """``fdmm run MODEL`` on a coarse grid for ``steps`` steps into ``{tmp}/out``, with ``--set`` ``sets``."""
    argv = ["run", model, "--quiet", "--steps", str(steps), "--out", "{tmp}/out"]
    if small:
        argv += list(SMALL)
    for s in sets:
        argv += ["--set", s]
    return argv


def all_cases() -> list[tuple[str, Case]]:
    """Every row of every area, as ``(area, case)``; ids are checked to be unique."""
    rows, seen = [], set()
    for area in AREAS:
        for case in importlib.import_module(f"reliability.{area}").CASES:
            if case.id in seen:
                raise ValueError(f"reliability case id {case.id!r} is used twice")
            seen.add(case.id)
            rows.append((area, case))
    return rows


def _argv(case: Case, tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in case.argv]


def _run_here(argv: list[str]) -> tuple[int, str]:
    from fdmm.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out), warnings.catch_warnings():
        warnings.simplefilter("always")
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code if isinstance(exc.code, int) else 1
    return int(code), out.getvalue()


def _run_child(argv: list[str], tmp: Path, timeout: float = 300) -> tuple[int, str]:
    proc = subprocess.run([sys.executable, "-m", "fdmm.cli", *argv], cwd=tmp, capture_output=True,
                          text=True, timeout=timeout)
    return proc.returncode, proc.stdout + proc.stderr


def run_case(case: Case, tmp: Path) -> tuple[int, str]:
    """Write the row's files, run it in ``tmp`` and return ``(exit status, output)``."""
    for name, content in case.files.items():
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content.replace("{tmp}", str(tmp)))
    if case.prepare is not None:
        case.prepare(tmp)
    if case.run is not None:
        return case.run(tmp)
    argv = _argv(case, tmp)
    if case.subprocess:
        return _run_child(argv, tmp)
    old = os.getcwd()
    os.chdir(tmp)
    try:
        return _run_here(argv)
    finally:
        os.chdir(old)


#: Options of :func:`run_args` that every such row shares; the page states them once.
_COMMON = (("--quiet",), SMALL, ("--out", "{tmp}/out"))


def _quote(arg: str) -> str:
    """An argument as a reader would type it in a POSIX shell (double quotes around single ones)."""
    if arg and all(c.isalnum() or c in "-_.,=/:+@%[]" for c in arg):
        return arg
    if "'" in arg and not any(c in arg for c in '"$`\\!'):
        return f'"{arg}"'
    return shlex.quote(arg)


def _command(case: Case) -> str:
    if case.run is not None or not case.argv:
        return ""
    argv = list(case.argv)
    if argv[:1] == ["run"]:  # drop the options the page states once
        for common in _COMMON:
            argv = _without(argv, common)
    argv = [a.replace("{tmp}/", "").replace("{tmp}", ".") for a in argv]
    return "`fdmm " + " ".join(_quote(a) for a in argv) + "`"


def _without(argv: list[str], run: Sequence[str]) -> list[str]:
    """``argv`` without the first occurrence of the contiguous sequence ``run``."""
    n = len(run)
    for i in range(len(argv) - n + 1):
        if tuple(argv[i:i + n]) == tuple(run):
            return argv[:i] + argv[i + n:]
    return argv


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render() -> str:
    """``docs/reliability.md``: one table per area, one row per case."""
    lines = [
        "# Reliability: bad inputs and faults, and what each gets",
        "",
        "<!-- Generated from tests/reliability/ by `python tests/reliability --write`; do not edit. -->",
        "",
        "Every row below is a test (`tests/test_reliability.py`): the input or fault is applied, and the run",
        "must end with the exit status shown and a message containing the words shown. No row may end",
        "in a traceback. Exit status 2 is an input error, 1 a failure of a solve or of the file system,",
        "143 a run stopped by SIGTERM (after its checkpoint). Each message is one line naming the field",
        "or path and, where there is a choice, the allowed values.",
        "",
        "The `fdmm run` rows also pass `--out out --quiet` and, unless the row sets the grid itself, a",
        "coarse grid (`--set domain.nx=11 --set domain.ny=11 --set markers.per_cell=4`); the commands",
        "below leave those out.",
        "",
    ]
    rows = all_cases()
    for area in AREAS:
        lines += [f"## {TITLES[area]}", "", "| tried | command | exit | the message says |", "|---|---|---|---|"]
        for a, case in rows:
            if a == area:
                said = case.gets or "; ".join(f"`{w}`" for w in case.words)
                lines.append(f"| {_cell(case.tried)} | {_cell(_command(case))} | {case.exit} | {_cell(said)} |")
        lines.append("")
    return "\n".join(lines)
