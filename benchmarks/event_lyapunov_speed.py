"""The impact map's largest exponent per impact against the speed (docs/dynamics.md, "The
bouncing regime, event-driven"): the speed grows along a run, so the running mean of the
exponent keeps rising; the log stretch per impact binned by the speed before the impact is the
converged quantity.

    python benchmarks/event_lyapunov_speed.py [--points 2.25:0.5,2.25:0.9] [--launches 3]
        [--impacts 200] [--out benchmarks/results/event_lyapunov_speed.txt]

Launches as the study's (sin theta = 0.25, vx0 = 20 m/s, vy0 = 0.02 i), FD step
IMPACT_FD_STEP; per speed bin: the mean log stretch, its standard error (the stretches are
nearly uncorrelated: lambda_1 - lambda_2 ~ 8 per impact) and the count; and the same at half
the step, on the same trajectories.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from bumpyline import Scenario
from bumpyline.dynamics import IMPACT_FD_STEP, ImpactMap, impact_lyapunov, launch_state
from bumpyline.engine import MODEL_VERSION

EDGES = (20.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", default="2.25:0.5,2.25:0.9")
    ap.add_argument("--launches", type=int, default=3)
    ap.add_argument("--impacts", type=int, default=200)
    ap.add_argument("--out", default="benchmarks/results/event_lyapunov_speed.txt")
    a = ap.parse_args(argv)
    lines = [f"# python benchmarks/event_lyapunov_speed.py --points {a.points} --launches "
             f"{a.launches} --impacts {a.impacts}",
             f"# model version {MODEL_VERSION}; start load {os.getloadavg()[0]:.2f} (2 shared "
             f"cores), {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"]
    t0 = time.time()
    for pair in a.points.split(","):
        phi, e_n = (float(v) for v in pair.split(":"))
        m = ImpactMap.from_scenario(Scenario(phi=phi, e_n=e_n, sin_theta=0.25))
        per_h = {}
        for h in (IMPACT_FD_STEP, 0.5 * IMPACT_FD_STEP):
            ls, vs = [], []
            for i in range(a.launches):
                s0 = launch_state(m, 20.0, 0.02 * i)
                r = impact_lyapunov(m, s0, a.impacts, h=h)
                n = r["impacts"]
                ls.append(r["logs"][:, 0])
                vs.append(np.concatenate([[math.hypot(s0[2], s0[3])], r["speed"][:-1]])[:n])
            per_h[h] = (np.concatenate(ls), np.concatenate(vs))
        lines.append(f"phi={phi:g} e_n={e_n:g}: log stretch per impact by the speed before it "
                     f"(m/s): mean +- error (count) at h = {IMPACT_FD_STEP:g}; at h/2")
        for lo, hi in zip(EDGES[:-1], EDGES[1:]):
            cells = []
            for lg, v in per_h.values():
                sel = (v >= lo) & (v < hi)
                cells.append(f"{lg[sel].mean():.3f} +- {lg[sel].std(ddof=1) / math.sqrt(sel.sum()):.2f}"
                             f" ({sel.sum()})" if sel.sum() > 2 else "-")
            lines.append(f"   {lo:6.0f}-{hi:<6.0f} " + ";  ".join(cells))
        lg, v = per_h[IMPACT_FD_STEP]
        slope, icpt = np.polyfit(np.log(v), lg, 1)
        lines.append(f"   fit: log stretch = {icpt:.3g} + {slope:.3g} ln(v / (m/s))")
        print("\n".join(lines[-(len(EDGES) + 1):]), flush=True)
    lines.append(f"# wall {time.time() - t0:.0f} s, end load {os.getloadavg()[0]:.2f}")
    with open(a.out, "w") as f:
        f.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
