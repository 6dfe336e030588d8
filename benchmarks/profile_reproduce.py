"""Where `bumpyline reproduce` spends its processor time: each figure's planned runs and the
phase searches, summed from the runs' own wall times and MD step counts in a reproduce's store;
and what the full form plans.

    python benchmarks/profile_reproduce.py --store report/runs.sqlite [--quick] [--out FILE]

Nothing is simulated: every number comes from the store a reproduce filled (each run's
`wall_time` is its time in `simulate`, on one core, and `steps` its MD steps).  A run that
several figures plan is counted once, for the first figure that plans it (figures in the order
reproduce builds them); the runs of no figure's plan are the phase searches', listed by base
(e_n, epsilon, epsilon_max).  Wall times grow with the load of a shared machine; the step
counts do not, so the "steps" column is the load-free measure of the cost (about 160-180 ns
of one core per hybrid step, `benchmarks/results/bench_kernel.txt`).

The last block is the full form's plan (`figures._common.FULL`): its planned runs and line
balls per figure, and an estimate of their processor time from this store's cost per line
ball of the same figure (its quick runs; a rough guide: the full form's longer lines spend a
smaller share in the transient).  The full form's phase searches are adaptive and not planned;
they are estimated from the quick searches' runs per search, scaled by the full settings'
searches, launches, line length and bisection rounds.  The results file carries the command
and the model version.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections import defaultdict

from bumpyline import figures
from bumpyline.engine import MODEL_VERSION
from bumpyline.figures import _common as C
from bumpyline.store import Store, scenario_key

#: ns of one core per hybrid MD step (benchmarks/results/bench_kernel.txt: 160-180 ns).
NS_PER_STEP = 170.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    store = Store(args.store, readonly=True)
    length, wall, balls, steps, scen = {}, {}, {}, {}, {}
    for sc, s in store.items():
        k = scenario_key(sc)
        length[k] = sc.line_balls
        wall[k] = float(s.get("wall_time") or 0.0)
        balls[k] = int(s.get("line_balls_passed") or 0)
        steps[k] = int(s.get("steps") or 0)
        scen[k] = sc
    keys = set(wall)
    seen: set[str] = set()
    rows = []
    full_rows = []
    per_ball: dict[str, float] = {}
    with C.Runner(None, workers=1) as runner:
        for key in figures.keys():
            if key in figures.LONG_STUDIES:
                continue
            m = figures.get(key)
            plan = [scenario_key(s) for s, _ in m.plan(args.quick, runner)]
            own = [k for k in dict.fromkeys(plan) if k in keys and k not in seen]
            seen.update(own)
            mine = [k for k in dict.fromkeys(plan) if k in keys]
            planned_balls = sum(length[k] for k in mine)
            per_ball[m.OUTPUTS[0]] = (sum(steps[k] for k in mine) / planned_balls
                                      if planned_balls else 0.0)
            rows.append((m.OUTPUTS[0], len(plan), len(own), sum(wall[k] for k in own),
                         sum(steps[k] for k in own), sum(balls[k] for k in own)))
            fplan = list({scenario_key(s): s for s, _ in m.plan(False, runner)}.values())
            full_rows.append((m.OUTPUTS[0], len(fplan), sum(s.line_balls for s in fplan)))
    rest = [k for k in keys if k not in seen]
    by_base: dict[tuple, list] = defaultdict(lambda: [0, 0.0, 0])
    for k in rest:
        s = scen[k]
        g = (s.e_n, s.epsilon, s.epsilon_max)
        by_base[g][0] += 1
        by_base[g][1] += wall[k]
        by_base[g][2] += steps[k]
    rows.append(("phase searches", len(rest), len(rest), sum(wall[k] for k in rest),
                 sum(steps[k] for k in rest), sum(balls[k] for k in rest)))
    total = sum(r[3] for r in rows)
    total_steps = sum(r[4] for r in rows)
    by_len: dict[int, list[float]] = defaultdict(lambda: [0, 0.0])
    for k in keys:
        n = length[k]
        by_len[n][0] += 1
        by_len[n][1] += wall[k]
    out = [f"# python benchmarks/profile_reproduce.py {' '.join(argv or sys.argv[1:])}",
           f"# model version {MODEL_VERSION}; {len(keys)} runs in the store; processor time of "
           f"the runs {total:.0f} s (one core each, as measured under the load of the time), "
           f"{total_steps:.3g} MD steps; load average now {os.getloadavg()[0]:.1f}",
           f"{'part':<16} {'planned':>8} {'counted':>8} {'cpu s':>8} {'share':>6} "
           f"{'steps':>9} {'share':>6} {'line balls':>11}"]
    for name, n_plan, n_own, w, st, b in sorted(rows, key=lambda r: -r[4]):
        out.append(f"{name:<16} {n_plan:>8d} {n_own:>8d} {w:>8.1f} {100 * w / total:>5.1f}% "
                   f"{st:>9.3g} {100 * st / total_steps:>5.1f}% {b:>11d}")
    out.append("phase searches by base (e_n, epsilon, epsilon_max): runs, cpu s, steps")
    for g, (n, w, st) in sorted(by_base.items(), key=lambda x: -x[1][2]):
        out.append(f"  {str(g):<22} {n:>5d} runs {w:>8.1f} s {st:>9.3g} steps")
    out.append("by line length (Scenario.line_balls): runs, cpu s")
    for n in sorted(by_len):
        out.append(f"  {n:>6d}: {by_len[n][0]:>5d} runs {by_len[n][1]:>8.1f} s")
    # the full form's plan
    q, f = C.QUICK, C.FULL
    n_rest = len(rest)
    quick_searches = max(1, _searches(q))
    per_search_runs = n_rest / quick_searches
    phase_ball_cost = (sum(steps[k] for k in rest) / sum(length[k] for k in rest)
                       if rest else 0.0)
    launches_f, launches_q = len(f.phase_launches), len(q.phase_launches)
    bis_q = math.ceil(math.log2(q.phase_step / q.phase_resolution))
    bis_f = math.ceil(math.log2(f.phase_step / f.phase_resolution))
    # runs per search: coarse points (about 2/3 of a quick search) plus bisections
    coarse_q = per_search_runs / launches_q - 3 * bis_q
    full_runs = _searches(f) * launches_f * (coarse_q + 3 * bis_f)
    full_phase_cpu = full_runs * f.phase_line_balls * phase_ball_cost * NS_PER_STEP * 1e-9
    out.append(f"the full form's plan (figures._common.FULL): runs, line balls, and cpu s "
               f"estimated from this store's MD steps per planned line ball of the same figure "
               f"at {NS_PER_STEP:g} ns per step")
    tot_runs, tot_cpu = 0, 0.0
    for name, n, lb in full_rows:
        cpu = lb * per_ball.get(name, 0.0) * NS_PER_STEP * 1e-9
        tot_runs += n
        tot_cpu += cpu
        out.append(f"  {name:<14} {n:>6d} runs {lb:>10d} line balls {cpu:>9.0f} s")
    out.append(f"  {'phase searches':<14} {full_runs:>6.0f} runs {full_runs * f.phase_line_balls:>10.0f}"
               f" line balls {full_phase_cpu:>9.0f} s  ({_searches(f)} searches x "
               f"{launches_f} launches x ~{coarse_q + 3 * bis_f:.0f} inclinations, "
               f"{f.phase_line_balls} line balls; quick: {per_search_runs:.0f} runs per search)")
    out.append(f"  {'total':<14} {tot_runs + full_runs:>6.0f} runs {'':>22} "
               f"{tot_cpu + full_phase_cpu:>9.0f} s of one core")
    text = "\n".join(out) + "\n"
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0


def _searches(p) -> int:
    """Phase searches a preset's reproduce makes: every distinct (base, phi) request."""
    with C.Runner(None, workers=1) as runner:
        seen = set()
        for key in figures.keys():
            m = figures.get(key)
            if key in figures.LONG_STUDIES or not hasattr(m, "phase_requests"):
                continue
            quick = p is C.QUICK
            for base, phis, *what in m.phase_requests(quick, runner):
                for phi in phis:
                    seen.add((base, phi, tuple(what)))
        return len(seen)


if __name__ == "__main__":
    raise SystemExit(main())
