"""3D study: stopping below the steady range, as a distribution over launches, against the
experimental law of Samson et al., L* = r exp[A (R/r)^3 sin^2 theta]; and which points are
metastable (a steady state that ends).

Parameters: the dense disordered plane (coverage 0.8, `figures._plane.COVERAGE`) at
`PlanePreset.stop_phis`, inclinations `stop_sins` (below and at the lower end of the steady
range), e_n = 0.7, mu = 0.13, `stop_launches` launches per point over the velocity curves'
planes (launch k on seed k % launches, at the lateral offset ``LAUNCH_Y0[k // launches]``),
each `stop_line_balls` spacings long.

How it is measured.  A launch's stopping distance L is the number of spacings it passed
(`line_balls_passed`, the run's resolution: one spacing 2r(1 + epsilon)) times the spacing,
for a launch that came to rest or was trapped (regime A); a launch that reached the end of
the line, or ran away, is censored (it had not stopped within the run).  The run length was
chosen before the runs as the velocity curves' own (300 spacings quick, 2000 full): the
stops below the steady range are then seen whole where at most half the launches are
censored, and a point with more censored launches is above the stopping range and is left
out of the fit (its mean would be a lower bound).  The law is tested on y = ln(L̄/r) against
x = Phi^3 sin^2 theta (L̄ the mean over the stopped launches, its error the standard error
of the mean over the launches, propagated to the log): a weighted least-squares line through
the origin (the law, A fitted) and one with a free intercept (the exponential with another
prefactor), each with its chi-square p-value.

A launch is metastable when it came to rest after more than `META_SPACINGS` spacings: a
ball that has moved that far looks steady to any window a velocity run measures, and then
stops.  A point is metastable when some of its launches are; the velocity curves'
launches are scanned the same way (`metastable_launches`, in figure 3d-velocity).  Claim
checked here: 9 of the 3D part.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import _common as common
from . import _plane as pl

KEY = "3d-stopping"
OUTPUTS = ("plane_stopping",)
TITLE = "3D: stopping distances below the steady range, against Samson et al.'s law"
CAPTION = ("Dense disordered plane (coverage 0.8), launches over several seeds; e_n = 0.7, "
           "mu = 0.13; left: the distribution of L/r per inclination (survival, censored at "
           "the line's end); right: ln(L̄/r) against Phi^3 sin^2 theta with the two fits.")
PAPER = ("Samson et al. (experiments): below the steady range a ball stops after "
         "L* = r exp[A (R/r)^3 sin^2 theta].")
CLAIMS = (9,)

#: A launch that comes to rest after more than this many spacings is metastable (it moved
#: for a third of a quick velocity run's 300 spacings before it stopped).
META_SPACINGS = 100


def _launches(base, n: int, planes: int) -> list:
    """`n` launches on the first `planes` seeds in turn (the velocity curves' planes), each
    seed at the offsets y0 of `LAUNCH_Y0` in order: launch k on seed k % planes at offset
    ``LAUNCH_Y0[k // planes]``."""
    if n > planes * len(pl.LAUNCH_Y0):
        raise ValueError(f"at most {planes * len(pl.LAUNCH_Y0)} distinct launches on "
                         f"{planes} planes; {n} asked")
    return [dataclasses.replace(base, seed=k % planes, y0=pl.LAUNCH_Y0[k // planes])
            for k in range(n)]


def _bases(p, runner) -> dict:
    return {(phi, s): pl.plane_scenario(runner, "disordered", phi=phi, sin_theta=s,
                                        line_balls=p.stop_line_balls)
            for phi in p.stop_phis for s in p.stop_sins}


def plan(quick: bool = False, runner=None):
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        return [(s, False) for b in _bases(p, rr).values()
                for s in _launches(b, p.stop_launches, p.launches)]


def metastable_launches(curve: dict, pitch: float) -> list[dict]:
    """The points of a velocity curve (`figures._plane.plane_curve`) with launches that came
    to rest after more than `META_SPACINGS` spacings: sin_theta, region, how many of how
    many launches, and every launch's distance (m)."""
    out = []
    for s, dists, terms, region in zip(curve["sin_theta"], curve["distances"],
                                       curve["terminations"], curve["region"]):
        n_meta = sum(term == "rest" and d > META_SPACINGS for d, term in zip(dists, terms))
        if n_meta:
            out.append({"sin_theta": float(s), "region": str(region), "metastable": int(n_meta),
                        "launches": len(dists), "distances_m": [float(d) * pitch for d in dists]})
    return out


def weighted_line(x, y, y_err, origin: bool) -> dict[str, float]:
    """Weighted least squares y = A x (`origin`) or y = c + A x: A, c (0 through the origin)
    with standard errors from the weights, chi2, dof and the chi-square p-value (NaN without
    a degree of freedom)."""
    from scipy.stats import chi2 as chi2_dist

    x, y, e = (np.asarray(a, float) for a in (x, y, y_err))
    w = 1.0 / e**2
    A = x[:, None] if origin else np.column_stack((np.ones_like(x), x))
    cov = np.linalg.inv(A.T @ (w[:, None] * A))
    coef = cov @ A.T @ (w * y)
    chi2 = float(np.sum(w * (y - A @ coef) ** 2))
    dof = len(x) - A.shape[1]
    out = {"A": float(coef[-1]), "A_err": float(math.sqrt(cov[-1, -1])),
           "c": 0.0 if origin else float(coef[0]),
           "c_err": 0.0 if origin else float(math.sqrt(cov[0, 0])),
           "chi2": chi2, "dof": dof,
           "p": float(chi2_dist.sf(chi2, dof)) if dof > 0 else math.nan}
    return out


def _point(rows, r: float, pitch: float, n_line: int) -> dict:
    dist = np.array([math.nan if x.get("line_balls_passed") is None
                     else float(x["line_balls_passed"]) for x in rows]) * pitch
    stopped = np.array([x["regime"] == "A" for x in rows])
    rest = np.array([x.get("termination") == "rest" for x in rows])
    meta = stopped & (dist > META_SPACINGS * pitch)
    L = dist[stopped]
    out = {"L": dist, "stopped": stopped, "at_rest": rest, "metastable": meta,
           "censored_share": float(1.0 - stopped.mean()) if len(rows) else math.nan,
           "regimes": [x["regime"] for x in rows], "n": len(rows),
           "L_mean": float(L.mean()) if len(L) else math.nan,
           "L_median": float(np.median(L)) if len(L) else math.nan,
           "L_se": float(L.std(ddof=1) / math.sqrt(len(L))) if len(L) > 1 else math.nan,
           "L_cv": float(L.std(ddof=1) / L.mean()) if len(L) > 1 and L.mean() > 0
           else math.nan}
    return out


def data(quick: bool = False, runner=None) -> dict:
    p = pl.preset3d(quick)
    with common.borrowed(runner) as rr:
        bases = _bases(p, rr)
        groups = {k: _launches(b, p.stop_launches, p.launches) for k, b in bases.items()}
        rows = rr.run([s for g in groups.values() for s in g])
    pts, i = {}, 0
    for (phi, s), g in groups.items():
        b = bases[(phi, s)]
        pts[(phi, s)] = _point(rows[i:i + len(g)], b.r, b.pitch, p.stop_line_balls)
        i += len(g)
    r = next(iter(bases.values())).r
    x, y, ye, used = [], [], [], []
    for (phi, s), d in pts.items():
        ok = (d["censored_share"] <= 0.5 and d["stopped"].sum() >= 2
              and math.isfinite(d["L_se"]) and d["L_se"] > 0)
        d["in_fit"] = bool(ok)
        if ok:
            x.append(phi**3 * s**2)
            y.append(math.log(d["L_mean"] / r))
            ye.append(d["L_se"] / d["L_mean"])
            used.append((phi, s))
    fits = {}
    if len(x) >= 2:
        fits["origin"] = weighted_line(x, y, ye, True)
    if len(x) >= 3:
        fits["free"] = weighted_line(x, y, ye, False)
    meta_points = [k for k, d in pts.items() if d["metastable"].any()]
    return {"figure": "plane_stopping", "quick": quick, "points": pts, "r": r,
            "x": np.array(x), "y": np.array(y), "y_err": np.array(ye), "used": used,
            "fits": fits, "n_fit": len(x), "metastable": meta_points,
            "line_balls": p.stop_line_balls, "launches": p.stop_launches, "planes": p.launches,
            "meta_spacings": META_SPACINGS}


def plot(data: dict, ax=None):
    """Two panels: the survival function of L/r per inclination (a censored launch at the
    line's end), and ln(L̄/r) against Phi^3 sin^2 theta with the two fits."""
    fig, ax = common.new_axes(ax, 1, 2, figsize=(11, 4.2))
    a, b = np.atleast_1d(ax)
    r = data["r"]
    for k, ((phi, s), d) in enumerate(data["points"].items()):
        L = np.sort(np.asarray(d["L"], float)) / r
        surv = 1.0 - np.arange(len(L)) / max(len(L), 1)
        a.step(L, surv, where="post", color=f"C{k % 10}", lw=0.9,
               label=rf"$\Phi$ = {phi:g}, sin$\theta$ = {s:g}"
               + (" (metastable)" if d["metastable"].any() else ""))
    a.set_xscale("log")
    a.set_xlabel("L / r")
    a.set_ylabel("share of launches not yet stopped")
    a.legend(fontsize="x-small")
    x, y, e = data["x"], data["y"], data["y_err"]
    if len(x):
        b.errorbar(x, y, yerr=e, fmt="o", ms=4, capsize=2, color="k", label="mean over launches")
        xs = np.linspace(0.0, float(np.max(x)) * 1.05, 30)
        for name, style, lab in (("origin", "-", "L* = r exp(A x)"),
                                 ("free", "--", "free prefactor")):
            f = data["fits"].get(name)
            if f:
                b.plot(xs, f["c"] + f["A"] * xs, style, lw=0.9,
                       label=f"{lab}: A = {f['A']:.3g}, p = {f['p']:.2g}")
    b.set_xlabel(r"$\Phi^3 \sin^2\theta$")
    b.set_ylabel(r"ln($\bar L$ / r)")
    b.legend(fontsize="x-small")
    return common.finish(fig, np.array([a, b]))


make = common.maker(data, plot, common.make_panels, "plane_stopping", 1, 2, figsize=(11, 4.2))


def measured(data: dict) -> list[str]:
    out = []
    r = data["r"]
    for (phi, s), d in data["points"].items():
        txt = (f"Phi = {phi:g}, sin theta = {s:g}: {int(d['stopped'].sum())} of {d['n']} "
               f"launches stopped")
        if math.isfinite(d["L_mean"]):
            txt += (f", L/r mean {d['L_mean'] / r:.3g} +- {d['L_se'] / r:.2g}, median "
                    f"{d['L_median'] / r:.3g}, spread (std / mean) {d['L_cv']:.2g}")
        if d["metastable"].any():
            txt += f"; {int(d['metastable'].sum())} metastable (stopped after > "
            txt += f"{data['meta_spacings']} spacings)"
        out.append(txt + ("" if d["in_fit"] else " (not in the fit)") + ".")
    for name, lab in (("origin", "L* = r exp(A x)"), ("free", "ln(L/r) = c + A x")):
        f = data["fits"].get(name)
        if f:
            out.append(f"{lab}: A = {f['A']:.3g} +- {f['A_err']:.2g}"
                       + (f", c = {f['c']:.3g} +- {f['c_err']:.2g}" if name == "free" else "")
                       + f", chi2 = {f['chi2']:.3g} on {f['dof']} dof, p = {f['p']:.2g}.")
    out.append(f"Run length {data['line_balls']} spacings (the velocity curves'), "
               f"{data['launches']} launches per point over {data['planes']} planes (seeds); "
               "metastable points: "
               + (", ".join(f"Phi {a:g} sin {b:g}" for a, b in data["metastable"]) or "none")
               + ".")
    return out
