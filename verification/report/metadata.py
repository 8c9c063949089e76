"""Run metadata of the verification report: package versions, git commit, machine."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from pathlib import Path


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        r = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def run_metadata() -> dict:
    """Package versions, git commit, machine and Python of this run.

    Returns
    -------
    dict
        ``versions`` (numpy, scipy, numba, scikit-fem, matplotlib, fdmm, pypardiso where
        installed), ``git`` (``commit``, ``dirty``; ``None`` without git), ``machine``
        (platform, processor, CPU count, numba threads), ``python``, ``started`` (UTC, ISO 8601).
    """
    from importlib import metadata

    versions = {}
    for dist in ("numpy", "scipy", "numba", "scikit-fem", "matplotlib", "fdmm", "pypardiso"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    root = Path(__file__).resolve().parents[2]
    commit = _git(["rev-parse", "HEAD"], root)
    git = None
    if commit:
        status = _git(["status", "--porcelain", "--untracked-files=no"], root)
        git = {"commit": commit, "dirty": bool(status) if status is not None else None}
    try:
        import numba

        threads = int(numba.get_num_threads())
    except Exception:  # noqa: BLE001 -- metadata must never stop the report
        threads = None
    return {
        "versions": versions,
        "git": git,
        "machine": {"platform": platform.platform(), "machine": platform.machine(),
                    "processor": platform.processor() or None, "cpu_count": os.cpu_count(),
                    "numba_threads": threads},
        "python": sys.version.split()[0],
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


