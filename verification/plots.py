"""Figures of ``fdmm verify``: velocity and pressure of a verification run with their errors.

Matplotlib (Agg, no display needed); the numbers come from :mod:`verification.fd`.
"""

from __future__ import annotations

import os
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fdmm.io import atomic_path  # noqa: E402


def _panel(fig, ax, grid, location, field, title, cmap="viridis", label=""):
    x, y = grid.axes(location)
    im = ax.pcolormesh(x, y, field, shading="nearest", cmap=cmap)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    cb = fig.colorbar(im, ax=ax, shrink=0.85)
    cb.set_label(label, fontsize=8)


def plot_verification(path: str | os.PathLike, case_name: str, grid, solution, exact: dict, caption: str = "") -> None:
    """Velocity and pressure of a verification run, with the absolute error of each.

    Parameters
    ----------
    path : path-like
        PNG file to write (atomically).
    case_name : str
    grid : fdmm.grid.Grid
    solution : fdmm.stokes.StokesSolution
    exact : dict
        Exact ``vx``, ``vy``, ``p`` at the staggered points (``p`` at zero mean).
    caption : str
        Figure caption (resolution, errors).
    """
    fig, axes = plt.subplots(2, 3, figsize=(13, 8.2))
    p_num = solution.p - solution.p.mean()
    for col, (name, loc, num) in enumerate((("vx", "vx", solution.vx), ("vy", "vy", solution.vy),
                                            ("p", "centres", p_num))):
        _panel(fig, axes[0, col], grid, loc, num, f"{case_name}: numerical {name}", "RdBu_r", name)
        err = np.abs(num - exact[name])
        floor = max(float(err.max()) * 1e-8, 1e-300)  # exact boundary values would swamp the colour scale
        _panel(fig, axes[1, col], grid, loc, np.log10(np.maximum(err, floor)),
               f"log10 |{name} - exact|", "magma", f"log10 |error {name}|")
    fig.suptitle("\n".join(textwrap.wrap(caption or case_name, 120)), fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)

