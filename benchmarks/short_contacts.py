"""Short contacts at high speed: Gear and the hybrid converged in dt, with and without sub-steps.

    python benchmarks/short_contacts.py [--line-balls 2000] [--speeds 20,30,40] [--long N] [--out FILE]

At Phi = 2.25, e_n = 0.5, sin theta = 0.25 (the bouncing regime; the paper's other parameters),
a ball launched at each speed runs `--line-balls` line balls with the runaway stop lifted
(runaway_flight 1e6 pitches, runaway_speedup 1e3), at the default dt and at dt/2, dt/4, dt/8,
for Gear and the hybrid, twice: with the short-contact rule off (P_SHORT_Q2 = inf: model
version 6's trajectories, the baseline) and on (the default: docs/model.md, "Short
contacts").  Each row gives, relative to that integrator's dt/16 run with the rule on (the
dt -> 0 limit; its rule-off dt/16 run is shown beside it, to see that the two limits agree):
the mean speed x/t over the run, the impacts per line ball, and the energy books' relative
error.  The criterion, fixed before the runs (the tracker's "done when"): at the default dt,
within 1 % of the limit in v and in the impacts per line ball, books closed to 1e-3.

The output starts with the command, the model version and the machine load.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from contextlib import contextmanager

import bumpyline._kernel as K
from bumpyline import Scenario, simulate
from bumpyline.engine import MODEL_VERSION

DIVS = (1, 2, 4, 8)


@contextmanager
def rule(on: bool):
    """The short-contact rule on (the default) or off (the engine writes P_SHORT_Q2 from
    SHORT_SPEED: an infinite speed never sub-steps, model version 6's kernel path)."""
    old = K.SHORT_SPEED
    if not on:
        K.SHORT_SPEED = float("inf")
    try:
        yield
    finally:
        K.SHORT_SPEED = old


def measure(integrator: str, v0: float, div: int, on: bool, line_balls: int) -> dict:
    base = Scenario(phi=2.25, e_n=0.5, sin_theta=0.25, vx0=v0, integrator=integrator,
                    line_balls=line_balls, runaway_flight=1e6, runaway_speedup=1e3,
                    max_time=1e3)
    s = dataclasses.replace(base, dt=base.dt_default / div) if div != 1 else base
    with rule(on):
        run = simulate(s, progress=False)
    rec = run.record
    return {"v": rec.final["x"] / rec.simulated_time,
            "ipl": len(rec.impacts) / max(rec.line_balls_passed, 1),
            "err": run.analysis.energy_error, "ok": run.analysis.energy_ok,
            "wall": rec.wall_time,
            "termination": rec.termination}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--line-balls", type=int, default=2000)
    ap.add_argument("--speeds", default="20,30,40")
    ap.add_argument("--integrators", default="gear,hybrid")
    ap.add_argument("--long", type=int, default=0,
                    help="also a launch at 35 m/s over this many line balls (0: none), at dt and "
                         "dt/4, the rule off and on, with the energy guard's verdict")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    lines = [f"$ python benchmarks/short_contacts.py {' '.join(sys.argv[1:] if argv is None else argv)}",
             f"model version {MODEL_VERSION}; load average {os.getloadavg()[0]:.1f} at the start; "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
             "Phi = 2.25, e_n = 0.5, sin theta = 0.25, runaway stop lifted; "
             f"{args.line_balls} line balls; dt = the default dt (t_c/50 or tau_eff/10)",
             "dv, dipl: relative to the dt/16 run with the rule on; err: the books' relative "
             "error; pass: |dv| <= 1 %, |dipl| <= 1 %, err <= 1e-3",
             f"{'integrator':10} {'v0':>5} {'rule':4} {'dt':>5} {'v m/s':>8} {'dv':>8} "
             f"{'ipl':>6} {'dipl':>8} {'err':>8} {'wall s':>7}  pass"]
    print("\n".join(lines), flush=True)
    for integrator in args.integrators.split(","):
        for v0 in (float(v) for v in args.speeds.split(",")):
            ref = measure(integrator, v0, 16, True, args.line_balls)
            ref_off = measure(integrator, v0, 16, False, args.line_balls)
            row = (f"{integrator:10} {v0:5.0f} limit: v {ref['v']:.4f} m/s, ipl {ref['ipl']:.4f} "
                   f"(rule off at dt/16: v {ref_off['v'] / ref['v'] - 1:+.2%}, ipl "
                   f"{ref_off['ipl']:.4f})")
            print(row, flush=True)
            lines.append(row)
            for on in (False, True):
                for div in DIVS:
                    r = measure(integrator, v0, div, on, args.line_balls)
                    dv = r["v"] / ref["v"] - 1.0
                    dipl = r["ipl"] / ref["ipl"] - 1.0
                    ok = abs(dv) <= 0.01 and abs(dipl) <= 0.01 and r["err"] <= 1e-3
                    row = (f"{integrator:10} {v0:5.0f} {'on' if on else 'off':4} "
                           f"{'dt' if div == 1 else f'dt/{div}':>5} {r['v']:8.4f} {dv:+8.2%} "
                           f"{r['ipl']:6.3f} {dipl:+8.2%} {r['err']:8.1e} {r['wall']:7.3f}  "
                           f"{'yes' if ok else 'NO'}")
                    print(row, flush=True)
                    lines.append(row)
    if args.long:
        row = (f"long runs: vx0 = 35 m/s, {args.long} line balls (the runaway stop lifted); "
               "energy_ok: the run's energy guard (analysis.energy_ok)")
        print(row, flush=True)
        lines.append(row)
        for integrator in args.integrators.split(","):
            for on in (False, True):
                for div in (1, 4):
                    r = measure(integrator, 35.0, div, on, args.long)
                    row = (f"{integrator:10} {35:5.0f} {'on' if on else 'off':4} "
                           f"{'dt' if div == 1 else f'dt/{div}':>5} {r['v']:8.4f} "
                           f"ipl {r['ipl']:6.3f} err {r['err']:8.1e} energy_ok {r['ok']} "
                           f"wall {r['wall']:6.2f} s")
                    print(row, flush=True)
                    lines.append(row)
    if args.out:
        with open(args.out, "w") as f:
            f.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
