"""Damaged, foreign and mismatched checkpoints given to ``--restart``."""

import json
from pathlib import Path

import numpy as np

from reliability import Case, run_args, run_case


def _checkpoint(tmp: Path) -> Path:
    """A two-step run's last checkpoint in ``tmp/first``."""
    code, out = run_case(Case("first", "", run_args("falling-block", steps=2) + ["--out", "{tmp}/first"], 0), tmp)
    assert code == 0, out
    return tmp / "first" / "checkpoint_000002.npz"


def _with_time(value):
    def prepare(tmp: Path) -> None:
        src = _checkpoint(tmp)
        with np.load(src, allow_pickle=False) as data:
            arrays = dict(data)
        meta = json.loads(str(arrays["meta"]))
        meta["time"] = value
        arrays["meta"] = np.array(json.dumps(meta))
        np.savez(tmp / "damaged.npz", **arrays)
    return prepare


CASES = [
    Case("time-nan", "a checkpoint whose time is NaN", ["run", "--restart", "{tmp}/damaged.npz", "--out", "{tmp}/o"],
         2, ["damaged.npz", "time"], prepare=_with_time(float('nan'))),
]
