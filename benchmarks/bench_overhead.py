"""What a whole run pays beside its kernel: `simulate` against `Run.wall_time`.

    python benchmarks/bench_overhead.py [--repeat 7] [--profile] [--json]

For a 300-line-ball run at phi = 2.25, sin theta = 0.08 (e_n = 0.7, the paper's other
parameters), on the line (2D) and on the triangular lattice (3D, 300 spacings), with the
hybrid and with Gear, interleaved in one loop after a warm-up:

  - the whole `simulate` call, in CPU time of this process (`time.process_time`, so that other
    work on the shared machine counts less than in wall time) and in wall time;
  - the kernel's share, `Run.wall_time` (the kernel's chunks and the table growth; wall time);
  - the overhead, whole / kernel - 1, in wall time (kernel: `Run.wall_time`) and in CPU time
    (kernel: the CPU of the call that drives the kernel, `_clock_the_kernel`); the target is
    at most 15 % for the 2D hybrid;
  - the whole-run hybrid / Gear ratio per simulated second, 2D and 3D.

Medians of --repeat runs.  `--profile` instead runs five warm 2D hybrid runs under cProfile
and prints where their time goes (kernel, record encoding and decoding, zlib, analysis).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

from bumpyline import MODEL_VERSION, Scenario, simulate

POINT = dict(phi=2.25, sin_theta=0.08, e_n=0.7, line_balls=300)
CASES = {
    "2D hybrid": dict(integrator="hybrid"),
    "2D gear": dict(integrator="gear"),
    "3D hybrid": dict(integrator="hybrid", geometry="plane", lattice="triangular"),
    "3D gear": dict(integrator="gear", geometry="plane", lattice="triangular"),
}
#: cProfile's parts of a run, by the names of the functions that do them.
PARTS = (("kernel", ("advance",)), ("record encoding", ("encode_record",)),
         ("zlib compress", ("<built-in method zlib.compress>",)),
         ("record decoding", ("decode_record",)),
         ("stored_record (all of it)", ("stored_record",)), ("analysis", ("measure",)))


_KERNEL_CPU: list = []


def _clock_the_kernel() -> str:
    """Time the CPU of the call that runs a run's kernel, by wrapping it: the run driver
    (`bumpyline._driver.drive`, through the engine) where there is one, else (an older
    revision) the engine's `_integrate` for the line and `bumpyline.plane.simulate_plane` for
    the plane, which also pack the run and, on the plane, build its record (so they count a
    little of the overhead as the kernel's).  Returns what is clocked."""
    from bumpyline import engine

    def wrapped(inner):
        def timed(*a, **k):
            c0 = time.process_time()
            out = inner(*a, **k)
            _KERNEL_CPU.append(time.process_time() - c0)
            return out
        return timed

    if hasattr(engine, "drive"):
        engine.drive = wrapped(engine.drive)
        return "the run driver (_driver.drive)"
    from bumpyline import plane

    engine._integrate = wrapped(engine._integrate)
    plane.simulate_plane = wrapped(plane.simulate_plane)
    return "engine._integrate (2D) and plane.simulate_plane (3D)"


def one(sc: Scenario) -> dict:
    _KERNEL_CPU.clear()
    c0, w0 = time.process_time(), time.perf_counter()
    run = simulate(sc, progress=False)
    c1, w1 = time.process_time(), time.perf_counter()
    out = {"cpu": c1 - c0, "wall": w1 - w0, "kernel": run.wall_time,
           "simulated_time": run.simulated_time}
    if _KERNEL_CPU:
        out["kernel_cpu"] = sum(_KERNEL_CPU)
    return out


def profile() -> int:
    import cProfile
    import pstats

    sc = Scenario(**POINT, integrator="hybrid")
    simulate(sc, progress=False)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(5):
        simulate(sc, progress=False)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())
    print(f"# python benchmarks/bench_overhead.py --profile  (model version {MODEL_VERSION}; "
          f"load average {os.getloadavg()[0]:.2f})")
    print(f"five warm 2D hybrid runs, 300 line balls: total {total:.3f} s")
    for label, names in PARTS:
        ct = sum(v[3] for k, v in stats.items() if k[2] in names)
        print(f"  {label:28s} {ct:.3f} s")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.profile:
        return profile()
    clocked = _clock_the_kernel()
    scen = {k: Scenario(**POINT, **v) for k, v in CASES.items()}
    for sc in scen.values():
        simulate(sc, progress=False)
    load0 = os.getloadavg()[0]
    samples = {k: [] for k in scen}
    for _ in range(a.repeat):
        for k, sc in scen.items():
            samples[k].append(one(sc))
    res = {}
    for k, ss in samples.items():
        med = {q: statistics.median(s[q] for s in ss) for q in ss[0]}
        med["overhead"] = statistics.median(s["wall"] / s["kernel"] - 1.0 for s in ss)
        if "kernel_cpu" in ss[0]:  # in CPU time: less blurred by a loaded machine's other work
            med["overhead_cpu"] = statistics.median(s["cpu"] / s["kernel_cpu"] - 1.0
                                                    for s in ss)
        med["cpu_per_sim_s"] = statistics.median(s["cpu"] / s["simulated_time"] for s in ss)
        med["kernel_per_sim_s"] = statistics.median(s["kernel"] / s["simulated_time"]
                                                    for s in ss)
        res[k] = med
    ratios = {g: {"whole_run": res[f"{g} gear"]["cpu_per_sim_s"]
                  / res[f"{g} hybrid"]["cpu_per_sim_s"],
                  "kernel": res[f"{g} gear"]["kernel_per_sim_s"]
                  / res[f"{g} hybrid"]["kernel_per_sim_s"]} for g in ("2D", "3D")}
    out = {"model_version": MODEL_VERSION, "repeat": a.repeat, "kernel_cpu_clock": clocked,
           "load_average_start": load0,
           "load_average_end": os.getloadavg()[0], "cases": res, "gear_over_hybrid": ratios}
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"# python benchmarks/bench_overhead.py --repeat {a.repeat}  (model version "
          f"{MODEL_VERSION}; load average {load0:.2f} -> {out['load_average_end']:.2f})")
    print("300 line balls (3D: spacings), phi 2.25, sin theta 0.08, e_n 0.7; medians")
    print("overhead: whole / kernel - 1, in wall time (kernel: Run.wall_time) and in CPU time "
          f"(kernel: the CPU of {clocked})")
    print(f"{'case':10s} {'whole cpu ms':>12s} {'whole wall ms':>13s} {'kernel ms':>9s} "
          f"{'kernel cpu ms':>13s} {'overhead':>8s} {'ovh. cpu':>8s} {'cpu ms / sim s':>14s}")
    for k, r in res.items():
        kc = f"{1e3 * r['kernel_cpu']:13.2f}" if "kernel_cpu" in r else f"{'-':>13s}"
        oc = f"{100 * r['overhead_cpu']:7.1f}%" if "overhead_cpu" in r else f"{'-':>8s}"
        print(f"{k:10s} {1e3 * r['cpu']:12.2f} {1e3 * r['wall']:13.2f} "
              f"{1e3 * r['kernel']:9.2f} {kc} {100 * r['overhead']:7.1f}% {oc} "
              f"{1e3 * r['cpu_per_sim_s']:14.3f}")
    for g, r in ratios.items():
        print(f"{g}: gear / hybrid per simulated second: whole run {r['whole_run']:.2f}x, "
              f"kernel {r['kernel']:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
