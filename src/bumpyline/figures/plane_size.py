"""3D study: v̄_x against the size ratio Phi = R/r at a fixed inclination, and its exponent.

Parameters: the triangular lattice (orientations away from the grooves) at sin theta = 0.05
and the dense disordered plane (coverage 0.8, several seeds) at sin theta = 0.06
(inclinations where every Phi of the quick grid moves steadily at 800 spacings; at 0.07 the
triangular lattice at Phi = 4 runs away) (`PlanePreset.size_phis`, `size_sin`), r = 5 mm
fixed (R = Phi r grows), e_n = 0.7, mu = 0.13, several launches, each on its own plane, over
long runs.

What the experiments report: v̄ grows as (R/r)^alpha with alpha ~ 1.3 (Riguidel et al. 1994),
and a viscous friction coefficient scaling as (R/r)^(-3/2) (Samson et al.), which at a fixed
inclination means v̄ = M g sin(theta) / eta ~ (R/r)^(3/2).  The exponent is fitted by
weighted least squares on log v̄_x against log Phi over the steady points, with the larger of
the error from the error bars and from the scatter; it matches a value when within two
standard errors of it or 0.15, whichever is larger.  Claims checked here: 7 and 8 of the 3D
part.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from . import _plane as pl

KEY = "3d-size"
OUTPUTS = ("plane_size",)
TITLE = "3D: v̄_x against Phi at a fixed inclination"
CAPTION = ("Triangular lattice (sin theta = 0.05), dense disordered plane (sin theta = 0.06); "
           "r = 5 mm; one plane per launch.")
PAPER = ("Experiments: v̄ ~ (R/r)^alpha, alpha ~ 1.3; viscosity ~ (R/r)^(-3/2), i.e. "
         "v̄ ~ (R/r)^(3/2).")
CLAIMS = (7, 8)


def _bases(p, runner):
    return {plane: [pl.plane_scenario(runner, plane, phi=phi, sin_theta=p.size_sin[plane],
                                      line_balls=p.long_line_balls) for phi in phis]
            for plane, phis in p.size_phis.items()}


def plan(quick: bool = False, runner=None):
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        return [(s, False) for group in _bases(p, rr).values() for b in group
                for s in pl.launches_of(b, p.launches)]


def data(quick: bool = False, runner=None) -> dict:
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        pts = {plane: pl.run_points(rr, group, p.launches) for plane, group in _bases(p, rr).items()}
    res = {}
    for plane, ps in pts.items():
        phis = np.array(p.size_phis[plane], dtype=float)
        v = np.array([pt["v"] for pt in ps])
        e = np.array([pt["v_err"] for pt in ps])
        regions = [pt["region"] for pt in ps]
        b = np.array([r == "B" for r in regions])
        fit = pl.fit_power(phis[b], v[b], e[b])
        res[plane] = {"phi": phis, "v": v, "v_err": e, "regions": regions,
                      "sin_theta": p.size_sin[plane], "fit": fit}
    return {"figure": "plane_size", "quick": quick, "planes": res,
            "line_balls": p.long_line_balls, "launches": p.launches}


def plot(data: dict, ax=None):
    """v̄_x against Phi (log-log) per plane, its power-law fit, and slopes 1.3 and 1.5."""
    fig, ax = common.new_axes(ax, figsize=(5.6, 4.2))
    for k, (plane, d) in enumerate(data["planes"].items()):
        b = np.array([r == "B" for r in d["regions"]])
        f = d["fit"]
        lab = f"{pl.PLANE_LABELS[plane]}, sin$\\theta$ = {d['sin_theta']:g}"
        if math.isfinite(f["alpha"]):
            lab += rf": $\alpha$ = {f['alpha']:.2f} $\pm$ {f['alpha_err']:.2f}"
        ax.errorbar(d["phi"][b], d["v"][b], yerr=d["v_err"][b], fmt=common.MARKERS[k],
                    color=f"C{k}", ms=5, capsize=2, label=lab)
        if math.isfinite(f["alpha"]) and b.any():
            x = np.linspace(d["phi"][b].min(), d["phi"][b].max(), 20)
            ax.plot(x, f["c"] * x ** f["alpha"], "-", color=f"C{k}", lw=0.8)
            x0, y0 = float(np.exp(np.mean(np.log(x)))), float(f["c"] * np.exp(
                np.mean(np.log(x))) ** f["alpha"])
            for slope, ls in ((1.3, ":"), (1.5, "--")):
                ax.plot(x, y0 * (x / x0) ** slope, ls, color="0.5", lw=0.8)
    ax.plot([], [], ":", color="0.5", label=r"slope 1.3 (experiments)")
    ax.plot([], [], "--", color="0.5", label=r"slope 3/2 (viscosity $\sim (R/r)^{-3/2}$)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\Phi = R/r$")
    ax.set_ylabel(r"$\bar v_x$ (m/s)")
    ax.legend(fontsize="x-small")
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "plane_size", figsize=(5.8, 4.4))


def measured(data: dict) -> list[str]:
    out = []
    for plane, d in data["planes"].items():
        f = d["fit"]
        nb = sum(r == "B" for r in d["regions"])
        out.append(f"{pl.PLANE_LABELS[plane]} at sin theta = {d['sin_theta']:g}: {nb} of "
                   f"{len(d['regions'])} Phi steady; exponent alpha = {f['alpha']:.3g} +- "
                   f"{f['alpha_err']:.2g} (over Phi = {d['phi'][0]:g}-{d['phi'][-1]:g}).")
    return out
