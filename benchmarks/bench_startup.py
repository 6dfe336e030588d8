"""Where a command's time goes before it simulates: the interpreter, the imports, and loading
the compiled kernel from numba's cache.

    python benchmarks/bench_startup.py [--repeat 7] [--json]

Each figure is the median over `--repeat` fresh processes of this interpreter, on this
checkout's sources (``src/`` first on PYTHONPATH), after one warm-up run that compiles the
kernel if its cache is stale.  Measured:

1. wall time of whole processes: ``python -c pass``; ``import numpy``; ``import numba``;
   ``import bumpyline``; ``import bumpyline.engine`` (numba and the kernel module);
   ``bumpyline run --help``; ``bumpyline theory --phi 2.25 --sin-theta 0.08``;
   ``bumpyline run --e-n 1.3`` (a rejected input); ``bumpyline run`` of a tiny run;
2. inside one process, step by step: importing the engine; importing ``scipy.linalg`` (what
   numba's BLAS check imports when its target context first loads its registries); the rest
   of that first load (``cpu_target.target_context.refresh()``); the first ``simulate`` of a
   tiny run (loading the kernel's machine code from the cache, and the run); a second,
   identical ``simulate`` (the run alone).  The first minus the second is the cache load.

The machine may be shared: the load average at the start is printed; compare medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

TINY = "Scenario(line_balls=2, integrator='hybrid')"
CLI = "import sys; from bumpyline.cli import main; sys.argv[0] = 'bumpyline'; sys.exit(main())"

PROCESSES = {
    "python -c pass": ["-c", "pass"],
    "import numpy": ["-c", "import numpy"],
    "import numba": ["-c", "import numba"],
    "import bumpyline": ["-c", "import bumpyline"],
    "import bumpyline.engine": ["-c", "import bumpyline.engine"],
    "bumpyline run --help": ["-c", CLI, "run", "--help"],
    "bumpyline theory --phi 2.25 --sin-theta 0.08": ["-c", CLI, "theory", "--phi", "2.25",
                                                      "--sin-theta", "0.08"],
    "bumpyline run --e-n 1.3 (rejected)": ["-c", CLI, "run", "--e-n", "1.3"],
    "bumpyline run --line-balls 2 --integrator hybrid": ["-c", CLI, "run", "--line-balls", "2",
                                                          "--integrator", "hybrid",
                                                          "--no-progress"],
}

STEPS = f"""
import json, time
t0 = time.perf_counter()
from bumpyline import Scenario, simulate
import bumpyline.engine
t1 = time.perf_counter()
import scipy.linalg
t2 = time.perf_counter()
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()
cpu_target.typing_context.refresh()
t3 = time.perf_counter()
run1 = simulate({TINY}, progress=False)
t4 = time.perf_counter()
run2 = simulate({TINY}, progress=False)
t5 = time.perf_counter()
print(json.dumps({{"import bumpyline.engine": t1 - t0, "import scipy.linalg": t2 - t1,
                  "numba registries (rest)": t3 - t2, "first simulate": t4 - t3,
                  "second simulate": t5 - t4, "first Run.wall_time": run1.wall_time,
                  "second Run.wall_time": run2.wall_time}}))
"""


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def wall(args, env) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    env = _env()
    load = os.getloadavg()[0]
    subprocess.run([sys.executable, "-c", STEPS], env=env, check=True,
                   stdout=subprocess.DEVNULL)                        # warm the kernel cache
    procs = {k: [] for k in PROCESSES}
    steps: dict[str, list[float]] = {}
    for _ in range(a.repeat):                                        # interleaved
        for k, args in PROCESSES.items():
            procs[k].append(wall(args, env))
        out = subprocess.run([sys.executable, "-c", STEPS], env=env, check=True,
                             capture_output=True, text=True).stdout
        for k, v in json.loads(out).items():
            steps.setdefault(k, []).append(v)
    med = {k: statistics.median(v) for k, v in procs.items()}
    smed = {k: statistics.median(v) for k, v in steps.items()}
    if a.json:
        print(json.dumps({"processes": med, "steps": smed, "repeat": a.repeat,
                          "load_average": load}, indent=1))
        return 0
    sys.path.insert(0, str(SRC))
    from bumpyline import MODEL_VERSION, __version__

    print(f"# python benchmarks/bench_startup.py --repeat {a.repeat}")
    print(f"# bumpyline {__version__}, model version {MODEL_VERSION}")
    print(f"# medians of {a.repeat} fresh processes; load average at the start {load:.2f} "
          f"on {os.cpu_count()} cores; {sys.executable}")
    print("\nwhole processes (wall, s)")
    for k, v in med.items():
        print(f"  {v:7.3f}  {k}")
    print("\ninside one process (s)")
    for k, v in smed.items():
        print(f"  {v:7.3f}  {k}")
    print(f"  {smed['first simulate'] - smed['second simulate']:7.3f}  kernel cache load "
          "(first simulate - second)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
