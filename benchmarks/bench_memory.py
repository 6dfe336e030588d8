"""Peak resident memory of long runs, each in a fresh process.

    python benchmarks/bench_memory.py [--line-balls 1000000] [--out benchmarks/results/memory.txt]

A hybrid run of 10^6 line balls without impact recording (``simulate(...,
record_impacts=False)``): its memory must not grow with what the run could record, only with
the line (8 bytes of centre and 4 of contact bookkeeping per line ball) and the window table
(at most 2**16 rows, merged in pairs beyond).  The same run with impact recording and the
bare interpreter with bumpyline imported are measured beside it, so the run's own share shows.
Peak RSS is the child's ``ru_maxrss`` (Linux: KiB).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
from bumpyline import Scenario, simulate
from bumpyline.engine import MODEL_VERSION
n, what = int(sys.argv[1]), sys.argv[2]
out = {"model_version": MODEL_VERSION}
if what != "import":
    s = Scenario(integrator="hybrid", line_balls=n, max_time=1e5)
    t0 = time.perf_counter()
    run = simulate(s, progress=False, record_impacts=(what == "impacts"))
    out.update(wall=time.perf_counter() - t0, regime=run.regime, passed=run.line_balls_passed,
               simulated_time=run.simulated_time, impacts=len(run.impacts),
               windows=len(run.record.windows), merges=run.record.window_merges,
               mean_velocity=run.mean_velocity)
out["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(out))
"""


def measure(n: int, what: str) -> dict:
    cp = subprocess.run([sys.executable, "-c", CHILD, str(n), what], capture_output=True,
                        text=True, check=True)
    return json.loads(cp.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--line-balls", type=int, default=10**6)
    ap.add_argument("--out", default="benchmarks/results/memory.txt")
    ap.add_argument("--skip-impacts", action="store_true",
                    help="do not measure the run with impact recording")
    a = ap.parse_args(argv)
    rows = [("python + import bumpyline", measure(a.line_balls, "import"))]
    rows.append((f"hybrid, {a.line_balls} line balls, record_impacts=False",
                 measure(a.line_balls, "quiet")))
    if not a.skip_impacts:
        rows.append((f"hybrid, {a.line_balls} line balls, impacts recorded",
                     measure(a.line_balls, "impacts")))
    cmd = "python benchmarks/bench_memory.py" + (
        f" --line-balls {a.line_balls}" if a.line_balls != 10**6 else "") + (
        " --skip-impacts" if a.skip_impacts else "")
    lines = [f"$ {cmd}",
             f"model version {rows[0][1]['model_version']}; peak resident memory (ru_maxrss) of "
             f"a fresh process; load average {os.getloadavg()[0]:.1f}", ""]
    for name, r in rows:
        extra = "" if "wall" not in r else (
            f"  (regime {r['regime']}, {r['passed']} line balls passed in "
            f"{r['simulated_time']:.4g} s simulated, {r['wall']:.1f} s wall; {r['impacts']} "
            f"impact rows, {r['windows']} windows after {r['merges']} merges)")
        lines.append(f"{name}: {r['max_rss_mb']:.1f} MB{extra}")
    text = "\n".join(lines) + "\n"
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(text, encoding="utf-8")
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
