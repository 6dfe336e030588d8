"""The tables of docs/plane.md, "What the quick study found", from a 3D study's store.

    python benchmarks/plane_study_tables.py --store S [--quick] [--claims DIR/claims3d.json]

Reads the runs of `bumpyline reproduce --3d [--quick] --store S` back from the store (it
computes nothing new: a run missing from the store is an error) through the figure modules'
own `data()`, and prints, as markdown: the fitted laws of v̄_x against sin theta (the
`3d-velocity` figure's three laws, 95 % intervals, AICc / AIC / BIC), the exponents of v̄_x
against Phi (`3d-size`), the stopping distances (`3d-stopping`), and the verdicts
(from `claims3d.json`, the report's own).  The docs' tables are this script's output, pasted.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from bumpyline import MODEL_VERSION
from bumpyline.figures import _common as common
from bumpyline.figures import plane_size, plane_stopping, plane_velocity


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


def ci(f, name) -> str:
    lo, hi = f[name + "_ci"]
    b = " (bound)" if name in f.get("bounded", []) else ""
    return f"{g3(f[name])} [{g3(lo)}, {g3(hi)}]{b}"


def crit(f) -> str:
    return f"{f['aicc']:.1f} / {f['aic']:.1f} / {f['bic']:.1f}" if math.isfinite(f["aic"]) else "–"


def laws(vel) -> list[str]:
    rows = [("| plane, Φ | points (every launch B) | v̄ = b sin θ: b (m/s) [95 %] | v̄ = a + b sin θ: a, b | "
             "v̄ = v0 + f √(sin θ − sin θ_AB): v0, f, sin θ_AB | AICc / AIC / BIC (origin; "
             "linear; √) | ΔAICc (origin / linear / √) | decision |"),
            "|---|---|---|---|---|---|---|---|"]
    for plane, fs in vel["fits"].items():
        for phi, f in fs.items():
            o, lin, sq = f["origin"], f["linear"], f["sqrt"]
            d = f["delta"]
            dd = " / ".join(f"{d[k]:.1f}" for k in ("origin", "linear", "sqrt")) if d else "–"
            name = "2D line" if plane == "line" else plane
            rows.append(
                f"| {name}, {phi:g} | {f['n_B']} | {ci(o, 'b')} | a = {ci(lin, 'a')}, b = "
                f"{ci(lin, 'b')} | v0 = {ci(sq, 'v0')}, f = {ci(sq, 'f')}, sin θ_AB = "
                f"{ci(sq, 'sin_AB')} | {crit(o)}; {crit(lin)}; {crit(sq)} | {dd} | "
                f"{f['decision'] or '– (fewer than 6 points)'} |")
    return rows


def stopping(st) -> list[str]:
    r = st["r"]
    rows = ["| Φ, sin θ | stopped / launches | L/r mean ± se | median | std / mean | "
            "metastable | in the fit |", "|---|---|---|---|---|---|---|"]
    for (phi, s), d in st["points"].items():
        rows.append(f"| {phi:g}, {s:g} | {int(d['stopped'].sum())} / {d['n']} | "
                    f"{g3(d['L_mean'] / r)} ± {g3(d['L_se'] / r)} | {g3(d['L_median'] / r)} | "
                    f"{g3(d['L_cv'])} | {int(d['metastable'].sum())} | "
                    f"{'yes' if d['in_fit'] else 'no'} |")
    rows.append("")
    for name, lab in (("origin", "ln(L/r) = A Φ³ sin²θ"), ("free", "ln(L/r) = c + A Φ³ sin²θ")):
        f = st["fits"].get(name)
        if f:
            rows.append(f"- {lab}: A = {f['A']:.3g} ± {f['A_err']:.2g}"
                        + (f", c = {f['c']:.3g} ± {f['c_err']:.2g}" if name == "free" else "")
                        + f"; χ² = {f['chi2']:.3g} on {f['dof']} dof, p = {f['p']:.2g}")
    return rows


def metastable(vel) -> list[str]:
    rows = []
    for plane, by_phi in vel["metastable"].items():
        for phi, ms in by_phi.items():
            for m in ms:
                rows.append(f"- velocity curve, {plane}, Φ = {phi:g}, sin θ = "
                            f"{m['sin_theta']:g} (region {m['region']}): {m['metastable']} of "
                            f"{m['launches']} launches came to rest after more than "
                            f"{vel['meta_spacings']} of {vel['line_balls']} spacings")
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
        stop = plane_stopping.data(quick=a.quick, runner=runner)
    finally:
        runner.close()
    print(f"<!-- python benchmarks/plane_study_tables.py {' '.join(argv or sys.argv[1:])} "
          f"(model version {MODEL_VERSION}) -->")
    print("\n".join(laws(vel)))
    print()
    print("\n".join(sizes(size)))
    print()
    print("\n".join(stopping(stop) + metastable(vel)))
    if a.claims:
        print()
        print("\n".join(verdicts(a.claims)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
