"""The tables of docs/plane.md, "What the quick study found", from a 3D study's store.

    python benchmarks/plane_study_tables.py --store S [--quick] [--claims DIR/claims3d.json]

Reads the runs of `bumpyline reproduce --3d [--quick] --store S` back from the store (it
computes nothing new: a run missing from the store is an error) through the figure modules'
own `data()`, and prints, as markdown: the fitted laws of v̄_x against sin theta (the
`3d-velocity` figure's fits), the exponents of v̄_x against Phi (`3d-size`), and the verdicts
(from `claims3d.json`, the report's own).  The docs' tables are this script's output, pasted.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from bumpyline import MODEL_VERSION
from bumpyline.figures import _common as common
from bumpyline.figures import plane_size, plane_velocity


class _StoreOnly(common.Runner):
    """A Runner that refuses to compute: every run must already be in the store."""

    def run(self, scenarios, keep_arrays: bool = False):
        if not all(s in self.store for s in scenarios):
            raise SystemExit("some runs are not in the store: run `bumpyline reproduce --3d` "
                             "with this store first")
        return super().run(scenarios, keep_arrays)


def mm(x):
    return f"{1e3 * x:.1f}" if math.isfinite(x) else "–"


def g3(x):
    return f"{x:.3g}" if math.isfinite(x) else "–"


def laws(vel) -> list[str]:
    rows = [("| plane, Φ | B points | linear v̄ = a + b sin θ (m/s) | rse (mm/s) | square root "
             "v̄ = v0 + f √(sin θ − sin θ_AB) | rse (mm/s) | better |"),
            "|---|---|---|---|---|---|---|"]
    for plane, fs in vel["fits"].items():
        if plane == "line":
            continue
        for phi, f in fs.items():
            lin, sq = f["linear"], f["sqrt"]
            rows.append(
                f"| {plane}, {phi:g} | {f['n_B']} | a = {g3(lin['a'])} ± {g3(lin['a_err'])}, "
                f"b = {g3(lin['b'])} ± {g3(lin['b_err'])} | {mm(lin['rse'])} | v0 = "
                f"{g3(sq['v0'])}, f = {g3(sq['f'])} ± {g3(sq['f_err'])}, sin θ_AB = "
                f"{sq['sin_AB']:.3f} | {mm(sq['rse'])} | {f['better'] or '–'} |")
    lf = vel["fits"]["line"]
    phis = list(lf)
    rows.append(
        f"| 2D line, {' / '.join(f'{p:g}' for p in phis)} | "
        f"{' / '.join(str(lf[p]['n_B']) for p in phis)} | b = "
        f"{' / '.join(g3(lf[p]['linear']['b']) for p in phis)} | "
        f"{' / '.join(mm(lf[p]['linear']['rse']) for p in phis)} | f = "
        f"{' / '.join(g3(lf[p]['sqrt']['f']) for p in phis)} | "
        f"{' / '.join(mm(lf[p]['sqrt']['rse']) for p in phis)} | "
        f"{' / '.join({'square root': '√', 'linear': 'linear'}.get(lf[p]['better'], '–') for p in phis)} |")
    return rows


def sizes(size) -> list[str]:
    out = []
    for plane, d in size["planes"].items():
        f = d["fit"]
        vs = " / ".join(f"{v:.3f}" if r == "B" else f"({r})" for v, r in zip(d["v"], d["regions"]))
        out.append(f"- {plane}, sin θ = {d['sin_theta']:g}: v̄_x = {vs} m/s at Φ = "
                   f"{' / '.join(f'{p:g}' for p in d['phi'])}; α = {f['alpha']:.2f} ± "
                   f"{f['alpha_err']:.2f}")
    return out


def verdicts(path) -> list[str]:
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    rows = ["| # | verdict | measured |", "|---|---|---|"]
    for c in doc["claims"]:
        rows.append(f"| {c['number']} | {c['verdict']} | {c['measured']} |")
    m = doc["meta"]
    rows.append("")
    rows.append(f"(`{m.get('command')}`; model version {m.get('model_version')}; "
                f"{m.get('runs_computed')} runs computed, {m.get('runs_cached')} from the store; "
                f"wall time {m.get('wall_time', math.nan):.0f} s)")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--claims", help="the report's claims3d.json")
    a = ap.parse_args(argv)
    runner = _StoreOnly(a.store, workers=1)
    try:
        vel = plane_velocity.data(quick=a.quick, runner=runner)
        size = plane_size.data(quick=a.quick, runner=runner)
    finally:
        runner.close()
    print(f"<!-- python benchmarks/plane_study_tables.py {' '.join(argv or sys.argv[1:])} "
          f"(model version {MODEL_VERSION}) -->")
    print("\n".join(laws(vel)))
    print()
    print("\n".join(sizes(size)))
    if a.claims:
        print()
        print("\n".join(verdicts(a.claims)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
