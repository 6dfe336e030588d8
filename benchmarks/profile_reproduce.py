"""Where `bumpyline reproduce` spends its processor time: each figure's planned runs and the
phase searches, summed from the runs' own wall times in a reproduce's store.

    python benchmarks/profile_reproduce.py --store report/runs.sqlite [--quick] [--out FILE]

Nothing is simulated: every number comes from the store a reproduce filled (each run's
`wall_time` is its time in `simulate`, on one core).  A run that several figures plan is
counted once, for the first figure that plans it (figures in the order reproduce builds
them); the runs of no figure's plan are the phase searches'.  The results file carries the
command and the model version.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict

from bumpyline import figures
from bumpyline.engine import MODEL_VERSION
from bumpyline.figures import _common as C
from bumpyline.store import Store, scenario_key


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    store = Store(args.store, readonly=True)
    length, wall, balls = {}, {}, {}
    for sc, s in store.items():
        k = scenario_key(sc)
        length[k] = sc.line_balls
        wall[k] = float(s.get("wall_time") or 0.0)
        balls[k] = int(s.get("line_balls_passed") or 0)
    keys = set(wall)
    seen: set[str] = set()
    rows = []
    with C.Runner(None, workers=1) as runner:
        for key in figures.keys():
            m = figures.get(key)
            plan = [scenario_key(s) for s, _ in m.plan(args.quick, runner)]
            own = [k for k in dict.fromkeys(plan) if k in keys and k not in seen]
            seen.update(own)
            rows.append((m.OUTPUTS[0], len(plan), len(own), sum(wall[k] for k in own),
                         sum(balls[k] for k in own)))
    rest = [k for k in keys if k not in seen]
    rows.append(("phase searches", len(rest), len(rest), sum(wall[k] for k in rest),
                 sum(balls[k] for k in rest)))
    total = sum(r[3] for r in rows)
    by_len: dict[int, list[float]] = defaultdict(lambda: [0, 0.0])
    for k in keys:
        n = length[k]
        by_len[n][0] += 1
        by_len[n][1] += wall[k]
    out = [f"# python benchmarks/profile_reproduce.py {' '.join(argv or sys.argv[1:])}",
           f"# model version {MODEL_VERSION}; {len(keys)} runs in the store; processor time of "
           f"the runs {total:.0f} s (one core each)",
           f"{'part':<16} {'planned':>8} {'counted':>8} {'cpu s':>8} {'share':>6} {'line balls':>11}"]
    for name, n_plan, n_own, w, b in sorted(rows, key=lambda r: -r[3]):
        out.append(f"{name:<16} {n_plan:>8d} {n_own:>8d} {w:>8.1f} {100 * w / total:>5.1f}% "
                   f"{b:>11d}")
    out.append("by line length (Scenario.line_balls): runs, cpu s")
    for n in sorted(by_len):
        out.append(f"  {n:>6d}: {by_len[n][0]:>5d} runs {by_len[n][1]:>8.1f} s")
    text = "\n".join(out) + "\n"
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
