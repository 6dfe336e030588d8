"""Side-by-side benchmark: constant-timestep Gear, the hybrid integrator and LAMMPS.

    python benchmarks/bench_hybrid.py [--repeat 5] [--quick] [--no-lammps] [--json]

All three engines run the same scenario (phi = 2.25, sin theta = 0.08, e_n = 0.7, the paper's
other parameters) on a line of 40 balls; the measurements are interleaved in one loop, so a
slow spell of the shared machine hits all of them alike.  Reported, as medians of --repeat
runs (at least 5 by default):

  - wall time per simulated second, and ns per step where steps exist, with the ratios (for
    bumpyline the kernel's `Run.wall_time`); and the whole run's: the CPU time of the whole
    `simulate` call (the record, its analysis, the packing) per simulated second, against
    LAMMPS's loop time;
  - v̄ from each engine on a longer line (bumpyline 2000 balls, LAMMPS 200), showing they agree;
  - how the cost grows with the simulated time, with the length of the line (40 to 2000 balls)
    and with phi.

LAMMPS is Debian's package (`apt-get install lammps`), driven by benchmarks/lammps/lammps_ref.py
(pair_style gran/hooke with frozen line balls: docs/lammps.md).  Its "Loop time" is used, so
its start-up (~0.35 s) is not counted against it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

from bumpyline import Scenario, simulate

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "lammps"))
try:
    import lammps_ref
except ImportError:  # pragma: no cover
    lammps_ref = None

BASE = dict(phi=2.25, sin_theta=0.08, e_n=0.7)


def have_lammps() -> bool:
    if lammps_ref is None:
        return False
    try:
        lammps_ref.find_lammps()
        return True
    except Exception:  # noqa: BLE001
        return False


def bumpy(integrator, line_balls, **kw):
    c0 = time.process_time()
    run = simulate(Scenario(**{**BASE, **kw}, integrator=integrator, line_balls=line_balls),
                   progress=False)
    cpu = time.process_time() - c0
    return {
        "wall_per_sim_s": run.wall_time / run.simulated_time,
        "whole_cpu_per_sim_s": cpu / run.simulated_time,
        "ns_per_step": 1e9 * run.wall_time / run.steps if run.steps else float("nan"),
        "steps": run.steps,
        "simulated_time": run.simulated_time,
        "mean_velocity": run.mean_velocity,
        "regime": run.regime,
        "contact_fraction": run.contact_fraction,
    }


def lammps(n_line, **kw):
    res = lammps_ref.run_lammps(**{**BASE, **kw}, n_line=n_line)
    return {
        "wall_per_sim_s": res["loop_time"] / res["simulated_time"],
        "whole_cpu_per_sim_s": res["loop_time"] / res["simulated_time"],  # its loop only
        "ns_per_step": res["ns_per_step"],
        "steps": res["steps"],
        "simulated_time": res["simulated_time"],
        "mean_velocity": res["mean_velocity"],
    }


def med(samples, key):
    return statistics.median(s[key] for s in samples)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="fewer scaling points")
    p.add_argument("--no-lammps", action="store_true")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    use_lammps = have_lammps() and not args.no_lammps
    out = {"repeat": args.repeat, "lammps": None}
    if use_lammps:
        out["lammps"] = lammps_ref.lammps_version()

    # warm the numba cache
    for integ in ("gear", "hybrid"):
        bumpy(integ, 5)

    # 1. the headline: 40-ball line, wall time per simulated second, side by side
    head = {"gear": [], "hybrid": [], "lammps": []}
    for _ in range(args.repeat):
        head["gear"].append(bumpy("gear", 35))
        head["hybrid"].append(bumpy("hybrid", 35))
        if use_lammps:
            head["lammps"].append(lammps(40))
    res = {}
    for name, samples in head.items():
        if samples:
            res[name] = {"wall_per_sim_s": med(samples, "wall_per_sim_s"),
                         "whole_cpu_per_sim_s": med(samples, "whole_cpu_per_sim_s"),
                         "ns_per_step": med(samples, "ns_per_step"),
                         "all_wall_per_sim_s": [s["wall_per_sim_s"] for s in samples]}
    ratios = {"gear_over_hybrid": res["gear"]["wall_per_sim_s"] / res["hybrid"]["wall_per_sim_s"]}
    if "lammps" in res:
        ratios["lammps_over_hybrid"] = (res["lammps"]["wall_per_sim_s"]
                                        / res["hybrid"]["wall_per_sim_s"])
        ratios["lammps_over_gear"] = res["lammps"]["wall_per_sim_s"] / res["gear"]["wall_per_sim_s"]
    whole = res["hybrid"]["whole_cpu_per_sim_s"]
    ratios["whole_run_gear_over_hybrid"] = res["gear"]["whole_cpu_per_sim_s"] / whole
    if "lammps" in res:
        ratios["whole_run_lammps_over_hybrid"] = res["lammps"]["whole_cpu_per_sim_s"] / whole
    out["headline_40_balls"] = res
    out["ratios"] = ratios

    # 2. v̄ from each engine on longer lines
    vbar = {"gear_2000": bumpy("gear", 2000)["mean_velocity"],
            "hybrid_2000": bumpy("hybrid", 2000)["mean_velocity"]}
    if use_lammps:
        vbar["lammps_200"] = lammps(200)["mean_velocity"]
    out["mean_velocity"] = vbar

    # 3. scaling: simulated time, line length, phi (median of 3 each)
    reps = 3
    lengths = (40, 300, 2000) if args.quick else (40, 100, 300, 1000, 2000)
    scale_t = {}
    for n in ((50, 400) if args.quick else (50, 200, 800, 3200)):
        s = [bumpy("hybrid", n) for _ in range(reps)]
        g = [bumpy("gear", n) for _ in range(reps)]
        scale_t[n] = {"simulated_time": med(s, "simulated_time"),
                      "hybrid_wall": med(s, "wall_per_sim_s") * med(s, "simulated_time"),
                      "gear_wall": med(g, "wall_per_sim_s") * med(g, "simulated_time")}
    out["cost_vs_simulated_time"] = scale_t
    scale_n = {}
    for n in lengths:
        row = {"hybrid_wall_per_sim_s": med([bumpy("hybrid", n) for _ in range(reps)],
                                            "wall_per_sim_s"),
               "gear_ns_per_step": med([bumpy("gear", n) for _ in range(reps)], "ns_per_step")}
        if use_lammps:
            b = lammps_ref.benchmark_ns_per_step(n_line=n, steps=20000, repeat=reps, **BASE)
            row["lammps_ns_per_step"] = b["ns_per_step_median"]
        scale_n[n] = row
    out["cost_vs_line_length"] = scale_n
    scale_phi = {}
    for phi, st in ((1.5, 0.12), (2.0, 0.08), (2.25, 0.08), (2.5, 0.07), (3.0, 0.06)):
        g = [bumpy("gear", 300, phi=phi, sin_theta=st) for _ in range(reps)]
        h = [bumpy("hybrid", 300, phi=phi, sin_theta=st) for _ in range(reps)]
        scale_phi[f"{phi}/{st}"] = {
            "gear_wall_per_sim_s": med(g, "wall_per_sim_s"),
            "hybrid_wall_per_sim_s": med(h, "wall_per_sim_s"),
            "speedup": med(g, "wall_per_sim_s") / med(h, "wall_per_sim_s"),
            "contact_fraction": med(g, "contact_fraction"),
            "v_gear": med(g, "mean_velocity"), "v_hybrid": med(h, "mean_velocity"),
        }
    out["cost_vs_phi"] = scale_phi

    if args.json:
        print(json.dumps(out, indent=2, default=str))
        return 0
    print(f"side-by-side, phi=2.25, sin(theta)=0.08, e_n=0.7, 40-ball line, median of "
          f"{args.repeat}" + (f"; LAMMPS {out['lammps']}" if out["lammps"] else "; no LAMMPS"))
    print(f"{'engine':10s} {'wall s / simulated s':>22s} {'ns/step':>9s} "
          f"{'whole run cpu s / sim s':>24s}")
    for name, r in res.items():
        print(f"{name:10s} {r['wall_per_sim_s']:22.4g} {r['ns_per_step']:9.1f} "
              f"{r['whole_cpu_per_sim_s']:24.4g}")
    for k, v in ratios.items():
        print(f"ratio {k:22s} {v:8.1f}")
    print("mean velocity (m/s): " + ", ".join(f"{k} {v:.5f}" for k, v in vbar.items()))
    print("cost against simulated time (hybrid, gear wall s):")
    for n, r in scale_t.items():
        print(f"  {n:5d} balls  {r['simulated_time']:8.2f} s simulated  "
              f"hybrid {r['hybrid_wall']:.4f}  gear {r['gear_wall']:.4f}")
    print("cost against line length:")
    for n, r in scale_n.items():
        extra = (f"  LAMMPS {r['lammps_ns_per_step']:.0f} ns/step"
                 if "lammps_ns_per_step" in r else "")
        print(f"  {n:5d} balls  hybrid {r['hybrid_wall_per_sim_s']:.4g} wall s/sim s  "
              f"gear {r['gear_ns_per_step']:.1f} ns/step{extra}")
    print("cost against phi (300 balls):")
    for k, r in scale_phi.items():
        print(f"  phi/sin {k:9s} gear {r['gear_wall_per_sim_s']:.4g}  hybrid "
              f"{r['hybrid_wall_per_sim_s']:.4g}  x{r['speedup']:.1f}  contact "
              f"{r['contact_fraction']:.3f}  v {r['v_gear']:.4f} / {r['v_hybrid']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
