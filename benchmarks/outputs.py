"""What writing outputs adds to a run: built-in models with their own output cadence, outputs on and off.

Runs each model in a fresh process (``fdmm run``) with its model file's ``[output]`` (ParaView
files and PNG snapshots every ``output.every`` steps) and again with
``output.png = false, output.paraview = false``, interleaved, and reads the run time that
``fdmm run`` prints ("run X s, of which outputs Y s"). Prints per model the best run time of each,
the added fraction ``on / off - 1`` and what ``fdmm run`` itself reported as outputs, and checks the
target: outputs add at most 10 % to the run's wall time.

Models with a long end (the convection and rift models) are cut to ``--steps`` steps (default:
four output intervals, so that a run writes five outputs as the README's default model does).

Run: ``python benchmarks/outputs.py [--models falling-block rift ...] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from fdmm.config import load_model

DEFAULT_MODELS = ("falling-block", "falling-block-thermal", "convection-fk", "rift", "blankenbach-1a")
OFF = ["--set", "output.png=false", "--set", "output.paraview=false"]
RUN_LINE = re.compile(r"run ([0-9.]+) s, of which outputs ([0-9.]+) s")
TARGET = 0.10


def run(model: str, steps: int, extra: list[str], folder: Path) -> tuple[float, float]:
    """Run time and output time that ``fdmm run`` prints, for one fresh run."""
    cmd = [sys.executable, "-m", "fdmm.cli", "run", model, "--out", str(folder), "--steps", str(steps), *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    match = RUN_LINE.search(done.stdout + done.stderr)
    if done.returncode != 0 or match is None:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stdout[-2000:]}{done.stderr[-2000:]}")
    return float(match.group(1)), float(match.group(2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=list(DEFAULT_MODELS))
    ap.add_argument("--repeat", type=int, default=3, help="runs of each variant (interleaved); the best counts")
    ap.add_argument("--steps", type=int, default=None, help="steps of each run (default: four output intervals, "
                                                            "at most the model's own steps)")
    args = ap.parse_args()
    print(f"{'model':<24} {'steps':>5} {'every':>5} {'outputs on':>11} {'outputs off':>12} {'added':>7} "
          f"{'reported':>9}  target")
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        for model in args.models:
            cfg = load_model(model)
            every = cfg.output.every
            steps = args.steps or min(4 * every, cfg.time.steps or 4 * every)
            on, off, reported = [], [], []
            for k in range(args.repeat):
                wall, out = run(model, steps, [], Path(tmp) / f"{model}-on-{k}")
                on.append(wall)
                reported.append(out)
                off.append(run(model, steps, OFF, Path(tmp) / f"{model}-off-{k}")[0])
            added = min(on) / min(off) - 1.0
            ok = added <= TARGET
            failed |= not ok
            print(f"{model:<24} {steps:>5} {every:>5} {min(on):>10.2f}s {min(off):>11.2f}s {added:>7.1%} "
                  f"{min(reported):>8.2f}s  {'PASS' if ok else 'FAIL'} (<= {TARGET:.0%})")
    print("\nadded = best run time with outputs / best without - 1; reported = what fdmm run called outputs")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
