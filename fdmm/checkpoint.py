"""Checkpoints: everything needed to continue a run exactly, in one ``.npz`` file.

A checkpoint holds the effective model file (TOML text), the step and time, every
marker array (positions, ids, fields) in storage order, the population-control
random generator's state, the diagnostics rows so far, the ParaView collection
entries (times in model time units, seconds in SI models) and the last step's total
pressure at the cell centres (array ``pressure``, which pressure-dependent material
laws take at the next step). A checkpoint without ``pressure`` (written before it was
kept) continues with the lithostatic pressure on its first step. It is written
atomically (temporary file, then rename). Restarting from
``checkpoint_<N>.npz`` and running M steps gives the same marker positions and
diagnostics, bit for bit, as running N + M steps in one go with the same backend
(``tests/test_runner.py``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdmm.io import atomic_file
from fdmm.markers import Markers

#: Format version stored in every checkpoint.
VERSION = 1


class CheckpointError(ValueError):
    """Raised for a missing, unreadable or incompatible checkpoint."""


@dataclass
class CheckpointState:
    """The contents of a checkpoint."""

    config_toml: str
    step: int
    time: float
    markers: Markers
    rng_state: dict
    rows: list
    collections: dict
    #: The last step's total pressure at the cell centres, or None (an older checkpoint).
    pressure: np.ndarray | None = None
    #: Seconds per time unit of the collections' entries; None: an older checkpoint, whose
    #: entries are in the model's display time unit.
    collection_time_scale: float | None = None


def checkpoint_name(step: int) -> str:
    """File name of the checkpoint at ``step``."""
    return f"checkpoint_{step:06d}.npz"


def _plain(v):
    """A JSON-ready scalar (numpy scalars to Python ones)."""
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    return v


def save_checkpoint(path: str | os.PathLike, model, rows: list, collections: dict) -> Path:
    """Write a checkpoint of ``model`` (a :class:`fdmm.stepping.Model`) atomically."""
    m = model.markers
    arrays = {"x": m.x, "y": m.y, "ids": m.ids}
    for name, values in m.fields.items():
        arrays[f"field:{name}"] = values
    if model.pressure is not None:
        arrays["pressure"] = model.pressure
    meta = {
        "version": VERSION,
        "step": model.step,
        "time": float(model.time),  # JSON floats round-trip exactly (shortest repr)
        "next_id": int(m.next_id),
        "rng_state": model.rng.bit_generator.state,
        "rows": [{k: _plain(v) for k, v in r.items()} for r in rows],
        "collections": collections,
        "collection_time_scale": 1.0,
    }
    with atomic_file(path) as fh:
        np.savez(fh, config_toml=np.array(model.config.to_toml()), meta=np.array(json.dumps(meta)), **arrays)
    return Path(path)


def load_checkpoint(path: str | os.PathLike) -> CheckpointState:
    """Read a checkpoint written by :func:`save_checkpoint`."""
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"checkpoint {str(p)!r} does not exist")
    try:
        with np.load(p, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            config_toml = str(data["config_toml"])
            fields = {k.split(":", 1)[1]: data[k] for k in data.files if k.startswith("field:")}
            markers = Markers(data["x"], data["y"], fields, ids=data["ids"])
            pressure = np.array(data["pressure"], dtype=float) if "pressure" in data.files else None
    except (OSError, KeyError, ValueError) as exc:
        raise CheckpointError(f"cannot read checkpoint {str(p)!r}: {exc}") from exc
    if meta.get("version") != VERSION:
        raise CheckpointError(f"checkpoint {str(p)!r} has format version {meta.get('version')}, "
                              f"this fdmm reads version {VERSION}")
    step, t = meta.get("step"), meta.get("time")
    if isinstance(step, bool) or not isinstance(step, int) or step < 0:
        raise CheckpointError(f"checkpoint {str(p)!r} is damaged: its step is {step!r}, not a count >= 0")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
        raise CheckpointError(f"checkpoint {str(p)!r} is damaged: its model time is {t!r}, "
                              f"not a finite time >= 0")
    markers.next_id = int(meta["next_id"])
    if pressure is not None and (pressure.ndim != 2 or not np.all(np.isfinite(pressure))):
        raise CheckpointError(f"checkpoint {str(p)!r} is damaged: its pressure is not a finite 2-D array")
    scale = meta.get("collection_time_scale")
    return CheckpointState(config_toml, step, float(t), markers, meta["rng_state"], meta["rows"],
                           meta.get("collections", {}), pressure,
                           float(scale) if isinstance(scale, (int, float)) and not isinstance(scale, bool) else None)
