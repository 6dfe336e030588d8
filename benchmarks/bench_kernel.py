"""Benchmark of the stepping kernel, side by side with the kernel of another git revision.

    python benchmarks/bench_kernel.py [--against 6fc2026] [--repeat 7] [--json] [--out FILE]
                                      [--integrators gear,verlet,hybrid] [--lengths 200,2000]

Runs Gear, Verlet and the hybrid at Phi = 2.25, sin theta = 0.08, e_n = 0.7 (region B, the
paper's other parameters), impact recording on, with the current kernel and with the kernel
of git revision `--against` (its `_kernel.py`, `engine.py` and `scenario.py`, loaded into a
private package by benchmarks/revision.py and driven by that revision's own `simulate`).
Both get the same explicit timestep (the smaller of the two revisions' defaults at that
point, which both accept), so a change of the default dt rule does not enter.  Reported, as medians of `--repeat` runs after a
warm-up (which loads both compiled kernels from numba's cache):

  - ns per MD step (Gear, Verlet; the hybrid's steps are those inside contacts), on lines of
    200 and 2000 balls (the cost of a step must not depend on the length of the line);
  - the hybrid's wall time per simulated second (its steps are not comparable with Gear's);
  - the ratio new / old of each, and, for the current kernel only, the cost of recording the
    section (the crossings above the line balls) when it is switched on.

The machine may be shared: every variant of one repeat runs in the same loop, in alternating
order (new first on even repeats, old first on odd ones), so a slow spell hits all alike and
the ratios are measured side by side.  `--out` also writes the text report, headed by the
command, the model version and the revisions.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numba

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from revision import REPO, load_engine, old_scenario  # noqa: E402

from bumpyline import Scenario, simulate  # noqa: E402
from bumpyline.engine import MODEL_VERSION  # noqa: E402

BASE = dict(phi=2.25, sin_theta=0.08, e_n=0.7)
LENGTHS = {"gear": (200, 2000), "verlet": (200, 2000), "hybrid": (200, 2000)}
KEYS = ("ns_per_step", "wall_per_sim_s", "cpu_ns_per_step", "cpu_per_sim_s")


def head() -> str:
    """The current checkout's commit, with "+changes" if the work tree differs from it."""
    rev = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short=12", "HEAD"],
                         capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "src"],
                           capture_output=True, text=True).stdout.strip()
    return rev + ("+changes" if dirty else "")


def cases(dt, integrators=tuple(LENGTHS), lengths=None):
    """(name, Scenario fields, section on) of each case: `integrators` on `lengths` line balls
    (default: LENGTHS), and Gear's section recording on 2000 line balls when those are in."""
    for integrator in integrators:
        for n in lengths or LENGTHS[integrator]:
            yield (f"{integrator}, {n} line balls",
                   dict(**BASE, integrator=integrator, line_balls=n, dt=dt), False)
    if "gear" in integrators and 2000 in (lengths or LENGTHS["gear"]):
        yield "gear, 2000 line balls, section on", dict(**BASE, integrator="gear",
                                                        line_balls=2000, dt=dt), True


def measure_new(fields, section):
    kw = {"record_section": True} if section else {}
    try:
        return timed(simulate, Scenario(**fields), progress=False, **kw)
    except TypeError:  # a kernel without section recording
        return None


def timed(fn, *args, **kw):
    """fn's Run, and the process CPU time of the call, s."""
    c0 = time.process_time()
    run = fn(*args, **kw)
    return run, time.process_time() - c0


def sample(run_cpu):
    run, cpu = run_cpu
    return {"ns_per_step": 1e9 * run.wall_time / run.steps,
            "wall_per_sim_s": run.wall_time / run.simulated_time,
            "cpu_ns_per_step": 1e9 * cpu / run.steps,
            "cpu_per_sim_s": cpu / run.simulated_time,
            "steps": run.steps, "impacts": len(run.impacts),
            "simulated_time": run.simulated_time}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", default="6fc2026", help="git revision to compare with")
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", help="also write the text report to this file")
    p.add_argument("--integrators", default=",".join(LENGTHS),
                   help="comma-separated, of " + ", ".join(LENGTHS))
    p.add_argument("--lengths", help="comma-separated line lengths (default: 200,2000)")
    args = p.parse_args(argv)
    integrators = tuple(args.integrators.split(","))
    lengths = tuple(int(n) for n in args.lengths.split(",")) if args.lengths else None
    if not set(integrators) <= set(LENGTHS) or (lengths and min(lengths) < 5):
        p.error(f"--integrators takes {', '.join(LENGTHS)}; --lengths at least 5 line balls")

    old = load_engine(args.against)
    dt = min(old.Scenario(**BASE).dt_default, Scenario(**BASE).dt_default)
    todo = list(cases(dt, integrators, lengths))
    # warm-up: load both kernels from numba's cache, touch the memory
    for _, fields, section in todo:
        short = {**fields, "line_balls": 5}
        measure_new(short, section)
        if not section:
            old.simulate(old_scenario(old, short), progress=False)
    samples = {name: {"new": [], "old": []} for name, _, _ in todo}
    for rep in range(args.repeat):
        for name, fields, section in todo:
            order = ("new", "old") if rep % 2 == 0 else ("old", "new")
            for which in order:
                if which == "new":
                    run = measure_new(fields, section)
                elif section:
                    run = None
                else:
                    run = timed(old.simulate, old_scenario(old, fields), progress=False)
                if run is not None:
                    samples[name][which].append(sample(run))

    def med(lst, key):
        return statistics.median(s[key] for s in lst) if lst else float("nan")

    result = {
        "command": "python benchmarks/bench_kernel.py " + " ".join(argv if argv is not None
                                                                   else sys.argv[1:]),
        "model_version": MODEL_VERSION,
        "new": head(),
        "against": old.REVISION[:12],
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
                   f"python {sys.version.split()[0]}, numba {numba.__version__}, load average "
                   f"{os.getloadavg()[0]:.1f} at the start",
        "repeat": args.repeat,
        "dt": dt,
        "cases": {},
    }
    for name, _, _ in todo:
        s = samples[name]
        row = {}
        for which in ("new", "old"):
            if s[which]:
                row[which] = {k: med(s[which], k) for k in KEYS}
                row[which]["min_ns_per_step"] = min(x["ns_per_step"] for x in s[which])
                row[which]["steps"] = s[which][0]["steps"]
                row[which]["impacts"] = s[which][0]["impacts"]
        if "old" in row and "new" in row:
            row["ratio"] = {k: row["new"][k] / row["old"][k] for k in KEYS}
        result["cases"][name] = row
    text = report(result)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    print(json.dumps(result, indent=2) if args.json else text, end="")
    return 0


def report(r) -> str:
    lines = [
        f"$ {r['command']}",
        f"model version {r['model_version']}; new = {r['new']}, old = {r['against']}; "
        f"{r['machine']}",
        f"Phi = 2.25, sin theta = 0.08, e_n = 0.7, dt = {r['dt']:.6g} s, impact recording on; "
        f"median of {r['repeat']}, interleaved",
    ]
    for clock, step_key, sim_key in (("wall time (Run.wall_time)", "ns_per_step",
                                      "wall_per_sim_s"),
                                     ("process CPU time (less disturbed by a shared machine)",
                                      "cpu_ns_per_step", "cpu_per_sim_s")):
        lines += ["", f"by {clock}:",
                  f"{'case':36s} {'new ns/step':>11s} {'old ns/step':>11s} {'new/old':>8s}"
                  f" {'new s/sim s':>12s} {'old':>10s} {'new/old':>8s}"]
        for name, c in r["cases"].items():
            new, old, ratio = c.get("new"), c.get("old"), c.get("ratio")
            lines.append(" ".join([
                f"{name:36s}",
                f"{new[step_key]:11.1f}" if new else f"{'-':>11s}",
                f"{old[step_key]:11.1f}" if old else f"{'-':>11s}",
                f"{ratio[step_key]:8.3f}" if ratio else f"{'-':>8s}",
                f"{new[sim_key]:12.4g}" if new else f"{'-':>12s}",
                f"{old[sim_key]:10.4g}" if old else f"{'-':>10s}",
                f"{ratio[sim_key]:8.3f}" if ratio else f"{'-':>8s}"]))
    lines += ["", "fastest of the repeats (wall ns/step, Run.wall_time), the least disturbed:"]
    for name, c in r["cases"].items():
        if "new" in c and "old" in c:
            a, b = c["new"]["min_ns_per_step"], c["old"]["min_ns_per_step"]
            lines.append(f"{name:36s} {a:11.1f} {b:11.1f} {a / b:8.3f}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
