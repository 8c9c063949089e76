"""Benchmark of the marker <-> grid interpolators against the cost of streaming the markers.

For each marker count (random layout, default 1 and 4 million) on a 201 x 201 grid
this prints, after JIT warm-up and as the best of ``--repeats`` runs:

* the time to stream the marker arrays once (a numba parallel sum over x, y and
  the value array: the memory-bandwidth floor of any method that reads them);
* the counting sort (:meth:`fdmm.markers.Markers.sort`) from a shuffled order and the
  re-sort of already sorted markers (the per-step case);
* ``to_grid`` (one field, at nodes and at cell centres) and ``to_markers`` (nodes)
  for every registered scheme, with ratios to streaming and to ``mic``;
* the 4M / 1M time ratio per scheme (linear growth: between 3.4 and 4.6).

All measurements run in interleaved rounds (every task once per round) and the best
round counts, so a busy spell of a shared machine does not spoil one task's repeats.

Targets (PASS / FAIL, not asserted): ``mic`` ``to_grid`` within 8x of streaming; every
other scheme within 5x of ``mic``; linear growth. Run::

    python benchmarks/markers.py [--millions 1 4] [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numba
import numpy as np
from numba import njit, prange

from fdmm import interpolators
from fdmm.grid import Grid
from fdmm.markers import Markers


@njit(parallel=True, cache=True)
def stream(x, y, v):
    """Read every marker's x, y and value once (parallel sum)."""
    s = 0.0
    for i in prange(x.size):
        s += x[i] + y[i] + v[i]
    return s


def best_of(fn, repeats: int) -> float:
    """Best wall time of ``repeats`` calls after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def best_interleaved(tasks: dict, rounds: int) -> dict:
    """Best time of each task over ``rounds`` rounds that run every task once (after a warm-up).

    Interleaving spreads a busy spell of the machine over all tasks instead of
    spoiling every repeat of one of them.
    """
    for fn in tasks.values():
        fn()
    best = {key: float("inf") for key in tasks}
    for _ in range(rounds):
        for key, fn in tasks.items():
            t0 = time.perf_counter()
            fn()
            best[key] = min(best[key], time.perf_counter() - t0)
    return best


def run(millions: list[float], nodes: int, repeats: int) -> dict:
    """Time streaming, sorting and every scheme for each marker count (see the module docstring)."""
    grid = Grid(nodes, nodes)
    results: dict = {"grid": [nodes, nodes], "threads": numba.get_num_threads(), "rounds": repeats, "sizes": {}}
    field = grid.sample(lambda X, Y: np.sin(2 * np.pi * X) * np.cos(2 * np.pi * Y) + 2.0, "nodes")
    out_n = grid.zeros("nodes")
    out_c = grid.zeros("centres")
    schemes = {name: interpolators.create(name, {"empty": "nearest"}) for name in interpolators.available()}
    tasks: dict = {}
    meta: dict = {}
    for mil in millions:
        key = str(mil)
        per_cell = max(1, int(round(mil * 1e6 / grid.ncells)))
        markers = Markers.seed(grid, per_cell, "random", seed=1)
        n = len(markers)
        shuffled = np.random.default_rng(2).permutation(n)
        x0, y0 = markers.x[shuffled], markers.y[shuffled]
        scratch = Markers(x0, y0)

        def sort_shuffled(scratch=scratch, x0=x0, y0=y0):
            scratch.x = x0
            scratch.y = y0
            scratch.sort(grid)

        markers.sort(grid)
        v = np.sin(2 * np.pi * markers.x) * np.cos(2 * np.pi * markers.y) + 2.0
        out_m = np.empty(n)
        meta[key] = {"markers": n, "per_cell": per_cell}
        tasks[(key, "stream")] = lambda m=markers, v=v: stream(m.x, m.y, v)
        tasks[(key, "sort_shuffled")] = sort_shuffled
        tasks[(key, "resort")] = lambda m=markers: m.sort(grid)
        for name, s in schemes.items():
            tasks[(key, name, "to_grid_nodes")] = lambda s=s, m=markers, v=v: s.to_grid(m, v, grid, "nodes", out=out_n)
            tasks[(key, name, "to_grid_centres")] = (
                lambda s=s, m=markers, v=v: s.to_grid(m, v, grid, "centres", out=out_c))
            tasks[(key, name, "to_markers_nodes")] = (
                lambda s=s, m=markers, o=out_m: s.to_markers(field, grid, "nodes", m, out=o))
    best = best_interleaved(tasks, repeats)
    for key, info in meta.items():
        info.update({what: best[(key, what)] for what in ("stream", "sort_shuffled", "resort")})
        info["schemes"] = {name: {what: best[(key, name, what)]
                                  for what in ("to_grid_nodes", "to_grid_centres", "to_markers_nodes")}
                           for name in schemes}
        results["sizes"][key] = info
    return results


def report(res: dict) -> list[str]:
    """Format the results and the PASS/FAIL lines."""
    lines = [f"grid {res['grid'][0]} x {res['grid'][1]}, {res['threads']} numba threads, best of "
             f"{res['rounds']} interleaved rounds, JIT excluded"]
    targets = []
    for key, r in res["sizes"].items():
        s = r["stream"]
        lines.append("")
        lines.append(f"{r['markers']:,} markers ({r['per_cell']} per cell, random layout)")
        lines.append(f"  stream x, y, v once      {1e3 * s:8.2f} ms")
        ts = r["sort_shuffled"]
        lines.append(f"  sort (from shuffled)     {1e3 * ts:8.2f} ms  ({ts / s:5.1f}x stream)")
        lines.append(f"  re-sort (already sorted) {1e3 * r['resort']:8.2f} ms  ({r['resort'] / s:5.1f}x stream)")
        lines.append(f"  {'scheme':14s} {'to_grid nodes':>14s} {'/stream':>8s} {'/mic':>6s} {'centres':>10s} "
                     f"{'/mic':>6s} {'to_markers':>11s} {'/stream':>8s} {'/mic':>6s}")
        mic = r["schemes"]["mic"]
        for name, t in r["schemes"].items():
            lines.append(f"  {name:14s} {1e3 * t['to_grid_nodes']:11.2f} ms {t['to_grid_nodes'] / s:8.1f} "
                         f"{t['to_grid_nodes'] / mic['to_grid_nodes']:6.2f} {1e3 * t['to_grid_centres']:7.2f} ms "
                         f"{t['to_grid_centres'] / mic['to_grid_centres']:6.2f} "
                         f"{1e3 * t['to_markers_nodes']:8.2f} ms {t['to_markers_nodes'] / s:8.1f} "
                         f"{t['to_markers_nodes'] / mic['to_markers_nodes']:6.2f}")
        for loc in ("to_grid_nodes", "to_grid_centres"):
            ratio = mic[loc] / s
            targets.append((f"{key}M: mic {loc.replace('_', ' ')} within 8x of streaming: {ratio:.1f}x", ratio <= 8.0))
        for name, t in r["schemes"].items():
            if name == "mic":
                continue
            for loc in ("to_grid_nodes", "to_grid_centres", "to_markers_nodes"):
                ratio = t[loc] / mic[loc]
                targets.append((f"{key}M: {name} {loc.replace('_', ' ')} within 5x of mic: {ratio:.2f}x",
                                ratio <= 5.0))
    keys = list(res["sizes"])
    if len(keys) >= 2:
        a, b = res["sizes"][keys[0]], res["sizes"][keys[-1]]
        nratio = b["markers"] / a["markers"]
        lines.append("")
        lines.append(f"growth {keys[-1]}M / {keys[0]}M (marker ratio {nratio:.2f}):")
        lo, hi = 3.4 * nratio / 4.0, 4.6 * nratio / 4.0
        for what in ("sort_shuffled", "resort"):
            g = b[what] / a[what]
            lines.append(f"  {what:14s} {g:5.2f}")
        for name in b["schemes"]:
            gs = {loc: b["schemes"][name][loc] / a["schemes"][name][loc] for loc in b["schemes"][name]}
            lines.append(f"  {name:14s} " + "  ".join(f"{loc} {g:5.2f}" for loc, g in gs.items()))
            for loc, g in gs.items():
                targets.append((f"growth {name} {loc.replace('_', ' ')}: {g:.2f} in [{lo:.2f}, {hi:.2f}]",
                                lo <= g <= hi))
    lines.append("")
    lines.append("targets:")
    for text, ok in targets:
        lines.append(f"  {'PASS' if ok else 'FAIL'}  {text}")
    return lines


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--millions", type=float, nargs="+", default=[1.0, 4.0], help="marker counts, in millions")
    ap.add_argument("--nodes", type=int, default=201, help="basic nodes per axis")
    ap.add_argument("--repeats", type=int, default=7, help="interleaved rounds; the best of them is reported")
    ap.add_argument("--json", help="also write the raw timings to this JSON file")
    args = ap.parse_args(argv)
    res = run(args.millions, args.nodes, args.repeats)
    print("\n".join(report(res)))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
