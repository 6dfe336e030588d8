"""The return-map study of docs/dynamics.md: bifurcation diagrams and theta_BC predicted from
the period-1 orbit beside the measured one (figures/beyond_bifurcation.py), and the braking
of fast launches (`bumpyline.dynamics.braking`).

    python benchmarks/dynamics_study.py full|quick [--store FILE] [--workers 2] [--out DIR]
    python benchmarks/dynamics_study.py bouncing [--store FILE] [--workers 2] [--out DIR]

The first form writes DIR/beyond_bifurcation.png/.pdf, the second (the bouncing regime,
figures/beyond_bouncing.py: runs of 1e5 line balls with the runaway stop lifted, each with
dt / 2 and k_n x 10) DIR/beyond_bouncing.png/.pdf; both print (and writes to
benchmarks/results/dynamics_study_MODE.txt) one line per finding, headed by the command and
the model version.  Every run is kept in the store, so a second call computes only the
orbits (seconds each).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from bumpyline.engine import MODEL_VERSION
from bumpyline.figures import _common as C
from bumpyline.figures import beyond_bifurcation as B


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=("full", "quick", "bouncing"))
    p.add_argument("--store", default="dynamics_study.sqlite")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="dynamics_study")
    a = p.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    lines = [f"# python benchmarks/dynamics_study.py {' '.join(argv)}",
             f"# model version {MODEL_VERSION}; load average {os.getloadavg()[0]:.2f} "
             "(2 cores, shared)"]
    t0 = time.perf_counter()
    if a.mode == "bouncing":
        from bumpyline.figures import beyond_bouncing as BO

        with C.Runner(a.store, workers=a.workers) as r:
            d = BO.data(False, r)
            BO.make(a.out, data=d)
        lines += ["", f"the bouncing regime ({BO.INTEGRATOR}, epsilon = 0, mu = 0.13, launch "
                  f"0.3 m/s, {d['line_balls']} line balls, runaway stop lifted):"]
        lines += ["  " + x for x in BO.measured(d)]
        return _finish(lines, t0, a.mode)
    with C.Runner(a.store, workers=a.workers) as r:
        d = B.data(a.mode == "quick", r)
        B.make(a.out, data=d)
        lines += ["", "theta_BC (hybrid integrator, epsilon = 0, mu = 0.13, launch 0.3 m/s; "
                  "measured: bumpyline.phase.PlateauOnset on each run of the grid):"]
        lines += ["  " + x for x in B.measured(d)]
        ratios = [row["predicted"] / row["measured"] for row in d["table"]
                  if math.isfinite(row["predicted"]) and math.isfinite(row["measured"])]
        lines.append(f"  ratio predicted / measured: min {min(ratios):.3f}, median "
                     f"{float(np.median(ratios)):.3f}, max {max(ratios):.3f} "
                     f"({len(ratios)} of {len(d['table'])} points)")
        from bumpyline.figures import beyond_braking as BR

        db = BR.data(a.mode == "quick", r)
        BR.make(a.out, data=db)
        lines += ["", f"braking, Phi = {BR.PHI:g}, e_n = {BR.E_N:g}, launches at "
                  f"{tuple(float(f) for f in db['braking'].factors)} x v̄, steady within "
                  f"{100 * db['braking'].tolerance:g} % (figures/beyond_braking.py):"]
        lines += ["  " + x for x in BR.measured(db)]
    return _finish(lines, t0, a.mode)


def _finish(lines, t0, mode) -> int:
    lines.append(f"\nelapsed {time.perf_counter() - t0:.0f} s; load average "
                 f"{os.getloadavg()[0]:.2f} at the end")
    text = "\n".join(lines) + "\n"
    print(text)
    res = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                       f"dynamics_study_{mode}.txt")
    with open(res, "w", encoding="utf-8") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
