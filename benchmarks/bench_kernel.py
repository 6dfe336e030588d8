"""Benchmark of the stepping kernel: nanoseconds per step, impact recording on.

    python benchmarks/bench_kernel.py [--repeat 7] [--json]

Runs the constant-timestep kernels (Gear, Verlet) at the issue's point (phi = 2.25,
sin theta = 0.08, e_n = 0.7) with line lengths of 40 and 2000 balls, each repeated
`--repeat` times after a warm-up (which loads the compiled kernel from numba's cache), and
prints the median and spread of ns/step.  The cost of a step must not depend on the length
of the line: the contact search only looks at the line balls within reach.

The machine is shared: all variants are interleaved in the same loop, so a slow spell hits
them alike, and the ratios between them are measured side by side.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys

from bumpyline import Scenario, simulate


def cases():
    base = dict(phi=2.25, sin_theta=0.08, e_n=0.7)
    for integrator in ("gear", "verlet"):
        for n in (40, 2000):
            yield f"{integrator}, {n} line balls", Scenario(**base, integrator=integrator,
                                                            line_balls=n)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)

    todo = list(cases())
    for _, s in todo:  # warm-up: load the kernel from the cache, touch the memory
        simulate(Scenario(**{**s.to_dict(), "line_balls": 5}), progress=False)
    samples = {name: [] for name, _ in todo}
    info = {}
    for _ in range(args.repeat):
        for name, s in todo:
            run = simulate(s, progress=False)
            samples[name].append(1e9 * run.wall_time / run.steps)
            info[name] = (run.steps, len(run.impacts), run.mean_velocity)
    result = {
        "machine": f"{platform.processor() or platform.machine()}, python {sys.version.split()[0]}",
        "repeat": args.repeat,
        "cases": {
            name: {
                "median_ns_per_step": statistics.median(v),
                "min_ns_per_step": min(v),
                "max_ns_per_step": max(v),
                "steps": info[name][0],
                "impacts": info[name][1],
                "mean_velocity": info[name][2],
            }
            for name, v in samples.items()
        },
    }
    g40 = result["cases"]["gear, 40 line balls"]["median_ns_per_step"]
    g2k = result["cases"]["gear, 2000 line balls"]["median_ns_per_step"]
    result["gear_2000_over_40"] = g2k / g40
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"kernel benchmark, median of {args.repeat} ({result['machine']})")
    print(f"{'case':28s} {'ns/step':>9s} {'min':>7s} {'max':>7s} {'steps':>10s} {'impacts':>8s}"
          f" {'v (m/s)':>8s}")
    for name, c in result["cases"].items():
        print(f"{name:28s} {c['median_ns_per_step']:9.1f} {c['min_ns_per_step']:7.1f} "
              f"{c['max_ns_per_step']:7.1f} {c['steps']:10d} {c['impacts']:8d} "
              f"{c['mean_velocity']:8.4f}")
    print(f"cost per step, 2000 against 40 line balls (Gear): {result['gear_2000_over_40']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
