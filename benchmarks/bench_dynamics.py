"""Benchmark of `bumpyline.dynamics`: a periodic orbit with its multipliers, and a bifurcation
diagram.

    python benchmarks/bench_dynamics.py [--repeat 5] [--points 200] [--line-balls 2000]
                                        [--workers 2] [--skip-diagram] [--out FILE]

Targets (docs/dynamics.md): a periodic orbit with its Floquet multipliers in under 2 s; a
bifurcation diagram of 200 inclinations x 2000 line balls in under 5 minutes on 2 cores.

1. `find_orbit` at three points of region B (Phi = 2.25, e_n = 0.3 and 0.7, and the rolling
   e_n = 0.05, mu = 0.5; the Gear and the hybrid integrators), each --repeat times after one
   warm-up call (numba's compiled kernel loaded): the median wall time, the one-pitch runs
   it took and the largest multiplier.
2. `bifurcation` of Phi = 2.25, e_n = 0.7 (hybrid), sin theta from 0.02 to 0.30 on --points
   inclinations x --line-balls line balls, through `run_scenarios` with --workers processes
   and a fresh temporary store (nothing cached): its wall time, once (it is long).

The header records the command, the model version and the load average: the machine may be
shared, and the numbers then are upper bounds.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

from bumpyline import Scenario
from bumpyline import dynamics as D
from bumpyline.engine import MODEL_VERSION

ORBITS = {
    "rolling e_n=0.05 mu=0.5 gear": Scenario(sin_theta=0.06, e_n=0.05, mu=0.5),
    "e_n=0.3 gear": Scenario(sin_theta=0.06, e_n=0.3),
    "e_n=0.3 hybrid": Scenario(sin_theta=0.06, e_n=0.3, integrator="hybrid"),
    "e_n=0.7 sin=0.04 hybrid": Scenario(sin_theta=0.04, e_n=0.7, integrator="hybrid"),
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--points", type=int, default=200)
    p.add_argument("--line-balls", type=int, default=2000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--skip-diagram", action="store_true")
    p.add_argument("--out", default=None, help="also write the report to this file")
    a = p.parse_args(argv)
    lines = [f"# python benchmarks/bench_dynamics.py {' '.join(argv or sys.argv[1:])}",
             f"# model version {MODEL_VERSION}; load average {os.getloadavg()[0]:.2f} "
             f"(2 cores, shared)", ""]

    def say(text):
        print(text, flush=True)
        lines.append(text)

    for line in lines:
        print(line)
    say("find_orbit (period, |mu|max, Newton steps, one-pitch runs; wall: median of repeats)")
    for name, s in ORBITS.items():
        D.find_orbit(s)  # warm-up: the compiled kernel is loaded once per process
        walls = []
        for _ in range(a.repeat):
            t = time.perf_counter()
            o = D.find_orbit(s)
            walls.append(time.perf_counter() - t)
        say(f"  {name:28s} period {o.period}, |mu| = {o.max_multiplier:.4f}, "
            f"{o.iterations} steps, {o.evaluations} runs: median {statistics.median(walls):.3f} "
            f"s (min {min(walls):.3f}, max {max(walls):.3f}; target < 2 s)")
    if not a.skip_diagram:
        grid = np.linspace(0.02, 0.30, a.points)
        base = Scenario(phi=2.25, e_n=0.7, integrator="hybrid")
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            b = D.bifurcation(base, grid, line_balls=a.line_balls, last=200,
                              store=os.path.join(tmp, "runs.sqlite"), workers=a.workers)
            wall = time.perf_counter() - t
        regimes = {r: b.regime.count(r) for r in ("A", "B", "C", "?")}
        say(f"bifurcation Phi=2.25 e_n=0.7 hybrid: {a.points} inclinations x {a.line_balls} "
            f"line balls, {a.workers} workers: {wall:.1f} s (target < 300 s); regimes "
            f"{regimes}; measured sin theta_BC = {b.measured_sin_theta_bc:.4g}")
    if a.out:
        with open(a.out, "w", encoding="utf-8") as fh:
            fh.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
