"""Round-trip remapping noise of the temperature: grid -> markers -> grid, per scheme and marker layout.

A thermal marker model carries T on its markers and interpolates it to the cell centres every
step, so whatever a round trip does not give back enters every energy solve as noise. This
takes a smooth convection-like field ``T = 0.5 + 0.3 cos(pi x) sin(pi y) + 0.2 (1 - y)`` on the
centres of ``blankenbach-1a``'s unit box, interpolates it to freshly seeded markers
(``to_markers``) and back (``to_grid``), and prints the RMS and largest difference (over all
centres and over the centres two cells or more from a wall) for each scheme and layout. A
regular layout shows the scheme's smoothing alone (second order); random markers add the noise
that advection produces in a long run.

Run: ``python benchmarks/marker_noise.py [--nodes 65] [--per-cell 16] [--schemes mic sph-cubic mls]``
"""

from __future__ import annotations

import argparse

import numpy as np

from fdmm.config import load_model
from fdmm.stepping import Model

LAYOUTS = ("regular", "jittered", "random")


def round_trip(scheme: str, layout: str, nodes: int, per_cell: int) -> np.ndarray:
    """The difference ``to_grid(to_markers(T)) - T`` at the cell centres."""
    raw = load_model("blankenbach-1a", overrides=[f"domain.nx={nodes}", f"domain.ny={nodes}",
                                                  f"markers.per_cell={per_cell}", f"markers.layout={layout}"]).to_dict()
    raw["interpolator"] = {"name": scheme}
    model = Model(load_model(raw))
    g, it = model.grid, model.interpolator
    X, Y = np.meshgrid(g.xc, g.yc)
    T = 0.5 + 0.3 * np.cos(np.pi * X) * np.sin(np.pi * Y) + 0.2 * (1 - Y)
    model.markers.fields["T"][:] = it.to_markers(T, g, "centres", model.markers)
    return it.to_grid(model.markers, "T", g, "centres") - T


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=65)
    ap.add_argument("--per-cell", type=int, default=16)
    ap.add_argument("--schemes", nargs="+", default=["mic", "sph-cubic", "mls"])
    args = ap.parse_args()
    print(f"{args.nodes} x {args.nodes} nodes, {args.per_cell} markers a cell; T in [0, 1]")
    print(f"{'layout':<9} {'scheme':<10} {'rms':>9} {'max':>9} {'max inside':>11}")
    for layout in LAYOUTS:
        for scheme in args.schemes:
            d = round_trip(scheme, layout, args.nodes, args.per_cell)
            print(f"{layout:<9} {scheme:<10} {np.sqrt(np.mean(d ** 2)):>9.2e} {np.abs(d).max():>9.2e} "
                  f"{np.abs(d[2:-2, 2:-2]).max():>11.2e}")


if __name__ == "__main__":
    main()
