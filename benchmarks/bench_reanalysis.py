"""Benchmark of re-analysis: every stored record analysed again with other thresholds, no MD.

    python benchmarks/bench_reanalysis.py --store report/runs.sqlite [--repeat 3] [--json]
                                          [--estimate-full] [--out FILE]

The store is the one `bumpyline reproduce --quick --out report/` writes (report/runs.sqlite).

1. Re-analysis: every record of the store's model version is read, decoded and measured with
   analysis settings other than the defaults (transient 10 line balls, drift_tol 0.1, 10
   steady windows needed), `--repeat` times; the median wall time (goal: under 30 s for the
   quick store).  The kernel is replaced by a function that raises, so the benchmark fails if
   anything simulates.  The regimes found are counted against the stored default analysis.
2. Size: the file's bytes, bytes per run, and what the records hold (windows, impacts).
3. With `--estimate-full`: the store of the full reproduction, estimated from these records'
   sizes (see `estimate_full`; docs/sweeps.md, "How large a store grows").

The machine may be shared: the load average at the start is printed with the numbers.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import statistics
import sys
import time


def reanalyse(path, settings):
    """(seconds, runs, regimes) of one pass over every record of the store."""
    from bumpyline.analysis import measure
    from bumpyline.store import Store

    t = time.perf_counter()
    regimes = collections.Counter()
    n = 0
    with Store(path, readonly=True) as store:
        for rec in store.records():
            regimes[measure(rec, settings).regime] += 1
            n += 1
    return time.perf_counter() - t, n, regimes


def sizes(path):
    """Per run: (scenario, bytes of record and tables, stored windows, impacts)."""
    import sqlite3

    from bumpyline.scenario import Scenario

    out = []
    with sqlite3.connect(f"file:{os.path.abspath(path)}?mode=ro", uri=True) as c:
        for sc, rec, blob in c.execute("SELECT scenario, record, tables FROM runs"):
            head_len = int.from_bytes(blob[4:8], "little")
            rows = json.loads(blob[8:8 + head_len])["rows"]
            out.append((Scenario.from_dict(json.loads(sc)), len(rec) + len(blob) + 200,
                        rows["windows"], rows["impacts"], json.loads(rec)))
    return out


def estimate_full(records) -> dict:
    """The full reproduction's store, from the quick store's records.

    Method: a least-squares fit of a record's bytes against its stored windows and impacts
    (bytes = a + b windows + c impacts) over the quick records; for every run the full
    presets plan (`plan(quick=False)` of each figure) the windows and impacts per line ball
    of the quick records with the same Phi, r and k_n (at the same timestep ratio), times its
    line balls, windows capped by the store's merging at STORE_MAX_WINDOWS; the phase searches,
    which no plan lists, as the quick store's search runs scaled by the full preset's number of
    Phi and launches, its finer scan and resolution (inclinations per search: 0.09 / step +
    2 log2(step / resolution)) and its longer lines.
    """
    import numpy as np

    from bumpyline import figures as F
    from bumpyline.figures import _common as C
    from bumpyline.store import STORE_MAX_WINDOWS

    w = np.array([r[2] for r in records], float)
    i = np.array([r[3] for r in records], float)
    b = np.array([r[1] for r in records], float)
    A = np.column_stack([np.ones_like(w), w, i])
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)

    per = collections.defaultdict(lambda: [0.0, 0.0, 0.0])  # windows, impacts, balls
    for sc, _, nw, ni, rec in records:
        k = (sc.phi, sc.r, sc.k_n, round(sc.timestep / sc.dt_default, 3))
        balls = max(rec["line_balls_passed"], 1)
        merges = rec["window_merges"]
        per[k][0] += nw * 2 ** merges
        per[k][1] += ni
        per[k][2] += balls
    fallback = [sum(v[j] for v in per.values()) for j in range(3)]

    def stored_windows(n):
        while n > STORE_MAX_WINDOWS:
            n /= 2
        return n

    total, n_runs = 0.0, 0
    with C.Runner() as runner:
        seen = set()
        for key in F.keys():
            for s, _ in F.get(key).plan(False, runner):
                if repr(s) in seen:
                    continue
                seen.add(repr(s))
                k = (s.phi, s.r, s.k_n, round(s.timestep / s.dt_default, 3))
                ww, ii, bb = per.get(k, fallback)
                total += coef[0] + coef[1] * stored_windows(ww / bb * s.line_balls) \
                    + coef[2] * ii / bb * s.line_balls
                n_runs += 1
    # phase searches: runs of the quick store not in any quick plan
    quick_planned = set()
    with C.Runner() as runner:
        for key in F.keys():
            quick_planned |= {repr(s) for s, _ in F.get(key).plan(True, runner)}
    phase = [r for r in records if repr(r[0]) not in quick_planned]
    q, f = C.QUICK, C.FULL

    def per_search(pr):  # inclinations of a search: the coarse scan to theta_BC ~ 0.09 and
        return 0.09 / pr.phase_step + 2 * math.log2(pr.phase_step / pr.phase_resolution)

    scale_runs = (len(f.phase_phis) / len(q.phase_phis) * per_search(f) / per_search(q)
                  * len(f.phase_launches) / len(q.phase_launches))
    phase_bytes = sum(min(r[1] * f.phase_line_balls / max(r[0].line_balls, 1),
                          coef[0] + coef[1] * STORE_MAX_WINDOWS + coef[2] * r[3]
                          * f.phase_line_balls / max(r[0].line_balls, 1)) for r in phase)
    total += phase_bytes * scale_runs
    n_runs += int(len(phase) * scale_runs)
    return {"bytes": total, "runs": n_runs, "fit_bytes": list(map(float, coef)),
            "phase_runs_quick": len(phase)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--store", required=True, help="the store of reproduce --quick")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--estimate-full", action="store_true")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", help="also write the text output to this file")
    args = p.parse_args(argv)
    if not os.path.exists(args.store):
        p.exit(2, f"no store at {args.store}: run `bumpyline reproduce --quick --out report/` "
                  "and pass --store report/runs.sqlite\n")

    from bumpyline import _kernel as K
    from bumpyline.analysis import AnalysisSettings
    from bumpyline.engine import MODEL_VERSION

    def no_md(*a, **k):
        raise RuntimeError("re-analysis ran the MD")

    K.advance = no_md
    load = os.getloadavg()[0]
    other = AnalysisSettings(transient_line_balls=10, drift_tol=0.1, min_steady_windows=10)
    times = []
    for _ in range(args.repeat):
        sec, n, regimes = reanalyse(args.store, other)
        times.append(sec)
    _, _, default = reanalyse(args.store, AnalysisSettings())
    recs = sizes(args.store)
    file_bytes = os.path.getsize(args.store)
    res = {
        "command": "python benchmarks/bench_reanalysis.py " + " ".join(argv or sys.argv[1:]),
        "model_version": MODEL_VERSION, "load_average": load, "runs": n,
        "reanalysis_seconds_median": statistics.median(times), "reanalysis_seconds": times,
        "regimes_other_settings": dict(regimes), "regimes_default": dict(default),
        "store_bytes": file_bytes, "bytes_per_run": file_bytes / max(n, 1),
        "stored_windows": int(sum(r[2] for r in recs)),
        "stored_impacts": int(sum(r[3] for r in recs)),
        "record_bytes": int(sum(r[1] for r in recs)),
    }
    if args.estimate_full:
        res["full_estimate"] = estimate_full(recs)
    if args.json:
        text = json.dumps(res, indent=2)
    else:
        lines = [
            f"# {res['command']}",
            f"# model version {MODEL_VERSION}; load average {load:.2f} at the start "
            f"(shared machine)",
            f"re-analysis of {n} records with other thresholds, no MD: median "
            f"{res['reanalysis_seconds_median']:.2f} s "
            f"({', '.join(f'{t:.2f}' for t in times)} s; "
            f"{1e3 * res['reanalysis_seconds_median'] / max(n, 1):.2f} ms a run)",
            f"regimes, default settings: {dict(sorted(default.items()))}; other settings: "
            f"{dict(sorted(regimes.items()))}",
            f"store: {file_bytes / 1e6:.1f} MB for {n} runs ({res['bytes_per_run'] / 1e3:.1f} kB "
            f"a run); records hold {res['stored_windows']} windows and "
            f"{res['stored_impacts']} impacts in {res['record_bytes'] / 1e6:.1f} MB",
        ]
        if args.estimate_full:
            e = res["full_estimate"]
            lines.append(f"full reproduction, estimated: {e['bytes'] / 1e9:.2f} GB for about "
                         f"{e['runs']} runs (bytes = {e['fit_bytes'][0]:.0f} + "
                         f"{e['fit_bytes'][1]:.2f} x windows + {e['fit_bytes'][2]:.2f} x "
                         "impacts per record)")
        text = "\n".join(lines)
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
