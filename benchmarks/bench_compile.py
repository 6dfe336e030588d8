"""Cold compile time of the kernels: each integrator on each geometry, from an empty cache.

    python benchmarks/bench_compile.py [--against REV_DIR] [--repeat 1] [--cases hybrid:line ...]
                                       [--out FILE]

For each integrator (gear, verlet, hybrid) and geometry (line, plane; the plane has no
Verlet) a fresh Python process gets a new, empty NUMBA_CACHE_DIR and runs one short
`simulate` (a line or plane of 3 spacings, impact recording on).  Reported: the wall time of
that first `simulate` call (numba's compilation of what the run needs, plus a run of a few
milliseconds), the CPU time of the whole child process (user + system: on a shared machine
the wall time also counts the other work), and, as a check that the cache works, the same
call in a second fresh process on the now filled cache.  `--against DIR` (a checkout's `src` directory, e.g. of the base
revision in a git worktree) measures that revision the same way, alternating with the
current one case by case, so that both see the same load.  `--out` also writes the text
report, headed by the command, the model version and the machine load (uptime before and
after).  `--cases` (integrator:geometry, repeatable) measures only those cases.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
CASES = (("gear", "line"), ("verlet", "line"), ("hybrid", "line"), ("event", "line"),
         ("gear", "plane"), ("hybrid", "plane"), ("event", "plane"))

CHILD = """
import sys, time
t0 = time.perf_counter()
from bumpyline import Scenario, simulate
from bumpyline.engine import MODEL_VERSION
t1 = time.perf_counter()
kw = dict(geometry="plane", lattice="triangular") if sys.argv[2] == "plane" else {}
simulate(Scenario(integrator=sys.argv[1], line_balls=3, **kw), progress=False)
t2 = time.perf_counter()
print(MODEL_VERSION, t1 - t0, t2 - t1)
"""


def one(src: Path, integrator: str, geometry: str, cache: str):
    """(model version, first simulate's wall time, the child's CPU time, its stderr) in a
    fresh process."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(src)}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", CHILD, integrator, geometry], env=env,
                          capture_output=True, text=True, check=True)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    out = proc.stdout.split()
    return int(out[0]), float(out[2]), cpu, proc.stderr.strip()


def measure(src: Path, integrator: str, geometry: str):
    """(model version, cold first simulate (s), the cold process's CPU time (s), warm first
    simulate (s), what the cold process said on stderr)."""
    with tempfile.TemporaryDirectory(prefix="bl-numba-") as cache:
        version, cold, cpu, said = one(src, integrator, geometry, cache)
        _, warm, _, _ = one(src, integrator, geometry, cache)
    return version, cold, cpu, warm, said


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", type=Path, help="another revision's src directory")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--cases", action="append", default=None,
                    choices=[f"{i}:{g}" for i, g in CASES], help="only this case (repeatable)")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    cases = [c for c in CASES if not a.cases or f"{c[0]}:{c[1]}" in a.cases]
    before = uptime()
    revs = [("new", SRC)] + ([("old", a.against.resolve())] if a.against else [])
    res = {}
    said_new = {}
    version = None
    for rep in range(a.repeat):
        for integ, geo in cases:
            order = revs if rep % 2 == 0 else revs[::-1]
            for name, src in order:
                v, cold, cpu, warm, said = measure(src, integ, geo)
                if name == "new":
                    version = v
                    said_new[(integ, geo)] = said
                res.setdefault((name, integ, geo), []).append((cold, cpu, warm))
                print(f"{name} {integ:7s} {geo:6s} cold {cold:6.1f} s (CPU {cpu:5.1f} s)  "
                      f"warm {warm:5.2f} s", file=sys.stderr, flush=True)
    after = uptime()
    lines = [f"$ python benchmarks/bench_compile.py {' '.join(argv or sys.argv[1:])}".rstrip(),
             f"model version {version}; python {sys.version.split()[0]}, "
             f"{os.cpu_count()} cores",
             f"load before: {before}", f"load after:  {after}",
             f"first simulate(line_balls=3) in a fresh process, median of {a.repeat}: cold = "
             "from an empty NUMBA_CACHE_DIR (wall time of the call; CPU = the whole child "
             "process, user + system), warm = the same call on the filled cache", "",
             f"{'integrator':10s} {'geometry':8s} " + "  ".join(
                 f"{n + ' cold':>9s} {n + ' CPU':>9s} {n + ' warm':>9s}" for n, _ in revs)]
    for integ, geo in cases:
        cells = []
        for name, _ in revs:
            rows = res[(name, integ, geo)]
            cells.append("".join(f"{statistics.median(r[i] for r in rows):8.1f}s "
                                 for i in range(3)))
        lines.append(f"{integ:10s} {geo:8s} " + "  ".join(cells))
    lines += ["", "what the current revision said on stderr from the empty cache:"]
    lines += [f"  {integ} {geo}: {said_new[(integ, geo)] or '(nothing)'}"
              for integ, geo in cases]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
