"""3D study: the diffusion coefficients D_x (along the slope) and D_y (across it) against e_n
and against the roughness Phi = R/r.

Parameters: the material points of the 3D study (`plane_material`), e_n = 0.4-0.8 at
mu = 0.13; the roughness Phi varied at each plane's first material point's sin theta
(`PlanePreset.rough_phis`), e_n = 0.7.  D is measured from the mean-square displacement about
the mean drift of each run's steady part (`bumpyline.analysis.plane_statistics`: lag a
quarter of a tenth of the run, batch-means errors), averaged over the launches, each on its
own plane (seed of the dense plane, orientation of the lattice): an error is the larger of
the spread between planes and the runs' own.

What the 1997 follow-up (Dippel, Batrouni & Wolf, PRE 56, 3645) reports: D_x depends on e_n
but hardly on the roughness, and D_y the reverse.  The change of each over each parameter's
range, (max - min) / mean, is set side by side: D_x "follows e_n" when its change over e_n is
significant (3 combined errors) and at least twice its change over Phi; D_y "follows the
roughness" when the mirror holds.  Claims checked here: 4 and 5 of the 3D part, judged on the
dense plane.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from . import _plane as pl
from . import plane_material

KEY = "3d-diffusion"
OUTPUTS = ("plane_diffusion",)
TITLE = "3D: D_x and D_y against e_n and against the roughness Phi"
CAPTION = ("The material points of the 3D study; e_n at mu = 0.13; Phi at e_n = 0.7 and the "
           "point's sin theta.")
PAPER = "1997: D_x depends on e_n but hardly on the roughness; D_y the reverse."
CLAIMS = (4, 5)


def rough_bases(p, runner) -> dict:
    """{(plane, sin_theta): [Scenario per Phi]}: the roughness series of each plane."""
    out = {}
    seen = set()
    for plane, _, sin in p.material_points:
        if plane in seen:
            continue
        seen.add(plane)
        out[(plane, sin)] = [pl.plane_scenario(runner, plane, phi=phi, sin_theta=sin,
                                               line_balls=p.long_line_balls)
                             for phi in p.rough_phis[plane]]
    return out


def plan(quick: bool = False, runner=None):
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        out = plane_material.plan(quick, rr)
        out += [(s, False) for group in rough_bases(p, rr).values() for b in group
                for s in pl.launches_of(b, p.launches)]
        return out


def _series(pts, values):
    d = {"values": list(values), "regions": [pt["region"] for pt in pts]}
    for c in ("D_x", "D_y", "v"):
        d[c] = np.array([pt[c] for pt in pts])
        d[c + "_err"] = np.array([pt[c + "_err"] for pt in pts])
        ch = pl.rel_change(d[c], d[c + "_err"])
        d[c + "_change"], d[c + "_significant"] = ch["change"], ch["significant"]
        d[c + "_factor"] = ch["factor"]
    d["D_x_half"] = np.array([pt["D_x_half"] for pt in pts])
    d["D_y_half"] = np.array([pt["D_y_half"] for pt in pts])
    return d


def data(quick: bool = False, runner=None) -> dict:
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        mat = plane_material.points(p, rr)
        rough = {key: pl.run_points(rr, group, p.launches)
                 for key, group in rough_bases(p, rr).items()}
    e_n = {key: _series(d["e_n"], p.e_n_values) for key, d in mat.items()}
    phi = {key: _series(pts, p.rough_phis[key[0]]) for key, pts in rough.items()}
    # per plane: the e_n series at the point where the roughness was varied
    planes = {}
    for (plane, sin), r in phi.items():
        key = next(k for k in e_n if k[0] == plane and k[2] == sin)
        planes[plane] = {"e_n": e_n[key], "phi": r, "phi_point": key[1], "sin_theta": sin}
    return {"figure": "plane_diffusion", "quick": quick, "e_n": e_n, "phi": phi,
            "planes": planes, "line_balls": p.long_line_balls, "launches": p.launches}


def plot(data: dict, ax=None):
    """Four panels: D_x and D_y against e_n (top) and against Phi (bottom), log scale."""
    fig, ax = common.new_axes(ax, 2, 2, figsize=(10, 7.0))
    axes = np.asarray(ax).reshape(2, 2)
    for k, (plane, d) in enumerate(data["planes"].items()):
        for row, (prop, label) in enumerate((("e_n", r"$e_n$"), ("phi", r"$\Phi$"))):
            s = d[prop]
            x = np.array(s["values"])
            for col, c in enumerate(("D_x", "D_y")):
                a = axes[row, col]
                ok = np.isfinite(s[c]) & (s[c] > 0)
                a.errorbar(x[ok], s[c][ok], yerr=s[c + "_err"][ok],
                           fmt=common.MARKERS[k] + "-", color=f"C{k}", ms=4, capsize=2, lw=0.8,
                           label=f"{pl.PLANE_LABELS[plane]}, sin$\\theta$ = {d['sin_theta']:g}"
                           + (rf", $\Phi$ = {d['phi_point']:g}" if prop == "e_n" else ""))
                a.plot(x[ok], s[c + "_half"][ok], common.MARKERS[k], color=f"C{k}", mfc="none",
                       ms=4, alpha=0.6)
                a.set_yscale("log")
                a.set_xlabel(label)
                a.set_ylabel(rf"${c[0]}_{c[2]}$ (m$^2$/s)")
    axes[0, 0].legend(fontsize="x-small")
    axes[0, 1].set_title("open: at half the lag (convergence)", fontsize="small")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "plane_diffusion", 2, 2, figsize=(10, 7.0))


def measured(data: dict) -> list[str]:
    out = []
    for plane, d in data["planes"].items():
        parts = []
        for c in ("D_x", "D_y"):
            ce, cp = d["e_n"][c + "_factor"], d["phi"][c + "_factor"]
            parts.append(f"{c} changes by a factor {ce:.3g} over e_n"
                         + (" (significant)" if d["e_n"][c + "_significant"] else "")
                         + f" and {cp:.3g} over Phi"
                         + (" (significant)" if d["phi"][c + "_significant"] else ""))
        dx, dy = d["e_n"]["D_x"], d["e_n"]["D_y"]
        ratio = np.nanmedian(dy / dx) if np.isfinite(dx).any() and np.isfinite(dy).any() \
            else math.nan
        out.append(f"{pl.PLANE_LABELS[plane]} (sin theta = {d['sin_theta']:g}): "
                   + "; ".join(parts) + f"; median D_y / D_x over e_n {ratio:.3g}.")
    return out
