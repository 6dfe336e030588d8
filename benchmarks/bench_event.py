"""Side-by-side benchmark: the event-driven integrator, the hybrid and Gear on the same
bouncing runs (docs/event.md, "Cost").

    python benchmarks/bench_event.py [--repeat 5] [--line-balls 2000]
        [--out benchmarks/results/bench_event.txt]

The runs: Phi = 2.25, e_n = 0.5, sin theta = 0.25 (the paper's other parameters), launched at
vx0 = 20 and 35 m/s, the runaway stop lifted (runaway_flight = 1e9), --line-balls line balls.
Each integrator runs each launch --repeat times, interleaved in one loop (a slow spell of the
shared machine hits all alike), after one warm-up run each (the compile is not counted).
Reported: the median wall time per simulated second, its ratio to the event run's, and the
run's agreement: the final windowed v_x, the mean v_x and the impacts per line ball; for Gear
and the hybrid also at dt / 8 (their own dt -> 0 limit).  The soft model (Gear, hybrid) at the
default k_n is not the rigid limit the event run is (docs/event.md, "The rigid limit"): the
agreement columns show by how much, not an error of either.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

from bumpyline import Scenario, simulate
from bumpyline.engine import MODEL_VERSION

POINT = dict(phi=2.25, e_n=0.5, sin_theta=0.25, runaway_flight=1e9)
SPEEDS = (20.0, 35.0)
CASES = (("event", 1), ("hybrid", 1), ("gear", 1), ("hybrid", 8), ("gear", 8))


def run(integrator, dt_div, vx0, line_balls):
    s = Scenario(**POINT, vx0=vx0, line_balls=line_balls, integrator=integrator)
    if dt_div != 1:
        s = Scenario(**POINT, vx0=vx0, line_balls=line_balls, integrator=integrator,
                     dt=s.timestep / dt_div)
    return simulate(s, progress=False)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--line-balls", type=int, default=2000)
    p.add_argument("--out", default="benchmarks/results/bench_event.txt")
    a = p.parse_args(argv)
    lines = [f"# python benchmarks/bench_event.py --repeat {a.repeat} --line-balls "
             f"{a.line_balls}",
             f"# model version {MODEL_VERSION}; load before: "
             f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}",
             f"# point {POINT}; medians of {a.repeat} interleaved runs, compile excluded", ""]
    for case in CASES:  # warm-up: compile (or load) every loop first
        run(*case, SPEEDS[0], 5)
    for vx0 in SPEEDS:
        walls = {case: [] for case in CASES}
        last = {}
        for _ in range(a.repeat):
            for case in CASES:
                r = run(*case, vx0, a.line_balls)
                walls[case].append(r.wall_time / r.simulated_time)
                last[case] = r
        lines.append(f"## vx0 = {vx0:g} m/s, {a.line_balls} line balls")
        lines.append("integrator    dt      wall/sim s   x event   steps     flights  "
                     "v_end (m/s)  mean v_x  impacts/ball  energy_error")
        ref = statistics.median(walls[CASES[0]])
        for case in CASES:
            r = last[case]
            d = r.to_dict()
            w = statistics.median(walls[case])
            lines.append(f"{case[0]:12s}  dt/{case[1]:<3d}  {w:.3g}  {w / ref:8.3g}  "
                         f"{d['steps']:8d}  {d['flights']:7d}  {d['final_velocity']:9.4g}  "
                         f"{d['mean_vx']:8.4g}  {d['impacts_per_line_ball']:10.4g}  "
                         f"{d['energy_error']:.2g}")
            print(lines[-1], flush=True)
        lines.append("")
    lines.append(f"# load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
