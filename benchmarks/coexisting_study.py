"""The coexisting-states study of docs/dynamics.md ("Basins", "Stop and start"): the basin
maps at Phi = 2.25 and 2.5 and the stop-and-start ramps at the Phi of Fig. 4
(figures/beyond_basins.py, figures/beyond_hysteresis.py), beside the phase search.

    python benchmarks/coexisting_study.py [--store FILE] [--workers 2] [--out DIR]
                                          [--grids full|quick] [--phase quick|full]

The grids are the figure modules' full (default) or quick ones; the phase boundaries are
searched with the quick preset of `bumpyline reproduce` by default (200 line balls,
launches 0.1, 0.3, 1 m/s, resolution 0.004), the full one on request.  Writes
DIR/beyond_basins.png/.pdf and DIR/beyond_hysteresis.png/.pdf and prints (and writes to
benchmarks/results/coexisting_study.txt) one line per finding, headed by the command and the
model version.  Every run is kept in the store, so a second call computes nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from bumpyline.engine import MODEL_VERSION
from bumpyline.figures import _common as C
from bumpyline.figures import beyond_basins as BA
from bumpyline.figures import beyond_hysteresis as HY


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--store", default="coexisting_study.sqlite")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="coexisting_study")
    p.add_argument("--grids", choices=("full", "quick"), default="full")
    p.add_argument("--phase", choices=("full", "quick"), default="quick")
    p.add_argument("--only", choices=("basins", "hysteresis"), default=None)
    p.add_argument("--e-n", type=float, default=None,
                   help="the basins at another e_n than 0.7 (with --only basins)")
    a = p.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    lines = [f"# python benchmarks/coexisting_study.py {' '.join(argv)}",
             f"# model version {MODEL_VERSION}; hybrid integrator; load average "
             f"{os.getloadavg()[0]:.2f} (2 cores, shared)"]
    quick, pq = a.grids == "quick", a.phase == "quick"
    with C.Runner(a.store, workers=a.workers) as r:
        if a.only in (None, "basins"):
            t0 = time.perf_counter()
            d = BA.data(quick, r, phase_quick=pq, e_n=a.e_n)
            BA.make(a.out if a.e_n is None else f"{a.out}/e_n{a.e_n:g}", data=d)
            st = d["settings"]
            lines += ["", f"basins ({st['line_balls']} line balls; launches v_x0 = "
                      f"{st['factors']} x v̄, spins {st['spins']}; {time.perf_counter() - t0:.0f}"
                      f" s, load {os.getloadavg()[0]:.2f}):"]
            lines += ["  " + x for x in BA.measured(d)]
            for phi, m in d["maps"].items():
                lines.append(f"  map Phi = {phi:g}: " + json.dumps(
                    {"sin_theta": m.sin_theta.tolist(), "state": m.state.tolist()}))
            # the fast launches on a line 4 times longer: do they brake, or stay fast?
            from bumpyline import dynamics as D

            phi = min(d["maps"])
            m = d["maps"][phi]
            long = D.basins(r.scenario(phi=phi, e_n=d["e_n"]), m.sin_theta[1:].tolist(),
                            factors=(8, 12, 20), spins=(0.0, 1.0),
                            line_balls=4 * st["line_balls"], store=r.store, workers=a.workers)
            lines.append(f"  fast launches at Phi = {phi:g} on {long.line_balls} line balls "
                         "(state, final v_x / v̄; factors 8, 12, 20; spins 0, 1):")
            for i, x in enumerate(long.sin_theta):
                for j, w in enumerate(long.spins):
                    lines.append(f"    sin theta = {x:g}, spin {w:g}: " + ", ".join(
                        f"{c} {fv / long.steady_velocity[i]:.2g}" for c, fv in
                        zip(long.state[i, j], long.final_velocity[i, j])))
        if a.only in (None, "hysteresis"):
            t0 = time.perf_counter()
            d = HY.data(quick, r, phase_quick=pq)
            HY.make(a.out, data=d)
            lines += ["", f"stop and start ({d['settings']}; {time.perf_counter() - t0:.0f} s,"
                      f" load {os.getloadavg()[0]:.2f}):"]
            lines += ["  " + x for x in HY.measured(d)]
    text = "\n".join(lines) + "\n"
    print(text)
    name = "coexisting_study.txt" if a.only is None else f"coexisting_study_{a.only}.txt"
    if a.e_n is not None:
        name = name.replace(".txt", f"_e_n{a.e_n:g}.txt")
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", name)
    with open(path, "w") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
