"""3D study: v̄_x against the material properties, e_n (0.4-0.8) and mu (0.1-1.0).

Parameters: the study's material points (`bumpyline.figures._plane.PlanePreset`:
the triangular lattice at Phi = 2.25, sin theta = 0.07 (and Phi = 3, 0.05 in the full form),
the dense disordered plane (coverage 0.8) at Phi = 3, sin theta = 0.06), e_n varied at mu =
0.13 and mu varied at e_n = 0.7, several launches per point over long runs, each on its own
plane (seed, or lattice orientation), so that the errors hold the spread between planes.

What the 1997 follow-up (Dippel, Batrouni & Wolf, PRE 56, 3645) reports: the steady velocity
is independent of the material properties and set by the geometry alone.  A point whose
launches no longer reach a steady state (trapped, or runaway) is drawn open at the bottom:
a material that changes the regime is a dependence on the material too.  Claim checked here:
2 of the 3D part, judged on the dense plane.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import _common as common
from . import _plane as pl

KEY = "3d-material"
OUTPUTS = ("plane_material",)
TITLE = "3D: v̄_x against e_n and mu"
CAPTION = ("Triangular lattice and dense disordered plane at points of steady motion; e_n at "
           "mu = 0.13, mu at e_n = 0.7; errors with the spread between planes.")
PAPER = "1997: the steady velocity is independent of the material properties (e_n, mu)."
CLAIMS = (2,)


def bases(p, runner):
    """{(plane, phi, sin_theta): {"e_n": [Scenario], "mu": [Scenario]}} of the study."""
    out = {}
    for plane, phi, sin in p.material_points:
        b = pl.plane_scenario(runner, plane, phi=phi, sin_theta=sin,
                              line_balls=p.long_line_balls)
        out[(plane, phi, sin)] = {
            "e_n": [dataclasses.replace(b, e_n=e) for e in p.e_n_values],
            "mu": [dataclasses.replace(b, mu=m) for m in p.mu_values]}
    return out


def plan(quick: bool = False, runner=None):
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        return [(s, False) for d in bases(p, rr).values() for group in d.values()
                for b in group for s in pl.launches_of(b, p.launches)]


def points(p, runner) -> dict:
    """The combined points (`combine_launches`) of `bases`, by material point and property."""
    out = {}
    for key, d in bases(p, runner).items():
        out[key] = {prop: pl.run_points(runner, group, p.launches) for prop, group in d.items()}
    return out


def data(quick: bool = False, runner=None) -> dict:
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        pts = points(p, rr)
    res = {}
    for key, d in pts.items():
        entry = {}
        for prop, values in (("e_n", p.e_n_values), ("mu", p.mu_values)):
            v = np.array([pt["v"] for pt in d[prop]])
            e = np.array([pt["v_err"] for pt in d[prop]])
            regions = [pt["region"] for pt in d[prop]]
            ch = pl.rel_change(v, e)
            entry[prop] = {"values": list(values), "v": v, "v_err": e, "regions": regions,
                           "all_B": all(r == "B" for r in regions), "change": ch["change"],
                           "significant": ch["significant"],
                           "trapped_share": [pt["trapped_share"] for pt in d[prop]],
                           "v_launches": [pt["v_launches"] for pt in d[prop]]}
        res[key] = entry
    return {"figure": "plane_material", "quick": quick, "points": res,
            "launches": p.launches, "line_balls": p.long_line_balls}


def _label(key):
    plane, phi, sin = key
    return rf"{pl.PLANE_LABELS[plane]}, $\Phi$ = {phi:g}, sin$\theta$ = {sin:g}"


def plot(data: dict, ax=None):
    """Two panels: v̄_x against e_n and against mu, one series per material point."""
    fig, ax = common.new_axes(ax, 1, 2, figsize=(11, 4.0), sharey=True)
    axes = np.atleast_1d(ax)
    for k, (key, entry) in enumerate(data["points"].items()):
        for a, prop in zip(axes, ("e_n", "mu")):
            d = entry[prop]
            x, v = np.array(d["values"]), d["v"]
            b = np.array([r == "B" for r in d["regions"]])
            a.errorbar(x[b], v[b], yerr=d["v_err"][b], fmt=common.MARKERS[k % 8] + "-",
                       color=f"C{k}", ms=4, capsize=2, lw=0.8, label=_label(key))
            for xi, vl in zip(x, d.get("v_launches", [])):  # each launch, on its own plane
                vl = np.asarray(vl, float)
                a.plot(np.full(len(vl), xi), vl, ".", color=f"C{k}", ms=3, alpha=0.6)
            if (~b).any():
                a.plot(x[~b], np.full((~b).sum(), 0.005), common.MARKERS[k % 8], color=f"C{k}",
                       mfc="none", ms=6)
    axes[0].set_xlabel(r"$e_n$")
    axes[1].set_xlabel(r"$\mu$")
    axes[1].set_xscale("log")
    axes[0].set_ylabel(r"$\bar v_x$ (m/s)")
    axes[0].set_ylim(bottom=0)
    axes[0].legend(fontsize="x-small", loc="lower left")
    axes[0].set_title("open markers at the bottom: no steady state; dots: each launch (plane)",
                      fontsize="small")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "plane_material",
                    1, 2, figsize=(11, 4.0), sharey=True)


def measured(data: dict) -> list[str]:
    out = []
    for key, entry in data["points"].items():
        parts = []
        for prop in ("e_n", "mu"):
            d = entry[prop]
            nb = sum(r == "B" for r in d["regions"])
            ch = d["change"]
            parts.append(f"over {prop} {d['values'][0]:g}-{d['values'][-1]:g}: {nb} of "
                         f"{len(d['regions'])} points steady"
                         + (f", v̄_x changes by {100 * ch:.1f} %" if math.isfinite(ch) else "")
                         + (" (significant)" if d["significant"] else ""))
        plane, phi, sin = key
        out.append(f"{pl.PLANE_LABELS[plane]}, Phi = {phi:g}, sin theta = {sin:g}: "
                   + "; ".join(parts) + ".")
    return out
