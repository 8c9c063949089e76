"""Damaged, foreign and mismatched checkpoints given to ``--restart``."""

import functools
import json
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from reliability import Case, run_args, run_case


@functools.lru_cache(maxsize=None)
def _first_run() -> Path:
    """A two-step run's last checkpoint, made once per test session (the rows copy it)."""
    tmp = Path(tempfile.mkdtemp(prefix="fdmm-reliability-"))
    code, out = run_case(Case("first", "", run_args("falling-block", steps=2) + ["--out", "{tmp}/first"], 0), tmp)
    assert code == 0, out
    return tmp / "first" / "checkpoint_000002.npz"


def _checkpoint(tmp: Path) -> Path:
    """A copy of the two-step run's checkpoint in ``tmp/first``."""
    dst = tmp / "first" / "checkpoint_000002.npz"
    dst.parent.mkdir(exist_ok=True)
    shutil.copy(_first_run(), dst)
    return dst


def _arrays(tmp: Path) -> dict:
    with np.load(_checkpoint(tmp), allow_pickle=False) as data:
        return dict(data)


def _with_meta(change):
    def prepare(tmp: Path) -> None:
        arrays = _arrays(tmp)
        arrays["meta"] = np.array(json.dumps(change(json.loads(str(arrays["meta"])))))
        np.savez(tmp / "damaged.npz", **arrays)
    return prepare


def _with_time(value):
    return _with_meta(lambda meta: {**meta, "time": value})


def _truncated(tmp: Path) -> None:
    data = _checkpoint(tmp).read_bytes()
    (tmp / "damaged.npz").write_bytes(data[: len(data) // 2])


def _without(member: str):
    def prepare(tmp: Path) -> None:
        arrays = _arrays(tmp)
        del arrays[member]
        np.savez(tmp / "damaged.npz", **arrays)
    return prepare


def _forged_header(header: str):
    """The checkpoint with the header of its ``x`` member replaced (same length, so the archive stays valid)."""
    def prepare(tmp: Path) -> None:
        with zipfile.ZipFile(_checkpoint(tmp)) as src, zipfile.ZipFile(tmp / "damaged.npz", "w") as dst:
            for info in src.infolist():
                data = src.read(info.filename)
                if info.filename == "x.npy":
                    n = int.from_bytes(data[8:10], "little")
                    data = data[:10] + header.encode().ljust(n - 1) + b"\n" + data[10 + n:]
                dst.writestr(info, data)
    return prepare


def _npy(tmp: Path) -> None:
    np.save(tmp / "markers.npy", np.arange(5.0))


def _foreign(tmp: Path) -> None:
    np.savez(tmp / "other.npz", a=np.arange(3))


def _no_pickle_advice(tmp: Path, output: str) -> None:
    assert "allow_pickle" not in output, output


def _restart(name: str = "damaged.npz", *extra: str) -> list[str]:
    return ["run", "--restart", f"{{tmp}}/{name}", "--quiet", "--steps", "1", "--out", "{tmp}/o", *extra]


CASES = [
    Case("time-nan", "a checkpoint whose time is NaN", _restart(), 2, ["damaged.npz", "time"],
         prepare=_with_time(float('nan'))),
    Case("empty-file", "an empty file", _restart("empty.npz"), 2,
         ["checkpoint", "empty.npz", "is not a checkpoint: the file is empty"], files={"empty.npz": b""}),
    Case("truncated", "a checkpoint cut off half-way (a copy interrupted)", _restart(), 2,
         ["damaged.npz", "is not a checkpoint: the archive is truncated or damaged"], prepare=_truncated),
    Case("text-file", "a text file given as checkpoint", _restart("notes.npz"), 2,
         ["notes.npz", "it is a text file, not an .npz archive"], files={"notes.npz": "step 20 looked fine\n"}),
    Case("npy-file", "a single NumPy array (`.npy`)", _restart("markers.npy"), 2,
         ["markers.npy", "a single NumPy array (.npy), not an .npz archive"], prepare=_npy),
    Case("foreign-npz", "an `.npz` archive from elsewhere", _restart("other.npz"), 2,
         ["other.npz", "is not an fdmm checkpoint: it has no 'meta' or 'config_toml' member (it holds: a)"],
         prepare=_foreign, check=_no_pickle_advice),
    Case("folder", "a folder given as checkpoint", _restart("first"), 2,
         ["'", "first' is a folder, not a checkpoint file"], prepare=lambda tmp: (tmp / "first").mkdir()),
    Case("meta-list", "checkpoint metadata that is a JSON list instead of an object", _restart(), 2,
         ["damaged.npz", "metadata (member 'meta') is a JSON list, not an object"],
         prepare=_with_meta(lambda meta: list(meta))),
    Case("forged-shape", "a forged array header: the `x` member claims 10^11 markers", _restart(), 2,
         ["damaged.npz", "member 'x'", "claims shape (100000000000,)", "but holds 3200 bytes"],
         prepare=_forged_header("{'descr': '<f8', 'fortran_order': False, 'shape': (100000000000,), }")),
    Case("forged-dtype", "a forged array header: the `x` member claims Python objects (a pickle)", _restart(), 2,
         ["damaged.npz", "member 'x'", "has dtype '|O'", "a checkpoint stores floats there"],
         prepare=_forged_header("{'descr': '|O', 'fortran_order': False, 'shape': (400,), }")),
    Case("missing-member", "a checkpoint without its marker ids", _restart(), 2,
         ["damaged.npz", "is damaged: member 'ids' (marker ids) is missing"], prepare=_without("ids")),
    Case("missing-rng-state", "checkpoint metadata without the random generator state", _restart(), 2,
         ["damaged.npz", "random generator state is not a PCG64 state"],
         prepare=_with_meta(lambda meta: {k: v for k, v in meta.items() if k != "rng_state"})),
    Case("restart-empty-name", "`--restart \"\"` (it ran the default model)", ["run", "--restart", ""], 2,
         ["--restart must name a checkpoint file"]),
    Case("energy-on-mechanical", "`--restart` of a mechanical run with `--set physics.energy=true`",
         _restart("first/checkpoint_000002.npz", "--set", "physics.energy=true"), 2,
         ["checkpoint_000002.npz", "model without temperature", "start a new run"],
         prepare=_checkpoint, gets="refused: the initial temperature holds at t = 0, not for markers that "
         "have moved since; start a new run with `physics.energy = true`"),
    Case("restart-misspelt-set", "`--restart` with a misspelt `--set` key",
         _restart("first/checkpoint_000002.npz", "--set", "physics.energyy=true"), 2,
         ["model of checkpoint", "checkpoint_000002.npz", "did you mean 'energy'"], prepare=_checkpoint),
]
