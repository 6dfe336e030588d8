"""3D study: trajectories seen from above (y across the slope against x down it), and the 3D
impact angle and azimuth.

Parameters: the triangular lattice at alpha = 0 and 15 degrees (Phi = 2.25, sin theta =
0.07), the square lattice at alpha = 0 (Phi = 2, sin theta = 0.06: its groove) and the
dense disordered plane (coverage 0.8, seed 0, Phi = 3, sin theta = 0.06); e_n = 0.7, mu =
0.13; the study's lateral offsets y0, each on the same plane, over long runs.

What the issue's independent runs report: on the square lattice at alpha = 0 the ball can
roll in the groove between two rows, perfectly periodically; lateral diffusion then comes from
rare row crossings.  On the triangular lattice the motion is intermittent.  The lateral
wandering (y against x) is what D_y measures.  Panel (a) shows the start of one run with the
plane's spheres to scale; (f) the distribution of the impact azimuth psi = atan2(n_y, n_x) of
the line of centres n (from the sphere to the ball: pi when the ball meets the sphere ahead of
it, on the sphere's uphill side; 0 on its downhill side), with the mean impact angle gamma
from the normal.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from . import _plane as pl

KEY = "3d-paths"
OUTPUTS = ("plane_paths",)
TITLE = "3D: trajectories seen from above, impact angle and azimuth"
CAPTION = ("Triangular lattice (alpha = 0, 15 deg; Phi = 2.25, sin theta = 0.07), square lattice "
           "(groove; Phi = 2, sin theta = 0.06), dense disordered plane (Phi = 3, sin theta = 0.06).")
PAPER = ("Issue: rolling in the square lattice's groove, intermittent motion on the "
         "triangular lattice, lateral wandering.")
CLAIMS = ()

CASES = (
    ("triangular, alpha = 0", "triangular", dict(phi=2.25, sin_theta=0.07, alpha_deg=0.0)),
    ("triangular, alpha = 15 deg", "triangular", dict(phi=2.25, sin_theta=0.07, alpha_deg=15.0)),
    ("square, alpha = 0 (groove)", "square", dict(phi=2.0, sin_theta=0.06, alpha_deg=0.0)),
    ("disordered", "disordered", dict(phi=3.0, sin_theta=0.06)),
)
#: Points kept of each path (evenly spaced windows).
MAX_POINTS = 3000


def _scenarios(p, runner):
    return {label: pl.launches_of(pl.plane_scenario(runner, plane, line_balls=p.paths_line_balls,
                                                    **kw), p.launches, planes=False)
            for label, plane, kw in CASES}


def plan(quick: bool = False, runner=None):
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        return [(s, True) for group in _scenarios(p, rr).values() for s in group]


def data(quick: bool = False, runner=None) -> dict:
    from ..analysis import measure, steady_start_time

    p = pl.preset3d(quick)
    cases = {}
    with common.borrowed(runner) as rr:
        for label, group in _scenarios(p, rr).items():
            paths = []
            for s in group:
                rec = rr.record(s)
                w = rec.windows
                step = max(1, len(w) // MAX_POINTS)
                m = measure(rec)
                t0 = steady_start_time(rec)
                imp = rec.impacts[rec.impacts["t"] >= t0] if math.isfinite(t0) else rec.impacts
                paths.append({"y0": s.launch_y0, "x": w["x"][::step], "y": w["y"][::step],
                              "regime": m.regime, "diffusion_y": m.diffusion_y,
                              "mean_velocity_x": m.mean_velocity_x,
                              "gamma": imp["gamma"], "psi": imp["psi"],
                              "termination": rec.termination})
            cases[label] = {"scenario": group[0].to_dict(), "paths": paths}
    return {"figure": "plane_paths", "quick": quick, "cases": cases,
            "line_balls": p.paths_line_balls}


def plot(data: dict, ax=None):
    """Six panels: (a) the start of the first triangular run over the plane's spheres, (b)-(e)
    y against x for every launch of each case, (f) the impact azimuth's distribution."""
    plt = common.pyplot()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    from ..plane import build_tile
    from ..scenario import Scenario

    fig = None
    if ax is None:
        fig, ax = plt.subplots(2, 3, figsize=(14, 7.5))
    axes = np.asarray(ax).ravel()
    labels = list(data["cases"])
    # (a) zoom: the first 25 spacings of the first case, the spheres to scale
    first = data["cases"][labels[0]]
    s = Scenario.from_dict(first["scenario"])
    pth = first["paths"][0]
    sel = pth["x"] <= 25 * s.pitch
    x, y = pth["x"][sel], pth["y"][sel]
    a = axes[0]
    if len(x):
        lo = np.array([min(0.0, x.min()) - 2 * s.R, min(y.min(), 0.0) - 2 * s.R])
        hi = np.array([x.max() + 2 * s.R, max(y.max(), 0.0) + 2 * s.R])
        c = build_tile(s).spheres_near(*(0.5 * (lo + hi)), 0.5 * float(np.hypot(*(hi - lo))))
        c = c[np.all((c > lo) & (c < hi), axis=1)]
        a.add_collection(PatchCollection([Circle(q, s.r) for q in c], fc="0.88", ec="0.55",
                                         lw=0.3))
        a.plot(x, y, color="C3", lw=0.9)
        a.set_xlim(lo[0], hi[0])
        a.set_ylim(lo[1], hi[1])
        a.set_aspect("equal")
    a.set_title(f"(a) {labels[0]}: the first 25 spacings", fontsize="small")
    a.set_xlabel("x (m)")
    a.set_ylabel("y (m)")
    for k, label in enumerate(labels):
        a = axes[1 + k]
        for j, pth in enumerate(data["cases"][label]["paths"]):
            a.plot(pth["x"], pth["y"], lw=0.7, color=f"C{j}",
                   label=f"y0 = {1e3 * pth['y0']:g} mm: {pth['regime']}")
        a.set_title(f"({'bcde'[k]}) {label}", fontsize="small")
        a.set_xlabel("x down the slope (m)")
        a.set_ylabel("y across (m)")
        a.legend(fontsize="xx-small", loc="best")
    a = axes[5]
    bins = np.linspace(-math.pi, math.pi, 73)
    for k, label in enumerate(labels):
        psi = np.concatenate([pth["psi"] for pth in data["cases"][label]["paths"]])
        gam = np.concatenate([pth["gamma"] for pth in data["cases"][label]["paths"]])
        if len(psi):
            a.hist(np.degrees(psi), bins=np.degrees(bins), histtype="step", density=True,
                   color=f"C{k}", label=f"{label}: mean $\\gamma$ = "
                   f"{math.degrees(float(np.mean(gam))):.1f}$^\\circ$")
    a.set_xlabel(r"impact azimuth $\psi$ (deg; 180: uphill side of the sphere)")
    a.set_ylabel("density")
    a.set_title("(f) impacts after the transient", fontsize="small")
    a.legend(fontsize="xx-small")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "plane_paths", 2, 3, figsize=(14, 7.5))


def measured(data: dict) -> list[str]:
    out = []
    for label, case in data["cases"].items():
        ys = [float(np.max(np.abs(p["y"] - p["y"][0]))) if len(p["y"]) else math.nan
              for p in case["paths"]]
        regs = "".join(p["regime"] for p in case["paths"])
        dy = [p["diffusion_y"] for p in case["paths"] if math.isfinite(p["diffusion_y"])]
        out.append(f"{label}: regimes {regs}; largest lateral excursion "
                   f"{1e3 * np.nanmax(ys):.1f} mm"
                   + (f"; D_y {np.median(dy):.3g} m^2/s (median)" if dy else ""))
    return out
