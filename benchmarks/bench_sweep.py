"""Benchmark of sweeps: runs per second serial against all cores, and a fully cached re-run.

    python benchmarks/bench_sweep.py [--repeat 3] [--runs 40] [--cached 300] [--json]

1. Throughput: a grid of `--runs` short runs (phi = 2.25, 30 line balls, sin theta from 0.04
   to 0.09, two launch velocities; ~20-60 ms each) through `run_scenarios` without a store,
   serially (workers=1) and on all cores (workers=None), interleaved and repeated `--repeat`
   times after a warm-up; the medians of runs/s and their ratio (the goal on two cores: ~2x).
   The per-run overhead of scheduling and storing is the serial wall time with a store minus
   the runs' own wall time, per run.
2. Cached re-run: a store is filled with `--cached` grid points of very short runs, then the
   same `run_scenarios` call and the same `sweep` (which also builds the xarray.Dataset) are
   timed when every point is found in the store (goal: well under a second for a few
   hundred points).

The machine may be shared: the serial and parallel variants alternate, so a slow spell hits
both alike, and the load average at the start is printed; with another process busy on one
of two cores no speed-up is possible.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

from bumpyline import Scenario
from bumpyline.store import Store
from bumpyline.sweep import SweepStats, build_grid, default_workers, run_scenarios, sweep


def throughput_grid(n):
    n_theta = max(1, n // 2)
    thetas = [round(0.04 + 0.05 * i / max(1, n_theta - 1), 6) for i in range(n_theta)]
    return build_grid(Scenario(phi=2.25, line_balls=30), {"sin_theta": thetas,
                                                          "vx0": [0.15, 0.3]})


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--runs", type=int, default=40, help="runs in the throughput grid")
    p.add_argument("--cached", type=int, default=300, help="grid points of the cached re-run")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)

    cores = default_workers()
    load = os.getloadavg()[0]  # other work on the machine skews the parallel numbers
    grid = throughput_grid(args.runs)
    run_scenarios(grid.scenarios[:2], workers=1)  # warm-up: load the compiled kernel

    rates = {"serial": [], "all cores": []}
    for _ in range(args.repeat):
        for name, workers in (("serial", 1), ("all cores", None)):
            t = time.perf_counter()
            run_scenarios(grid.scenarios, workers=workers)
            rates[name].append(len(grid) / (time.perf_counter() - t))

    with tempfile.TemporaryDirectory() as tmp:
        # overhead per run: serial with a store, against the runs' own wall time
        with Store(os.path.join(tmp, "o.db")) as store:
            st = SweepStats()
            out = run_scenarios(grid.scenarios, store=store, workers=1, stats=st)
            own = sum(s["wall_time"] for s in out)
            overhead = (st.elapsed - own) / len(grid)

        n_side = max(1, int(round(args.cached ** 0.5)))
        axes = {"sin_theta": [round(0.03 + 0.001 * i, 6) for i in range(n_side)],
                "vx0": [round(0.1 + 0.01 * i, 6) for i in range(max(1, args.cached // n_side))]}
        base = Scenario(phi=2.25, line_balls=3)
        path = os.path.join(tmp, "cached.db")
        t = time.perf_counter()
        cached_grid = build_grid(base, axes)
        run_scenarios(cached_grid.scenarios, store=path)
        fill = time.perf_counter() - t
        t_runs, t_sweep = [], []
        for _ in range(max(3, args.repeat)):
            with Store(path) as store:
                st = SweepStats()
                t = time.perf_counter()
                run_scenarios(cached_grid.scenarios, store=store, stats=st)
                t_runs.append(time.perf_counter() - t)
                assert st.computed == 0
                t = time.perf_counter()
                sweep(base, axes, store=store)
                t_sweep.append(time.perf_counter() - t)

    med = {k: statistics.median(v) for k, v in rates.items()}
    best = {k: max(v) for k, v in rates.items()}
    result = {
        "cores": cores,
        "load_average_1min_at_start": load,
        "best_runs_per_s_serial": best["serial"],
        "best_runs_per_s_all_cores": best["all cores"],
        "grid_runs": len(grid),
        "runs_per_s_serial": med["serial"],
        "runs_per_s_all_cores": med["all cores"],
        "speedup": med["all cores"] / med["serial"],
        "overhead_per_run_s": overhead,
        "cached_points": len(cached_grid),
        "cached_fill_s": fill,
        "cached_run_scenarios_s": statistics.median(t_runs),
        "cached_sweep_dataset_s": statistics.median(t_sweep),
        "python": sys.version.split()[0],
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"throughput: {len(grid)} runs of 30 line balls, median of {args.repeat}")
    print(f"  serial            {med['serial']:7.1f} runs/s  "
          f"({', '.join(f'{r:.1f}' for r in rates['serial'])})")
    print(f"  all {cores} cores       {med['all cores']:7.1f} runs/s  "
          f"({', '.join(f'{r:.1f}' for r in rates['all cores'])})")
    print(f"  speed-up          {result['speedup']:7.2f} x (medians); "
          f"{best['all cores'] / best['serial']:.2f} x (best of each)")
    print(f"  load average at start: {load:.2f} on {cores} cores")
    print(f"  sweep overhead    {1e3 * overhead:7.2f} ms per run (scheduling and storing, serial)")
    print(f"cached re-run of {len(cached_grid)} points (store filled in {fill:.2f} s)")
    print(f"  run_scenarios     {1e3 * result['cached_run_scenarios_s']:7.1f} ms")
    print(f"  sweep -> Dataset  {1e3 * result['cached_sweep_dataset_s']:7.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
