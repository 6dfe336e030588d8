"""theta_AB, theta_BC and theta_2 against the length of the line: the criteria of
docs/sweeps.md ("Criteria") at 200, 1000 and 3000 line balls, Phi = 2.0, 2.25 and 2.5
(paper's parameters otherwise, hybrid integrator), and as the report searches: a scan on
200-ball lines with theta_BC placed on 1000-ball lines (`PhaseSettings.bc_line_balls`).

    python benchmarks/phase_line_length.py --store runs.sqlite [--out results/phase_line_length.txt]
        [--launches 0.1 0.3 1.0] [--workers N] [--epsilon-max 0.2] [--phis 2.25]
        [--lines 200:200 1000:1000]

``--epsilon-max`` runs the same study on the disordered line (spacings uniform in
[0, epsilon_max], the paper's Figs. 3b, 4 and 10; the line is drawn from the scenario's seed,
so every length shares its first line balls); ``--phis`` and ``--lines`` (scan:placement line
balls) choose a subset.

The default launches are the report's (0.1, 0.3, 1 m/s: figures._common.QUICK), so the study
tests the boundaries the report quotes; theta_2 is searched with them (it depends on the line
length by its nature: docs/sweeps.md, "Criteria").  For each search the file also lists, at
the inclinations bracketing theta_BC, the settled launches' whole-ball flight rates, so a
reader sees how far from the threshold each decision was.  Every run is kept in the store,
so a second call computes nothing.  The results file carries the command, the model and
analysis versions, the wall, user and system times and the load average.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from bumpyline import Scenario
from bumpyline.analysis import ANALYSIS_VERSION
from bumpyline.engine import MODEL_VERSION
from bumpyline.phase import Coexistence, PhaseSettings, PlateauOnset, phase_search

PHIS = (2.0, 2.25, 2.5)
#: (line balls of the scan, line balls that place theta_BC)
LINES = ((200, 200), (1000, 1000), (3000, 3000), (200, 1000))
LAUNCHES = (0.1, 0.3, 1.0)


def _rates(r, s):
    p = next(p for p in (r.bc_points or r.points) if p.sin_theta == s)
    out = []
    for v, reg, st, rate in zip(p.launch_velocities, p.regimes, p.steady, p.flight_rates):
        out.append(f"{v:g}:{reg}{'' if st else '~'}{rate:.3f}")
    return f"{s:.4f}[{' '.join(out)}]"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True)
    ap.add_argument("--out", default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--resolution", type=float, default=0.002)
    ap.add_argument("--launches", type=float, nargs="+", default=list(LAUNCHES))
    ap.add_argument("--epsilon-max", type=float, default=0.0,
                    help="the disordered line's epsilon_max (0: the regular line, epsilon = 0)")
    ap.add_argument("--phis", type=float, nargs="+", default=list(PHIS))
    ap.add_argument("--lines", nargs="+", default=[f"{a}:{b}" for a, b in LINES],
                    help="scan:placement line balls, e.g. 200:1000")
    args = ap.parse_args(argv)
    launches = tuple(args.launches)
    lines_nb = [tuple(int(x) for x in t.split(":")) for t in args.lines]
    phis = tuple(args.phis)
    geometry = {"epsilon_max": args.epsilon_max} if args.epsilon_max > 0 else {}
    settings = [PhaseSettings(launch_velocities=launches, resolution=args.resolution,
                              step=0.01, bc=PlateauOnset(), coexist=Coexistence(),
                              bc_line_balls=nb)
                for _, nb in lines_nb for _ in phis]
    bases = [Scenario(phi=phi, line_balls=n, integrator="hybrid", **geometry)
             for n, _ in lines_nb for phi in phis]
    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), os.times()
    res = phase_search(bases, settings, store=args.store, workers=args.workers, progress=False)
    wall, c1 = time.perf_counter() - t0, os.times()
    cpu = (c1.user - c0.user + c1.children_user - c0.children_user,
           c1.system - c0.system + c1.children_system - c0.children_system)
    cmd = " ".join(["python", "benchmarks/phase_line_length.py"] + (argv or sys.argv[1:]))
    lines = [f"# {cmd}",
             f"# model version {MODEL_VERSION}, analysis version {ANALYSIS_VERSION}; launches "
             f"{launches} m/s; step 0.01, resolution {args.resolution:g}; hybrid integrator; "
             f"PlateauOnset(rate={PlateauOnset().rate:g}), Coexistence(tol=0.05); "
             + (f"disordered line, epsilon_max = {args.epsilon_max:g}" if geometry
                else "regular line, epsilon = 0"),
             f"# {wall:.0f} s wall, {cpu[0]:.0f} s user + {cpu[1]:.0f} s sys in this process "
             f"and its finished children (pool workers are not counted); load average "
             f"{load:.2f} at the start (shared 2-core machine)",
             "phi  line_balls  (theta_BC on)  sin_theta_AB        sin_theta_BC        "
             "sin_theta_2         runs  notes"]
    for b, r in zip(bases, res):
        t2 = (f"{r.sin_theta_2:.4f} ± {r.sin_theta_2_err:.4f}" if r.coexistence
              else "= theta_BC      ")
        lines.append(f"{b.phi:<4g} {b.line_balls:>10d}  {r.bc_line_balls:>12d}  "
                     f"{r.sin_theta_AB:.4f} ± {r.sin_theta_AB_err:.4f}"
                     f"   {r.sin_theta_BC:.4f} ± {r.sin_theta_BC_err:.4f}   {t2}   {len(r.runs):4d}  "
                     + "; ".join(n for n in r.notes if not n.startswith("no launch ends")))
    lines.append("# the inclinations bracketing theta_BC: launch:regime (~ not settled) and "
                 "whole-ball flights per pitch")
    for b, r in zip(bases, res):
        lo = r.sin_theta_BC - r.sin_theta_BC_err
        hi = r.sin_theta_BC + r.sin_theta_BC_err
        near = [p.sin_theta for p in (r.bc_points or r.points) if abs(p.sin_theta - lo) < 1e-9
                or abs(p.sin_theta - hi) < 1e-9]
        lines.append(f"# {b.phi:<4g} {b.line_balls:>5d}/{r.bc_line_balls:<5d} "
                     + "  ".join(_rates(r, s) for s in near))
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
