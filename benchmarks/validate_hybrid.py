"""Validation of the hybrid integrator against converged constant-timestep Gear.

    python benchmarks/validate_hybrid.py [--line-balls 2000] [--phi PHI ...] [--workers N]
                                         [--store STORE] [--out FILE]

For the regime-B points of the Fig. 2 grid (phi = 1.5, 2.0, 2.5, 3.0), v̄ from the hybrid
integrator at the default dt is compared with Gear at dt/4 (converged: see the dt/2 column), each
averaged over four launch velocities, since single runs of this chaotic motion scatter by a few
tenths of a per cent.  A point counts as regime B when every Gear run at dt/4 is steady B.
Prints a table and the largest deviation (the goal: at most 0.5 % where Gear converges,
docs/hybrid.md).  The output starts with the command, the model version, the bumpyline and
numba versions and the CPU, so a results file says what produced it.  `--phi` (repeatable)
keeps only those rows of the grid: a reduced run, for a machine where the whole grid at 2000
line balls takes too long.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from bumpyline import Scenario

GRID = {
    1.5: (0.07, 0.08, 0.09, 0.10, 0.11, 0.12),
    2.0: (0.05, 0.06, 0.07, 0.08, 0.09, 0.10),
    2.5: (0.04, 0.05, 0.06, 0.07, 0.08, 0.09),
    3.0: (0.04, 0.05, 0.06, 0.07, 0.08),
}
LAUNCHES = (0.2, 0.25, 0.3, 0.35)


def mean_sem(values):
    m = statistics.fmean(values)
    sem = statistics.stdev(values) / len(values) ** 0.5 if len(values) > 1 else float("nan")
    return m, sem


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--line-balls", type=int, default=2000)
    p.add_argument("--phi", type=float, action="append", default=None,
                   help=f"only this row of the grid (one of {sorted(GRID)}; repeatable)")
    p.add_argument("--out", default=None, help="also write the table to this file")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: every core); the runs go through "
                        "bumpyline.sweep.run_scenarios")
    p.add_argument("--store", default=None, help="a store to reuse and fill (optional)")
    args = p.parse_args(argv)
    if args.phi and not set(args.phi) <= set(GRID):
        p.error(f"--phi must be among {sorted(GRID)}; got {args.phi}")
    grid = {phi: sins for phi, sins in GRID.items() if not args.phi or phi in args.phi}
    from bumpyline.engine import provenance
    from bumpyline.sweep import run_scenarios

    prov = provenance()
    command = " ".join(["python benchmarks/validate_hybrid.py", *(argv if argv is not None
                                                                   else sys.argv[1:])])
    lines = [f"# {command}",
             f"# model version {prov['model_version']}, bumpyline {prov['bumpyline_version']}, "
             f"numba {prov['numba_version']}, {prov['cpu']}; "
             f"{time.strftime('%Y-%m-%d %H:%M', time.localtime())}",
             f"# v̄ (m/s), mean over launches vx0 = {LAUNCHES}; +- standard error",
             f"{'phi':>4s} {'sin':>5s} {'gear dt/4':>17s} {'gear dt/2':>9s} {'gear dt':>9s} "
             f"{'hybrid dt':>17s} {'hyb/gear4-1':>11s} {'sigma':>6s}"]
    print("\n".join(lines), flush=True)
    variants = (("g4", "gear", 0.25), ("g2", "gear", 0.5), ("g1", "gear", 1.0),
                ("h", "hybrid", 1.0))
    todo = []
    for phi, sins in grid.items():
        for st in sins:
            dt = Scenario(phi=phi, sin_theta=st).dt_default
            for name, integ, f in variants:
                for v in LAUNCHES:
                    todo.append(((phi, st, name), Scenario(
                        phi=phi, sin_theta=st, vx0=v, integrator=integ, dt=dt * f,
                        line_balls=args.line_balls)))
    start = time.perf_counter()
    summaries = run_scenarios([s for _, s in todo], workers=args.workers, store=args.store)
    by = {}
    for (where, _), d in zip(todo, summaries):
        by.setdefault(where, []).append(d)
    worst = 0.0
    for phi, sins in grid.items():
        for st in sins:
            runs = {name: by[(phi, st, name)] for name, _, _ in variants}

            def vbar(ds):
                return [d["mean_velocity"] for d in ds if d["regime"] == "B"]

            if not all(d["regime"] == "B" and d["steady"] for d in runs["g4"]):
                regimes = "".join(d["regime"] for d in runs["g4"])
                line = f"{phi:4.2f} {st:5.3f}  not regime B for every launch (Gear dt/4: {regimes})"
                print(line, flush=True)
                lines.append(line)
                continue
            g4, e4 = mean_sem(vbar(runs["g4"]))
            g2, _ = mean_sem(vbar(runs["g2"]) or [0.0])
            g1, _ = mean_sem(vbar(runs["g1"]) or [0.0])
            hb = vbar(runs["h"])
            if len(hb) < len(LAUNCHES):
                line = (f"{phi:4.2f} {st:5.3f}  hybrid: "
                        + "".join(d["regime"] for d in runs["h"])
                        + " (a launch trapped or ran away)")
                print(line, flush=True)
                lines.append(line)
                if not hb:
                    continue
            h, eh = mean_sem(hb)
            dev = h / g4 - 1.0
            sig = abs(h - g4) / (e4**2 + eh**2) ** 0.5
            worst = max(worst, abs(dev))
            line = (f"{phi:4.2f} {st:5.3f} {g4:9.5f}+-{e4:.5f} {g2:9.5f} {g1:9.5f} "
                    f"{h:9.5f}+-{eh:.5f} {100 * dev:+10.2f}% {sig:6.1f}")
            print(line, flush=True)
            lines.append(line)
    tail = (f"# largest |hybrid / gear(dt/4) - 1| over the regime-B points: {100 * worst:.2f} %"
            f"  ({time.perf_counter() - start:.0f} s wall; load average "
            f"{os.getloadavg()[0]:.1f} at the end)")
    print(tail)
    lines.append(tail)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
