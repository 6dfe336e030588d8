"""ns per 2D MD step of this checkout against another checkout's, in separate processes.

    python benchmarks/bench_step_revisions.py OTHER_SRC [--repeat 5] [--integrators gear,...]
                                              [--out FILE]

For revisions whose engine `benchmarks/revision.py` cannot load beside the current one (it
copies only `_kernel*.py`, `engine.py` and `scenario.py`), e.g. a checkout of the base revision
in a git worktree: each case (Gear, Verlet and the hybrid at Phi = 2.25, sin theta = 0.08,
e_n = 0.7, dt = 6.79544e-06 s, impact recording on, on 200 and 2000 line balls) runs in a
fresh process with PYTHONPATH set to this checkout's `src` or to OTHER_SRC, alternating (new
first on even repeats), after a warm-up run in the same process that loads the kernel from
numba's cache.  Reported: medians of the CPU ns per step (the process's CPU time during the
run over its steps; the hybrid's steps are those inside contacts) and of the wall ns per step
(Run.wall_time), and new / old.  The machine load (uptime) is stated before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
CASES = [(integ, n) for integ in ("gear", "verlet", "hybrid") for n in (200, 2000)]
CHILD = """
import sys, time
from bumpyline import Scenario, simulate
from bumpyline.engine import MODEL_VERSION
kw = dict(phi=2.25, sin_theta=0.08, e_n=0.7, dt=6.79544e-06, integrator=sys.argv[1])
simulate(Scenario(line_balls=5, **kw), progress=False)  # load the kernel
c0 = time.process_time()
run = simulate(Scenario(line_balls=int(sys.argv[2]), **kw), progress=False)
cpu = time.process_time() - c0
print(MODEL_VERSION, 1e9 * cpu / run.steps, 1e9 * run.wall_time / run.steps)
"""


def one(src, integ, n):
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, "-c", CHILD, integ, str(n)], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    return int(out[0]), float(out[1]), float(out[2])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path, help="the other checkout's src directory")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--integrators", default="gear,verlet,hybrid")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    cases = [(i, n) for i, n in CASES if i in a.integrators.split(",")]
    up = lambda: subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()  # noqa: E731
    before = up()
    revs = {"new": SRC, "old": a.other.resolve()}
    res = {}
    version = None
    for rep in range(a.repeat):
        for integ, n in cases:
            for name in (("new", "old") if rep % 2 == 0 else ("old", "new")):
                v, cpu, wall = one(revs[name], integ, n)
                version = v if name == "new" else version
                res.setdefault((name, integ, n), []).append((cpu, wall))
    after = up()
    med = lambda name, integ, n, i: statistics.median(r[i] for r in res[(name, integ, n)])  # noqa: E731
    lines = [f"$ python benchmarks/bench_step_revisions.py {' '.join(argv or sys.argv[1:])}",
             f"model version {version}; new = {SRC}, old = {revs['old']}; {os.cpu_count()} cores",
             f"load before: {before}", f"load after:  {after}",
             f"medians of {a.repeat} runs, each in a fresh process, new and old alternating", "",
             f"{'case':24s} {'new CPU':>9s} {'old CPU':>9s} {'new/old':>8s}   "
             f"{'new wall':>9s} {'old wall':>9s} {'new/old':>8s}   (ns/step)"]
    for integ, n in cases:
        c_new, c_old = med("new", integ, n, 0), med("old", integ, n, 0)
        w_new, w_old = med("new", integ, n, 1), med("old", integ, n, 1)
        lines.append(f"{integ + ', ' + str(n) + ' line balls':24s} {c_new:9.1f} {c_old:9.1f} "
                     f"{c_new / c_old:8.3f}   {w_new:9.1f} {w_old:9.1f} {w_new / w_old:8.3f}")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
