"""Write tests/data/kernel_reference.npz: the kernel's raw output on fixed scenarios.

    python benchmarks/make_kernel_reference.py [--rev 6fc2026] [--out FILE.npz]

tests/test_kernel.py compares the current kernel with this file: the restructured kernel must
give the same impacts, windows, final state and energy counters as the kernel of `--rev` (the
reference was made from 6fc2026, the last single-loop kernel).  The old kernel is driven with
its own packing and Scenario (benchmarks/revision.py), through the same chunked loop as its
`simulate` (grow the impact table, grow or merge the window table).

Every scenario gives its timestep explicitly (so that a change of the default dt rule does not
change the reference) and ends by passing its `line_balls` (not by a stop rule that may change);
the file records, per case, the scenario's fields, the termination and the raw tables.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from revision import REPO, load_engine, old_scenario  # noqa: E402

INTEGRATORS = ("gear", "verlet", "hybrid")

#: name -> Scenario fields.  40-200 line balls each; windows long enough to keep the file small.
CASES = {
    # region B at the paper's default point
    "region_b": dict(phi=2.25, sin_theta=0.08, line_balls=40, dt=9.6e-6, window=2000),
    # a small ball, steeper line
    "phi_1.5": dict(phi=1.5, sin_theta=0.12, line_balls=40, dt=3.9e-6, window=5000),
    # gaps between the line balls
    "epsilon_0.2": dict(phi=2.0, sin_theta=0.08, epsilon=0.2, line_balls=40, dt=8e-6,
                        window=4000),
    # a disordered line
    "disordered": dict(phi=2.25, sin_theta=0.08, epsilon_max=0.3, seed=1, line_balls=40,
                       dt=9.6e-6, window=4000),
    # elastic and frictionless, launched down into the first valley (no dissipation at all)
    "elastic_valley": dict(e_n=1.0, mu=0.0, sin_theta=0.02, start="valley", vx0=0.3, vy0=-0.1,
                           line_balls=40, runaway_flight=1e4, dt=9.5e-6, window=20000),
    # hopping near the top of region B, flights longer than a pitch (no runaway stop)
    "hopping": dict(phi=2.25, sin_theta=0.125, line_balls=40, runaway_flight=1e3, dt=9.6e-6,
                    window=1000),
}


def run_old(engine, fields):
    """Drive the old kernel as its `simulate` did; return its raw arrays and termination."""
    K = engine.K
    s = old_scenario(engine, fields)
    line_x, i0, prm, st, ist, active_row, imp, win = engine.initial_state(s)
    merges = 0
    while True:
        status = K.advance(st, ist, prm, line_x, active_row, imp, win, engine.CHUNK_STEPS)
        if status == K.GROW_IMPACTS:
            imp = np.concatenate((imp, np.empty_like(imp)))
        elif status == K.GROW_WINDOWS:
            n = ist[K.I_NWIN]
            if n >= engine.MAX_WINDOWS:
                raise RuntimeError("a reference case must not merge windows")
            bigger = np.empty((min(2 * win.shape[0], engine.MAX_WINDOWS), K.NW))
            bigger[:n] = win[:n]
            win = bigger
        elif status != K.RUNNING:
            break
    return {
        "termination": engine._TERMINATION[status],
        "impacts": imp[: ist[K.I_NIMP]].copy(),
        "windows": win[: ist[K.I_NWIN]].copy(),
        "st": st.copy(),
        "ist": ist.copy(),
        "i0": i0,
        "merges": merges,
    }


def slot_names(K, prefix):
    """{name: index} of the kernel's state slots with this prefix (S_ or I_)."""
    return {n: getattr(K, n) for n in dir(K) if n.startswith(prefix) and n.isupper()}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rev", default="6fc2026")
    p.add_argument("--out", default=str(REPO / "tests" / "data" / "kernel_reference.npz"),
                   help="default: tests/data/kernel_reference.npz")
    args = p.parse_args(argv)
    engine = load_engine(args.rev)
    K = engine.K
    s_slots = slot_names(K, "S_")
    i_slots = slot_names(K, "I_")
    arrays = {}
    meta = {"revision": engine.REVISION, "model_version": engine.MODEL_VERSION,
            "numba": __import__("numba").__version__, "cases": {},
            "command": " ".join(["python benchmarks/make_kernel_reference.py",
                                 *(argv or sys.argv[1:])])}
    for name, fields in CASES.items():
        for integ in INTEGRATORS:
            key = f"{name}/{integ}"
            f = {**fields, "integrator": integ}
            out = run_old(engine, f)
            if out["termination"] != "line_balls":
                raise RuntimeError(f"{key} ended by {out['termination']}, not line_balls")
            arrays[key + "/impacts"] = out["impacts"]
            arrays[key + "/windows"] = out["windows"]
            # the state by slot name, so that a new slot layout can still be compared
            arrays[key + "/st"] = np.array([out["st"][i] for i in s_slots.values()])
            arrays[key + "/ist"] = np.array([out["ist"][i] for i in i_slots.values()])
            meta["cases"][key] = {"fields": f, "termination": out["termination"],
                                  "i0": int(out["i0"])}
            print(f"{key:28s} impacts {len(out['impacts']):5d}  windows {len(out['windows']):5d}"
                  f"  steps {out['ist'][K.I_STEP]:8d}")
    meta["st_names"] = list(s_slots)
    meta["ist_names"] = list(i_slots)
    meta["impact_columns"] = [n for n in dir(K) if n.startswith("C_")]
    meta["window_columns"] = [n for n in dir(K) if n.startswith("W_")]
    meta["impact_index"] = {n: getattr(K, n) for n in meta["impact_columns"]}
    meta["window_index"] = {n: getattr(K, n) for n in meta["window_columns"]}
    arrays["meta"] = np.array(json.dumps(meta))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **arrays)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB) from {engine.REVISION[:12]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
