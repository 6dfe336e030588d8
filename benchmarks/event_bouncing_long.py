"""The bouncing regime event-driven, beyond the kernel's 100 km: the impact map alone
(`bumpyline.dynamics.map_run`: the event integrator's flights and collisions, no soft
contact) over 1000 km, judged by the same steady-state criterion and law fits
(docs/dynamics.md, "The bouncing regime, event-driven").

    python benchmarks/event_bouncing_long.py [--distance 1e6] [--launches 6]
        [--points 2.25:0.3,2.25:0.5,...] [--out benchmarks/results/event_bouncing_long.txt]

Launches as the study's: from the top of line ball 0 at vx0 = 20 m/s with vy0 = 0.02 i,
sin theta = 0.25, mu = 0.13.  A launch whose ball approaches a line ball slower than
event_speed (where the kernel would start a soft contact) ends there ("slow") and is left
out of the criterion (said in the output).  Also the map's mean v_x over 50-100 km, to set
against the kernel's over the same stretch (benchmarks/results/event_bouncing.txt).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from bumpyline import Scenario
from bumpyline.dynamics import ImpactMap, OrbitError, fit_speed_laws, launch_state, map_run, steady_state
from bumpyline.engine import MODEL_VERSION
from bumpyline.scenario import ParameterError

POINTS = "2.25:0.3,2.25:0.5,2.25:0.7,2.25:0.9,2.0:0.5,3.0:0.5"


def binned(r, edges):
    idx = np.clip(np.searchsorted(edges, r["x"], side="right") - 1, 0, len(edges) - 2)
    keep = r["x"] <= edges[-1]
    sw = np.bincount(idx[keep], weights=r["w"][keep], minlength=len(edges) - 1)
    sv = np.bincount(idx[keep], weights=(r["v"] * r["w"])[keep], minlength=len(edges) - 1)
    return sv / np.where(sw > 0, sw, np.nan)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance", type=float, default=1e6)
    ap.add_argument("--launches", type=int, default=6)
    ap.add_argument("--points", default=POINTS)
    ap.add_argument("--out", default="benchmarks/results/event_bouncing_long.txt")
    a = ap.parse_args(argv)
    lines = [f"# python benchmarks/event_bouncing_long.py --distance {a.distance:g} "
             f"--launches {a.launches} --points {a.points}",
             f"# model version {MODEL_VERSION}; start load {os.getloadavg()[0]:.2f} "
             f"(2 shared cores), {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"]
    t0 = time.time()
    for pair in a.points.split(","):
        phi, e_n = (float(v) for v in pair.split(":"))
        s = Scenario(phi=phi, e_n=e_n, sin_theta=0.25, vx0=20.0)
        m = ImpactMap.from_scenario(s)
        runs = [map_run(m, launch_state(m, 20.0, 0.02 * i), a.distance)
                for i in range(a.launches)]
        done = [r for r in runs if r["end"] == "distance"]
        slow = [f"{r['distance'] / 1000:.4g} km" for r in runs if r["end"] == "slow"]
        head = (f"phi={phi:g} e_n={e_n:g}: {len(done)} of {len(runs)} launches reach "
                f"{a.distance / 1000:g} km (slow ends at: {', '.join(slow) or 'none'}); "
                f"impacts/km {np.mean([r['impacts'] / r['distance'] * 1000 for r in runs]):.3g}")
        lines.append(head)
        mid = [np.average(r["v"][(r["x"] > 5e4) & (r["x"] < 1e5)],
                       weights=r["w"][(r["x"] > 5e4) & (r["x"] < 1e5)])
               for r in runs if r["distance"] > 1e5]
        if mid:
            lines.append(f"   map: mean v_x over 50-100 km {np.mean(mid):.4g} +- "
                         f"{np.std(mid, ddof=1) / math.sqrt(len(mid)) if len(mid) > 1 else 0:.2g}"
                         " m/s")
        try:
            st = steady_state([(r["x"], r["v"], r["w"]) for r in done])
        except (OrbitError, ParameterError) as exc:
            lines.append(f"   no verdict: {exc}")
            print("\n".join(lines[-3:]), flush=True)
            continue
        if True:
            lines.append(f"   {st['verdict']}: rise over the last half {st['rise']:+.4g} +- "
                         f"{st['rise_error']:.2g} m/s (t = {st['t_crit']:.3g}), mean v_x of the "
                         f"last half {st['speed']:.4g} m/s; rises "
                         + ", ".join(f"{v:+.3g}" for v in st["rises"]))
            edges = np.linspace(0.0, a.distance, 21)
            prof = np.array([binned(r, edges) for r in done])
            ok = np.all(np.isfinite(prof), axis=0)
            xc = 0.5 * (edges[1:] + edges[:-1])
            laws = fit_speed_laws(xc[ok], prof[:, ok])
            lines.append("   laws (chi2/dof, delta AIC): " + "; ".join(
                f"{n} {laws[n]['chi2']:.3g}/{laws[n]['dof']}, {laws[n]['delta_aic']:.3g}"
                for n in ("constant", "linear", "sqrt", "power", "saturating")))
            pw, sa = laws["power"], laws["saturating"]
            lines.append(f"   best {laws['best']}; power b = {pw['params'][1]:.3g} (68 %: "
                         f"{pw['interval'][1][0]:.3g} to {pw['interval'][1][1]:.3g}); saturating "
                         f"v_inf = {sa['params'][0]:.4g} (68 %: {sa['interval'][0][0]:.4g} to "
                         f"{sa['interval'][0][1]:.4g}) m/s, L = {sa['params'][2] / 1000:.4g} km")
            lines.append("   profile (km: m/s): " + ", ".join(
                f"{x / 1000:.0f}: {v:.1f}" for x, v in zip(xc, np.nanmean(prof, axis=0))))
        print("\n".join(lines[-6:]), flush=True)
    lines.append(f"# wall {time.time() - t0:.0f} s, end load {os.getloadavg()[0]:.2f}")
    with open(a.out, "w") as f:
        f.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
