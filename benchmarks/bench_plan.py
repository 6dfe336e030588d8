"""How good is a sweep's estimate?  `bumpyline.sweep.plan_sweep` against the runs of a store.

    python benchmarks/bench_plan.py --store report/runs.sqlite [--out FILE]

For every run of the store (of this model version) the plan's estimate of its timesteps
(line_balls x pitch / PLAN_SPEED, capped at max_time, over the timestep) is set beside the
steps it took, and the plan's store growth beside the bytes its row holds; per integrator,
the ratio of the sums (estimate / actual: above 1 overestimates) and the percentiles of the
ratio run by run.  Then the wall time: the plan's time for all of them, with the cost per step
measured from the store as `bumpyline sweep` measures it, against the wall time the runs
took (their own wall_time, summed: one worker).  The machine may be shared: the load average
at the start is printed with the numbers.
"""

from __future__ import annotations

import argparse
import collections
import os
import sqlite3
import sys

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True)
    ap.add_argument("--out", help="also write the results to this file")
    args = ap.parse_args(argv)

    from bumpyline import Scenario
    from bumpyline.engine import MODEL_VERSION
    from bumpyline.store import Store
    from bumpyline.sweep import plan_sweep

    load = os.getloadavg()[0]
    conn = sqlite3.connect(f"file:{os.path.abspath(args.store)}?mode=ro", uri=True)
    sizes = dict(conn.execute(
        "SELECT key, length(scenario) + length(record) + length(tables) + length(provenance) "
        "FROM runs WHERE model_version = ?", (MODEL_VERSION,)))
    conn.close()
    by = collections.defaultdict(lambda: {"est": [], "act": [], "bytes_est": [],
                                          "bytes_act": [], "wall": []})
    scenarios = []
    with Store(args.store, readonly=True) as store:
        for row in store.rows():
            s = Scenario.from_dict(row["scenario"])
            scenarios.append(s)
            plan = plan_sweep([s], workers=1)
            d = by[s.integrator]
            d["est"].append(plan.steps)
            d["act"].append(row["summary"]["steps"])
            d["bytes_est"].append(plan.bytes)
            d["bytes_act"].append(sizes[row["key"]])
            d["wall"].append(row["summary"]["wall_time"])
        whole = plan_sweep(scenarios, workers=1)  # store=None: every run counted
        measured = plan_sweep(scenarios[:1], store=store, workers=1)
    lines = [f"# python benchmarks/bench_plan.py --store {args.store}",
             f"# model version {MODEL_VERSION}; load average {load:.2f} at the start "
             "(shared machine)"]
    for integ, d in sorted(by.items()):
        est, act = np.array(d["est"]), np.array(d["act"], dtype=float)
        ok = act > 0
        ratio = est[ok] / act[ok]
        p = np.percentile(ratio, [5, 25, 50, 75, 95])
        lines.append(f"{integ}: {len(est)} runs; steps estimated / taken: sum "
                     f"{est.sum() / act.sum():.3g}; per run 5/25/50/75/95 % "
                     + "/".join(f"{x:.3g}" for x in p))
        b_est, b_act = np.array(d["bytes_est"]), np.array(d["bytes_act"], dtype=float)
        lines.append(f"{integ}: store bytes estimated / held (records; the cached summary "
                     f"apart): sum {(b_est.sum() - 2200 * len(b_est)) / b_act.sum():.3g}")
    wall = sum(sum(d["wall"]) for d in by.values())
    secs = whole.steps * measured.cost_per_step + 0.02 * whole.to_compute
    lines.append(f"all {whole.to_compute} runs: wall time estimated {secs:.4g} s (cost per step "
                 f"{measured.cost_per_step * 1e6:.3g} µs, {measured.cost_source}) against "
                 f"{wall:.4g} s taken (the runs' own wall times, one worker): "
                 f"{secs / wall:.3g}x")
    text = "\n".join(lines)
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
