"""3D study: v̄_x against sin theta on the triangular lattice and the dense disordered plane,
beside the 2D line, and which law fits: v̄ proportional to sin theta, linear with an offset, or
the 2D square root (eq. (1)).

Parameters: Phi = 1.5-4 on the triangular lattice (epsilon = 0) and 2.25-4 on the dense
disordered plane (coverage 0.8, `figures._plane.COVERAGE`), e_n = 0.7, mu = 0.13, the paper's
k_n, gamma_s, r, rho; several launches per point, launch k on its own plane (seed k of the
disordered plane, orientation alpha_k of the lattice, `figures._plane.ALPHAS_DEG`, away from
the grooves) and its own lateral offset y0, so that the spread between launches is the spread
between planes; the 2D line at the same Phi (epsilon = 0) for comparison.

What the literature reports: the 1997 follow-up (Dippel, Batrouni & Wolf, PRE 56, 3645) finds
a steady state over a range of inclinations, with an effective viscous friction; the
experiments on rough planes (Riguidel et al. 1994; Samson et al.) find v̄ proportional to
sin theta, against the 2D line's v̄ = v0 + f sqrt(sin theta - sin theta_AB).  Three laws are
fitted to the same points of each curve, the inclinations where every launch is in regime B,
by least squares (`figures._plane.compare_laws`): the line through the origin (1 parameter), the line with an offset (2) and the
square root (3, bounded fits reported as bounded), each with 95 % intervals on its parameters,
and compared by AICc (AIC and BIC beside); the same test on the 2D curves (where the square
root should win, or the test could not tell the laws apart).  Claims checked here: 1 and 3
of the 3D part.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from . import _plane as pl

KEY = "3d-velocity"
OUTPUTS = ("plane_velocity",)
TITLE = "3D: v̄_x against sin theta, beside the 2D line"
CAPTION = ("Triangular lattice (several orientations away from the grooves) and dense "
           "disordered plane (coverage 0.8, several seeds); e_n = 0.7, mu = 0.13; dots: each "
           "launch (plane); thin line: the line through the origin; dashed: the 2D line.")
PAPER = ("1997: a steady state over a range of inclinations, effective viscous friction; "
         "experiments: v̄ proportional to sin theta (2D: a square root law).")
CLAIMS = (1, 3)


def _phis(p):
    return {"triangular": p.phis_triangular, "disordered": p.phis_disordered}


def _line_base(runner, p, phi):
    return runner.scenario(phi=phi, line_balls=p.line_balls, epsilon=0.0)


def _line_launches(p):
    return (0.3,) if p.name == "quick" else (0.1, 0.3)


def plan(quick: bool = False, runner=None):
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        out = []
        for plane, phis in _phis(p).items():
            for phi in phis:
                out += pl.plan_curve(rr, plane, phi, pl.grid(p, plane), p)
        for phi in sorted(set(p.phis_triangular) | set(p.phis_disordered)):
            base = _line_base(rr, p, phi)
            out += [(s, False) for s in common.curve_scenarios(base, pl.grid(p),
                                                                _line_launches(p))]
        return out


def _fits(s, v, region, regimes=None):
    """The three laws on the inclinations inside the steady range on every plane: region B
    with every launch in B (`regimes`, where given).  A point where one launch stops or runs
    away while another stays in B is at an edge of the range, and there the B launch may be
    on the fast bouncing branch (0.69-0.74 m/s against 0.27 on the dense plane at Phi = 4 in
    the first quick run), which would decide the fit alone."""
    b = (region == "B") & np.isfinite(v)
    if regimes is not None:
        b &= np.array([all(g == "B" for g in gs) for gs in regimes], dtype=bool)
    out = pl.compare_laws(s[b], v[b])
    out["n_B"] = int(b.sum())
    out["sin_fitted"] = [float(x) for x in s[b]]
    return out


def data(quick: bool = False, runner=None) -> dict:
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        pitch = {plane: pl.plane_scenario(rr, plane, phi=phis[0], sin_theta=0.05,
                                          line_balls=p.line_balls).pitch
                 for plane, phis in _phis(p).items()}
        curves = {plane: {phi: pl.plane_curve(rr, plane, phi, pl.grid(p, plane), p)
                          for phi in phis}
                  for plane, phis in _phis(p).items()}
        line = {}
        for phi in sorted(set(p.phis_triangular) | set(p.phis_disordered)):
            c = common.velocity_curve(rr, _line_base(rr, p, phi), pl.grid(p), _line_launches(p))
            line[phi] = c
    fits = {plane: {phi: _fits(c["sin_theta"], c["v"], c["region"], c["regimes"])
                    for phi, c in cs.items()}
            for plane, cs in curves.items()}
    fits["line"] = {phi: _fits(c["sin_theta"], c["v"], c["region"]) for phi, c in line.items()}
    ranges = {plane: {phi: {"sin_AB": c["sin_AB_grid"], "sin_BC": c["sin_BC_grid"],
                            "n_B": int((c["region"] == "B").sum()),
                            "significant": int(np.sum((c["region"] == "B")
                                                      & (c["v"] > 3 * c["v_err"])))}
                      for phi, c in cs.items()} for plane, cs in curves.items()}
    from .plane_stopping import META_SPACINGS, metastable_launches

    meta = {plane: {phi: metastable_launches(c, pitch[plane]) for phi, c in cs.items()}
            for plane, cs in curves.items()}
    return {"figure": "plane_velocity", "quick": quick, "preset": p.name, "curves": curves,
            "metastable": meta, "meta_spacings": META_SPACINGS,
            "line": line, "fits": fits, "ranges": ranges, "launches": p.launches,
            "line_balls": p.line_balls}


def plot(data: dict, ax=None):
    """Two panels (triangular, disordered): v̄_x with errors against sin theta per Phi, the
    linear fit (thin line), the 2D line's v̄ (dashed) and runaways (x at v_x of the run)."""
    fig, ax = common.new_axes(ax, 1, 2, figsize=(11, 4.2), sharey=True)
    axes = np.atleast_1d(ax)
    for a, (plane, cs) in zip(axes, data["curves"].items()):
        for k, (phi, c) in enumerate(cs.items()):
            color = f"C{k}"
            s, b = c["sin_theta"], c["region"] == "B"
            a.errorbar(s[b], c["v"][b], yerr=c["v_err"][b], fmt=common.MARKERS[k % 8],
                       color=color, ms=4, capsize=2, lw=0.8, label=rf"$\Phi$ = {phi:g}")
            for i in np.nonzero(b)[0]:  # each launch, each on its own plane
                vl = np.asarray(c["v_launches"][i], float)
                a.plot(np.full(len(vl), s[i]), vl, ".", color=color, ms=2, alpha=0.5)
            run = c["region"] == "C"
            a.plot(s[run], np.clip(c["v_all"][run], None, 0.6), "x", color=color, ms=4,
                   alpha=0.6)
            ff = data["fits"][plane][phi]
            f = ff["origin"]
            if math.isfinite(f["b"]) and ff["sin_fitted"]:
                xs = np.linspace(min(ff["sin_fitted"]), max(ff["sin_fitted"]), 20)
                a.plot(xs, f["b"] * xs, "-", color=color, lw=0.7, alpha=0.7)
            lc = data["line"].get(phi)
            if lc is not None:
                lb = common.in_B(lc)
                a.plot(lc["sin_theta"][lb], lc["v"][lb], "--", color=color, lw=0.9, alpha=0.8)
        a.set_title(pl.PLANE_LABELS[plane], fontsize="medium")
        a.set_xlabel(r"sin $\theta$")
        a.set_ylim(0, 0.62)
        a.legend(fontsize="x-small", ncol=2, loc="upper left")
    axes[0].set_ylabel(r"$\bar v_x$ (m/s)")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "plane_velocity",
                    1, 2, figsize=(11, 4.2), sharey=True)


def _fit_text(f) -> str:
    o, li, sq = f["origin"], f["linear"], f["sqrt"]
    d = f["delta"]
    txt = (f"dAICc origin {d['origin']:.1f} / linear {d['linear']:.1f} / square root "
           f"{d['sqrt']:.1f}: {f['decision']}; b = {o['b']:.3g} m/s [{o['b_ci'][0]:.3g}, "
           f"{o['b_ci'][1]:.3g}]; a = {li['a']:.3g} [{li['a_ci'][0]:.3g}, {li['a_ci'][1]:.3g}]")
    if sq["bounded"]:
        txt += f"; the square root bounded at {', '.join(sq['bounded'])}"
    return txt


def measured(data: dict) -> list[str]:
    out = []
    for plane, rs in data["ranges"].items():
        parts = []
        for phi, r in rs.items():
            f = data["fits"][plane][phi]
            if r["n_B"] == 0:
                parts.append(f"Phi = {phi:g}: no steady state on the grid")
                continue
            txt = (f"Phi = {phi:g}: B from sin theta = {r['sin_AB']:.3g} ({r['n_B']} points, "
                   f"BC at {r['sin_BC']:.3g})")
            if f["decision"]:
                txt += ", " + _fit_text(f)
            parts.append(txt)
        out.append(f"{pl.PLANE_LABELS[plane]}: " + "; ".join(parts) + ".")
    for plane, by_phi in data["metastable"].items():
        for phi, ms in by_phi.items():
            for m in ms:
                out.append(f"Metastable: {pl.PLANE_LABELS[plane]}, Phi = {phi:g}, sin theta = "
                           f"{m['sin_theta']:g} (region {m['region']}): {m['metastable']} of "
                           f"{m['launches']} launches came to rest after more than "
                           f"{data['meta_spacings']} of {data['line_balls']} spacings.")
    lf = data["fits"]["line"]
    n_sq = sum(f["decision"] == "square root" for f in lf.values())
    n = sum(f["decision"] is not None for f in lf.values())
    out.append(f"2D line (same test): the square root alone supported on {n_sq} of {n} "
               "curves.")
    return out
