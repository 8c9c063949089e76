"""A run's folder and its signals: a second run, another run's outputs, SIGTERM."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from reliability import Case, run_args, run_case


def _second_run(tmp: Path) -> tuple[int, str]:
    """A run into a folder whose lock another run holds (taken here, as a running fdmm holds it)."""
    from fdmm.run_folder import claim

    lock = claim(tmp / "out")
    try:
        return run_case(Case("second", "", run_args("falling-block")), tmp)
    finally:
        lock.close()


def _other_outputs(tmp: Path) -> None:
    code, out = run_case(Case("first", "", run_args("falling-block-1e27")), tmp)
    assert code == 0, out


def _untouched(tmp: Path, output: str) -> None:
    assert 'name = "falling-block-1e27"' in (tmp / "out" / "model.toml").read_text()


def _sigterm(tmp: Path) -> tuple[int, str]:
    """SIGTERM to a child run once it has written two steps."""
    out = tmp / "out"
    argv = [a.replace("{tmp}", str(tmp)) for a in run_args("falling-block-1e27", "time.end_time='1e9 Myr'",
                                                           "output.png=false", steps=100000)]
    proc = subprocess.Popen([sys.executable, "-m", "fdmm.cli", *argv], cwd=tmp, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            csv = out / "diagnostics.csv"
            if csv.exists() and len(csv.read_text().splitlines()) >= 3:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        output, _ = proc.communicate(timeout=120)
    finally:
        proc.kill()
    return proc.returncode, output


def _restarts(tmp: Path, output: str) -> None:
    from fdmm.checkpoint import load_checkpoint
    from fdmm.output import read_csv

    (ck,) = sorted((tmp / "out").glob("checkpoint_*.npz"))
    assert load_checkpoint(ck).step == len(read_csv(tmp / "out" / "diagnostics.csv")) >= 2
    code, said = run_case(Case("restart", "", ["run", "--restart", str(ck), "--steps", "1", "--quiet"]), tmp)
    assert code == 0, said


CASES = [
    Case("second-run", "a second run into a folder another run is using", run=_second_run, exit=2,
         words=["in use by another run (pid"]),
    Case("other-runs-outputs", "a new run into a folder holding another run's outputs (no `--overwrite`)",
         run_args("falling-block"), 2, ["holds another run's outputs", "--overwrite", "--restart"],
         prepare=_other_outputs, check=_untouched, gets="refused, naming `--overwrite` and `--restart`; the "
         "other run's files untouched"),
    Case("sigterm", "SIGTERM to a running `fdmm run` (a batch system's time limit)", run=_sigterm, exit=143,
         words=["interrupted (SIGTERM): a checkpoint was written"], check=_restarts,
         gets="the step in progress ends, a checkpoint is written (and restarts), exit 128 + 15"),
]
