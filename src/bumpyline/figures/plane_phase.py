"""3D study: the phase diagram theta_AB(Phi), theta_BC(Phi) of the plane, and how it moves
with e_n.

Parameters: the triangular lattice (alpha = `figures._plane.ALPHAS_DEG`[0]) and the dense
disordered plane (coverage 0.8, searched on `PlanePreset.phase_planes` seeds), e_n = 0.5,
0.7, 0.9 (quick: 0.5, 0.8), mu = 0.13; the boundaries are searched by `bumpyline.phase` with
the 2D criteria (the runner's `phase`: launch velocities vx0 of the preset, a coarse scan
refined by bisection), on the plane's own runs.

What the 1997 follow-up (Dippel, Batrouni & Wolf, PRE 56, 3645) reports: the range of
inclinations with steady motion depends on e_n.  The width sin theta_BC - sin theta_AB at the
smallest and the largest e_n is compared at each Phi, as the mean over the planes searched:
it depends on e_n where the two differ by more than twice their combined uncertainty (each
the brackets' half-widths and the standard error between planes, in quadrature).  Claim
checked here: 6 of the 3D part.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from . import _plane as pl

KEY = "3d-phase"
OUTPUTS = ("plane_phase",)
TITLE = "3D: phase diagram of the plane, and its dependence on e_n"
CAPTION = ("Triangular lattice and dense disordered plane (mean over its seeds, errors with "
           "the spread between them); mu = 0.13; boundaries by bisection.")
PAPER = "1997: the range of steady motion depends on e_n."
CLAIMS = (6,)


def searches(quick: bool = False, runner=None):
    """The (base, phis) requests of the searches (run by `data`, with the 3D preset's
    settings; not named phase_requests, which `reproduce` would run with the 2D preset's):
    one per plane realisation (the disordered plane's first `phase_planes` seeds, the
    lattice's first orientation) and e_n."""
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        out = []
        for plane, phis in p.phase_phis.items():
            n = p.phase_planes if plane == "disordered" else 1
            for k in range(n):
                for e in p.phase_e_n:
                    base = pl.plane_scenario(rr, plane, phi=phis[0], sin_theta=0.05, e_n=e,
                                             line_balls=p.phase_line_balls)
                    out.append((pl.realisation(base, k), phis))
        return out


def plan(quick: bool = False, runner=None):
    return []  # the searches are adaptive: `searches`


def _mean_over_planes(vals: np.ndarray, errs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over the planes (axis 0) and its uncertainty: the brackets' half-widths and the
    standard error between planes, in quadrature."""
    n = vals.shape[0]
    mean = np.mean(vals, axis=0)
    bracket = np.sqrt(np.mean(errs**2, axis=0) / n)
    spread = np.std(vals, axis=0, ddof=1) / math.sqrt(n) if n > 1 else np.zeros_like(mean)
    return mean, np.hypot(bracket, spread)


def data(quick: bool = False, runner=None) -> dict:
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        reqs = searches(quick, rr)
        found = rr.phase(reqs, p)
    per = {}
    for (base, _phis), bounds in zip(reqs, found):
        per.setdefault(base.plane_kind, {}).setdefault(base.e_n, []).append({
            "seed": base.seed, "alpha_deg": base.alpha_deg,
            "phi": [b.phi for b in bounds],
            "sin_AB": np.array([b.sin_theta_AB for b in bounds]),
            "sin_AB_err": np.array([b.sin_theta_AB_err for b in bounds]),
            "sin_BC": np.array([b.sin_theta_BC for b in bounds]),
            "sin_BC_err": np.array([b.sin_theta_BC_err for b in bounds]),
            "notes": [list(b.notes) for b in bounds]})
    res, widths = {}, {}
    for plane, by_e in per.items():
        res[plane] = {}
        for e, planes in by_e.items():
            d = {"phi": planes[0]["phi"], "planes": len(planes),
                 "notes": [sum((q["notes"][i] for q in planes), [])
                           for i in range(len(planes[0]["phi"]))]}
            for c in ("sin_AB", "sin_BC"):
                d[c], d[c + "_err"] = _mean_over_planes(
                    np.array([q[c] for q in planes]), np.array([q[c + "_err"] for q in planes]))
            w = np.array([q["sin_BC"] - q["sin_AB"] for q in planes])
            we = np.array([np.hypot(q["sin_AB_err"], q["sin_BC_err"]) for q in planes])
            d["width"], d["width_err"] = _mean_over_planes(w, we)
            d["widths_each"] = w
            res[plane][e] = d
        es = sorted(by_e)
        lo, hi = res[plane][es[0]], res[plane][es[-1]]
        err = np.hypot(lo["width_err"], hi["width_err"])
        widths[plane] = {"phi": lo["phi"], "e_n": (es[0], es[-1]), "width_lo": lo["width"],
                         "width_hi": hi["width"], "err": err, "planes": lo["planes"],
                         "differs": [bool(np.isfinite(a) and np.isfinite(b) and abs(a - b) > 2 * u)
                                     for a, b, u in zip(lo["width"], hi["width"], err)]}
    return {"figure": "plane_phase", "quick": quick, "boundaries": res, "widths": widths,
            "launches": list(p.phase_launches), "line_balls": p.phase_line_balls,
            "resolution": p.phase_resolution, "phase_planes": p.phase_planes}


def plot(data: dict, ax=None):
    """One panel per plane: sin theta_AB (filled) and sin theta_BC (open) against Phi, one
    colour per e_n, with the bracket half-widths."""
    plt = common.pyplot()
    fig = None
    planes = list(data["boundaries"])
    if ax is None:
        fig, ax = plt.subplots(1, len(planes), figsize=(5.2 * len(planes), 4.0), squeeze=False)
    axes = np.atleast_1d(ax).ravel()
    for a, plane in zip(axes, planes):
        for k, (e, d) in enumerate(sorted(data["boundaries"][plane].items())):
            x = np.array(d["phi"])
            a.errorbar(x, d["sin_AB"], yerr=d["sin_AB_err"], fmt="o-", color=f"C{k}", ms=4,
                       capsize=2, lw=0.8, label=rf"$\theta_{{AB}}$, $e_n$ = {e:g}")
            a.errorbar(x, d["sin_BC"], yerr=d["sin_BC_err"], fmt="s--", color=f"C{k}", ms=4,
                       mfc="none", capsize=2, lw=0.8, label=rf"$\theta_{{BC}}$, $e_n$ = {e:g}")
        a.set_title(pl.PLANE_LABELS[plane], fontsize="medium")
        a.set_xlabel(r"$\Phi = R/r$")
        a.set_ylabel(r"sin $\theta$")
        a.legend(fontsize="x-small")
    return common.finish(fig, axes)


def _draw(plot, data, outdir, stem: str):
    """One panel per plane."""
    n = len(data["boundaries"])
    return common.make_panels(plot, data, outdir, stem, 1, n, figsize=(5.2 * n, 4.0),
                              squeeze=False)


make = common.maker(data, plot, _draw, "plane_phase")


def measured(data: dict) -> list[str]:
    out = []
    for plane, w in data["widths"].items():
        parts = []
        for phi, a, b, e, dif in zip(w["phi"], w["width_lo"], w["width_hi"], w["err"],
                                     w["differs"]):
            parts.append(f"Phi = {phi:g}: width {a:.3g} at e_n = {w['e_n'][0]:g}, {b:.3g} at "
                         f"{w['e_n'][1]:g} (+- {e:.2g})" + (" differs" if dif else ""))
        out.append(f"{pl.PLANE_LABELS[plane]} ({w['planes']} plane(s)): " + "; ".join(parts)
                   + ".")
    for plane, by_e in data["boundaries"].items():
        for e, d in sorted(by_e.items()):
            for phi, notes in zip(d["phi"], d["notes"]):
                for n in notes:
                    out.append(f"{pl.PLANE_LABELS[plane]}, e_n = {e:g}, Phi = {phi:g}: {n}.")
    return out
