#!/usr/bin/env python3
"""The dense disordered plane as built for the runs: build time, coverage, psi_6, g(r).

For each coverage, the default tile (1024 x 64 sphere diameters, r = 5 mm, epsilon = 0) is
built with `bumpyline.plane.dense_tile` (seed 0 and more), timed (CPU and wall, median of the
repeats; a first build compiles the kernel and is not counted), and measured: the smallest
centre distance over 2 r, the local and global hexatic order (`hexatic_order`), the deepest
hole, and the pair correlation g(r) (`pair_correlation`).  The sparse RSA plane at 0.53 is
measured beside it.  Writes a results file and the figure docs/img/dense_plane_gr.png
(docs/plane.md, "The dense plane").

    python benchmarks/dense_plane_gr.py --out benchmarks/results/dense_plane.txt \
        --figure docs/img/dense_plane_gr.png
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

from bumpyline import MODEL_VERSION
from bumpyline.plane import dense_tile, disordered_tile, hexatic_order, min_gap, pair_correlation
from bumpyline.scenario import TILE_LENGTH_DIAMETERS, TILE_WIDTH_DIAMETERS

R_S = 5e-3


def measure(make, coverage, seed, length, width):
    c0, w0 = time.process_time(), time.perf_counter()
    t = make(coverage, R_S, 2 * R_S, length, width, seed)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    p = t.centres - t.origin
    local, glob = hexatic_order(p, length, width)
    return t, p, cpu, wall, local, glob, min_gap(p, length, width) / (2 * R_S)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--coverages", type=float, nargs="+", default=[0.6, 0.75, 0.8, 0.85])
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0 .. n-1 per coverage")
    ap.add_argument("--out", default=None)
    ap.add_argument("--figure", default=None)
    a = ap.parse_args(argv)
    length, width = TILE_LENGTH_DIAMETERS * 2 * R_S, TILE_WIDTH_DIAMETERS * 2 * R_S
    dense_tile(0.5, R_S, 2 * R_S, 0.2, 0.1, 0)  # compile (cached by numba)
    lines = [f"# python {' '.join(sys.argv)}",
             f"# model version {MODEL_VERSION}; load average {os.getloadavg()[0]:.2f} (2 "
             "cores, shared); default tile 1024 x 64 diameters, r = 5 mm, epsilon = 0",
             "", "packing coverage  spheres  iterations(seed 0)  build cpu s (median; min-max)"
             "  wall s (median)  min dist/2r  psi6 local (mean over seeds; min-max)  psi6 "
             "global  hole/r"]
    curves = {}
    runs = [("rsa", 0.53)] + [("dense", c) for c in a.coverages]
    for packing, c in runs:
        make = dense_tile if packing == "dense" else disordered_tile
        rows = [measure(make, c, seed, length, width) for seed in range(a.seeds)]
        t0 = rows[0][0]
        cpu = [r[2] for r in rows]
        wall = [r[3] for r in rows]
        loc = [r[4] for r in rows]
        glo = [r[5] for r in rows]
        gap = min(r[6] for r in rows)
        lines.append(
            f"{packing:5s} {c:.3f}  {t0.n_spheres:6d}  {t0.iterations:5d}  "
            f"{statistics.median(cpu):.2f} ({min(cpu):.2f}-{max(cpu):.2f})  "
            f"{statistics.median(wall):.2f}  {gap:.6f}  {statistics.mean(loc):.3f} "
            f"({min(loc):.3f}-{max(loc):.3f})  {statistics.mean(glo):.3f}  "
            f"{t0.hole_radius / R_S:.3f}")
        print(lines[-1], flush=True)
        curves[(packing, c)] = pair_correlation(rows[0][1], length, width, 10 * R_S, bins=250)
    rng = np.random.default_rng(0)
    gas = rng.random((40000, 2)) * (length, width)
    lines.append(f"uniform random points: psi6 local {hexatic_order(gas, length, width)[0]:.3f}")
    print(lines[-1])
    text = "\n".join(lines) + "\n"
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text)
    if a.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        for (packing, c), (r, g) in curves.items():
            ax.plot(r / (2 * R_S), g, lw=1.0, label=f"{packing}, coverage {c:g}",
                    ls="--" if packing == "rsa" else "-")
        ax.set_xlabel("r / 2r_s (centre distance in sphere diameters)")
        ax.set_ylabel("g(r)")
        ax.set_xlim(0.8, 5.0)
        ax.axhline(1.0, color="0.6", lw=0.5)
        ax.set_title("Pair correlation of the disordered planes (default tile, seed 0)")
        ax.legend(frameon=False)
        fig.tight_layout()
        os.makedirs(os.path.dirname(a.figure) or ".", exist_ok=True)
        fig.savefig(a.figure, dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())
