"""Shared machinery of the 3D study (the ``plane_*`` figure modules): its presets, plane
scenarios for a `Runner`, the launches of one parameter point combined with honest errors,
the two velocity laws fitted side by side, and a power law.

The 3D study (docs/plane.md, "The 3D study") asks the questions of Dippel, Batrouni & Wolf,
PRE 56, 3645 (1997) and of the experiments on rough inclined planes; `bumpyline.report`'s 3D
part turns the figures' data into verdicts.  A figure module never simulates by itself: it
asks the runner (`bumpyline.figures._common.Runner`) for summaries, as the 2D figures do.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scenario import Scenario
from . import _common as common

__all__ = ["PlanePreset", "QUICK3D", "FULL3D", "preset3d", "plane_scenario", "combine_launches",
           "plane_curve", "fit_origin", "fit_linear", "fit_sqrt", "compare_laws", "fit_power",
           "rel_change", "PLANE_LABELS", "plane_base_kw", "COVERAGE", "PACKING", "LAUNCH_Y0",
           "ALPHAS_DEG", "realisation"]

#: The disordered plane of the study: the dense random monolayer (`packing="dense"`, the
#: soft-disc quench of docs/plane.md, "The dense plane") at this coverage, minimum gap 0; the
#: 1997 follow-up's plane is a glued monolayer of spheres, which random sequential addition
#: (jamming at 0.547) cannot make.
COVERAGE = 0.8
PACKING = "dense"
#: The lateral offsets y0 of the launches (m), in order: a launch differs from the others by
#: where it starts across the slope (the first is the default launch).
LAUNCH_Y0 = (5e-4, -1.3e-3, 2.1e-3, -2.9e-3, 3.7e-3, -4.3e-3)
#: The lattices' orientations (degrees), launch k on ``ALPHAS_DEG[k]``: away from the grooves
#: (alpha = 0: the triangular lattice's rows run down the slope; 30: its mirror line), 12 the
#: LAMMPS cross-check's.
ALPHAS_DEG = (12.0, 20.0, 8.0, 16.0, 24.0, 4.0)
PLANE_LABELS = {"triangular": "triangular lattice",
                "disordered": f"dense disordered (c = {COVERAGE:g})", "square": "square lattice"}


@dataclass(frozen=True)
class PlanePreset:
    """Resolution of the 3D study: line lengths (in spacings), grids, launches, searches."""

    name: str
    line_balls: int           # runs of the velocity curves
    long_line_balls: int      # runs of the material, diffusion and size studies
    sin_lo: float
    sin_hi: float
    sin_step: float           # the lattices' and the 2D line's grid step
    sin_step_dense: float     # the dense plane's grid step
    launches: int             # launches (lateral offsets y0) per point
    phis_triangular: tuple
    phis_disordered: tuple
    e_n_values: tuple
    mu_values: tuple
    material_points: tuple    # (plane, phi, sin_theta) of the material and diffusion studies
    rough_phis: dict          # plane -> Phi values at the material point's sin_theta
    size_phis: dict           # plane -> Phi values of v̄_x(Phi) at fixed sin_theta
    size_sin: dict            # plane -> that sin_theta
    phase_phis: dict          # plane -> Phi of the phase searches
    phase_e_n: tuple
    phase_line_balls: int
    phase_launches: tuple     # launch velocities vx0 of the searches, m/s
    phase_resolution: float
    phase_step: float
    paths_line_balls: int
    phase_planes: int         # planes (seeds) of the disordered plane's phase searches
    stop_phis: tuple          # Phi of the stopping study (dense plane)
    stop_sins: tuple          # its inclinations, below and at the steady range's lower end
    stop_launches: int        # launches per point (seed k % launches, offset y0 k // launches)
    stop_line_balls: int      # the stopping runs' length (a launch that passes it is censored)


QUICK3D = PlanePreset(
    name="quick", line_balls=300, long_line_balls=800, sin_lo=0.02, sin_hi=0.10,
    sin_step=0.01, sin_step_dense=0.005, launches=2, phis_triangular=(2.25, 3.0),
    phis_disordered=(3.0, 4.0), e_n_values=(0.4, 0.6, 0.8), mu_values=(0.1, 0.5, 1.0),
    material_points=(("triangular", 2.25, 0.07), ("disordered", 3.0, 0.06)),
    rough_phis={"triangular": (2.25, 3.0, 4.0), "disordered": (3.0, 3.5, 4.0)},
    size_phis={"triangular": (2.25, 3.0, 4.0), "disordered": (3.0, 3.5, 4.0)},
    size_sin={"triangular": 0.05, "disordered": 0.06},
    phase_phis={"triangular": (3.0,), "disordered": (3.0,)}, phase_e_n=(0.5, 0.8),
    phase_line_balls=150, phase_launches=(0.1, 0.3), phase_resolution=0.01, phase_step=0.02,
    paths_line_balls=300, phase_planes=2, stop_phis=(3.0,),
    stop_sins=(0.01, 0.02, 0.03, 0.04), stop_launches=6, stop_line_balls=300,
)
FULL3D = PlanePreset(
    name="full", line_balls=2000, long_line_balls=4000, sin_lo=0.005, sin_hi=0.14,
    sin_step=0.005, sin_step_dense=0.005, launches=4, phis_triangular=(1.5, 2.0, 2.25, 3.0, 4.0),
    phis_disordered=(2.25, 2.5, 3.0, 3.5, 4.0), e_n_values=(0.4, 0.5, 0.6, 0.7, 0.8),
    mu_values=(0.1, 0.2, 0.3, 0.5, 1.0),
    material_points=(("triangular", 2.25, 0.07), ("triangular", 3.0, 0.05),
                     ("disordered", 3.0, 0.06)),
    rough_phis={"triangular": (2.0, 2.25, 2.5, 3.0, 3.5, 4.0),
                "disordered": (3.0, 3.25, 3.5, 3.75, 4.0)},
    size_phis={"triangular": (2.0, 2.25, 2.5, 3.0, 3.5, 4.0),
               "disordered": (3.0, 3.25, 3.5, 3.75, 4.0)},
    size_sin={"triangular": 0.05, "disordered": 0.06},
    phase_phis={"triangular": (2.0, 2.25, 3.0, 4.0), "disordered": (2.5, 3.0, 4.0)},
    phase_e_n=(0.5, 0.7, 0.9), phase_line_balls=400, phase_launches=(0.1, 0.2, 0.3, 0.5),
    phase_resolution=0.004, phase_step=0.01, paths_line_balls=2000, phase_planes=4,
    stop_phis=(3.0, 4.0), stop_sins=(0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04, 0.045),
    stop_launches=24, stop_line_balls=2000,
)


def preset3d(quick: bool) -> PlanePreset:
    return QUICK3D if quick else FULL3D


def plane_base_kw(plane: str) -> dict:
    """The Scenario fields of a plane of the study: "triangular" or "square" (alpha =
    ``ALPHAS_DEG[0]``), or "disordered" (the dense plane at `COVERAGE`, seed 0)."""
    if plane == "disordered":
        return {"coverage": COVERAGE, "packing": PACKING}
    return {"lattice": plane, "alpha_deg": ALPHAS_DEG[0]}


def plane_scenario(runner, plane: str, *, line_balls: int, v_min: float = 0.02,
                   **kw) -> Scenario:
    """A plane scenario of the study with the runner's integrator ("hybrid" unless it is
    "gear"); max_time lets a ball as slow as `v_min` (m/s) pass `line_balls` spacings."""
    integrator = "gear" if getattr(runner, "integrator", "hybrid") == "gear" else "hybrid"
    kw.setdefault("r", 5e-3)
    pitch = 2.0 * kw["r"] * (1.0 + kw.get("epsilon", 0.0))
    kw.setdefault("max_time", max(60.0, line_balls * pitch / v_min))
    return Scenario(geometry="plane", integrator=integrator, line_balls=line_balls,
                    **{**plane_base_kw(plane), **kw})


def realisation(base: Scenario, k: int) -> Scenario:
    """Launch k's plane: seed k of a disordered plane, orientation ``ALPHAS_DEG[k]`` of a
    lattice at the study's first orientation; any other plane unchanged."""
    if base.plane_kind == "disordered" and base.seed == 0:
        return dataclasses.replace(base, seed=k)
    if base.plane_kind in ("triangular", "square") and base.alpha_deg == ALPHAS_DEG[0]:
        return dataclasses.replace(base, alpha_deg=ALPHAS_DEG[k % len(ALPHAS_DEG)])
    return base


def launches_of(base: Scenario, n: int, planes: bool = True) -> list[Scenario]:
    """The first `n` launches of a base scenario: launch k starts at the lateral offset
    ``LAUNCH_Y0[k]`` and, with `planes`, on plane realisation k (`realisation`: seed k of
    the disordered plane, orientation ``ALPHAS_DEG[k]`` of a lattice), so that the scatter
    between launches holds the spread between planes."""
    lim = base.r * (1.0 + base.epsilon)
    return [realisation(dataclasses.replace(base, y0=y), k) if planes
            else dataclasses.replace(base, y0=y)
            for k, y in enumerate(LAUNCH_Y0[:n]) if abs(y) < lim]


def _num(x) -> float:
    return math.nan if x is None else float(x)


def combine_launches(rows: Sequence[dict]) -> dict[str, Any]:
    """One parameter point from the summaries of its launches.

    region: "B" when at least half the launches are in regime B, else the commoner of "C"
    and "A" (ties to C).  In B, v (v̄_x), vy, D_x, D_y are the means over the B launches and
    each error is the larger of the launches' scatter (std / sqrt(n)) and their own
    batch-means errors combined (sqrt(sum se^2) / n): an intermittent motion shows in one or
    the other.  Also: the share of launches in A (trapped or at rest) and in C, and the
    launches' regimes.  The launches are on different planes (`launches_of`), so the
    scatter is the spread between planes: ``<name>_sd`` is the standard deviation between the
    B launches, ``v_launches`` each launch's v̄_x (NaN out of B), ``distances`` each launch's
    spacings passed and ``terminations`` how each ended.
    """
    regimes = [r["regime"] for r in rows]
    n = len(rows)
    nb, nc, na = (sum(g == k for g in regimes) for k in ("B", "C", "A"))
    region = "B" if nb >= max(1, math.ceil(n / 2)) else ("C" if nc >= na and nc > 0 else "A")
    out = {"region": region, "regimes": regimes, "n": n, "n_B": nb,
           "trapped_share": na / n if n else math.nan, "runaway_share": nc / n if n else math.nan}
    b = [r for r in rows if r["regime"] == "B"]
    for key, name in (("mean_velocity_x", "v"), ("mean_velocity_y", "vy"),
                      ("diffusion_x", "D_x"), ("diffusion_y", "D_y")):
        vals = np.array([_num(r.get(key)) for r in b])
        ses = np.array([_num(r.get(key + "_se")) for r in b])
        ok = np.isfinite(vals)
        if region != "B" or not ok.any():
            out[name], out[name + "_err"], out[name + "_sd"] = math.nan, math.nan, math.nan
            continue
        vals, ses = vals[ok], ses[ok]
        m = float(vals.mean())
        sd = float(vals.std(ddof=1)) if len(vals) > 1 else math.nan
        scatter = sd / math.sqrt(len(vals)) if len(vals) > 1 else 0.0
        own = float(math.sqrt(np.nansum(ses**2)) / len(vals))
        out[name], out[name + "_err"], out[name + "_sd"] = m, max(scatter, own), sd
    for c in ("x", "y"):
        half = np.array([_num(r.get(f"diffusion_{c}_half_lag")) for r in b], dtype=float)
        half = half[np.isfinite(half)]
        out[f"D_{c}_half"] = float(half.mean()) if region == "B" and len(half) else math.nan
    out["v_launches"] = [_num(r.get("mean_velocity_x")) if r["regime"] == "B" else math.nan
                         for r in rows]
    out["distances"] = [_num(r.get("line_balls_passed")) for r in rows]
    out["terminations"] = [r.get("termination") for r in rows]
    out["max_hop"] = float(np.nanmax([_num(r.get("max_hop")) for r in rows])) if rows else math.nan
    out["v_all"] = float(np.nanmean([_num(r.get("mean_vx")) for r in rows
                                     if r["regime"] in ("B", "C")])) \
        if any(r["regime"] in ("B", "C") for r in rows) else math.nan
    out["contact_fraction"] = float(np.nanmean([_num(r.get("contact_fraction")) for r in b])) \
        if b else math.nan
    return out


def run_points(runner, bases: Sequence[Scenario], n_launches: int) -> list[dict]:
    """`combine_launches` of each base's launches, all runs in one call of the runner."""
    groups = [launches_of(b, n_launches) for b in bases]
    rows = runner.run([s for g in groups for s in g])
    out, i = [], 0
    for g in groups:
        out.append(combine_launches(rows[i:i + len(g)]))
        i += len(g)
    return out


def plane_curve(runner, plane: str, phi: float, sin_thetas: Sequence[float], p: PlanePreset,
                **kw) -> dict[str, Any]:
    """v̄_x(sin theta) of one plane and Phi: arrays over sin_theta of the combined points
    (`combine_launches`): region, v, v_err, vy, D_x, D_y (and errors), trapped_share,
    runaway_share, v_all, max_hop; and sin_AB_grid / sin_BC_grid, the first B inclination
    and the first non-B one above it (NaN if none)."""
    bases = [plane_scenario(runner, plane, phi=phi, sin_theta=s, line_balls=p.line_balls, **kw)
             for s in sin_thetas]
    pts = run_points(runner, bases, p.launches)
    out = {"plane": plane, "phi": phi, "sin_theta": np.array(sin_thetas, dtype=float)}
    for key in ("v", "v_err", "v_sd", "vy", "vy_err", "D_x", "D_x_err", "D_y", "D_y_err",
                "trapped_share", "runaway_share", "v_all", "max_hop", "contact_fraction"):
        out[key] = np.array([pt[key] for pt in pts], dtype=float)
    out["v_launches"] = [pt["v_launches"] for pt in pts]
    out["distances"] = [pt["distances"] for pt in pts]
    out["terminations"] = [pt["terminations"] for pt in pts]
    out["region"] = np.array([pt["region"] for pt in pts])
    out["regimes"] = [pt["regimes"] for pt in pts]
    ib = np.nonzero(out["region"] == "B")[0]
    out["sin_AB_grid"] = float(out["sin_theta"][ib[0]]) if len(ib) else math.nan
    above = [i for i in range(ib[0] + 1, len(pts)) if out["region"][i] != "B"] if len(ib) else []
    out["sin_BC_grid"] = float(out["sin_theta"][above[0]]) if above else math.nan
    return out


def plan_curve(runner, plane, phi, sin_thetas, p, **kw) -> list[tuple[Scenario, bool]]:
    bases = [plane_scenario(runner, plane, phi=phi, sin_theta=s, line_balls=p.line_balls, **kw)
             for s in sin_thetas]
    return [(s, False) for b in bases for s in launches_of(b, p.launches)]


# ---------------------------------------------------------------------- fits
#: Confidence level of the fits' intervals (two-sided, Student's t on the residual dof).
CI_LEVEL = 0.95


def _residual_se(resid: np.ndarray, n_params: int) -> float:
    dof = len(resid) - n_params
    return float(math.sqrt(np.sum(resid**2) / dof)) if dof > 0 else math.nan


def _criteria(ssr: float, n: int, k: int) -> dict[str, float]:
    """AIC, AICc and BIC of a least-squares fit with `k` parameters of the law on `n` points,
    Gaussian residuals of one unknown variance (counted: K = k + 1 parameters in all);
    AICc is NaN where n <= K + 1."""
    kk = k + 1
    if n <= 0:
        return {"aic": math.nan, "aicc": math.nan, "bic": math.nan}
    ll = n * math.log(max(ssr, 1e-300) / n)
    aic = ll + 2 * kk
    return {"aic": aic, "aicc": aic + 2 * kk * (kk + 1) / (n - kk - 1) if n > kk + 1
            else math.nan, "bic": ll + kk * math.log(n)}


def _intervals(out: dict, names, values, errors, dof: int) -> None:
    """Each parameter's `CI_LEVEL` interval (Student's t, `dof` degrees of freedom) as
    ``<name>_ci`` = (lo, hi)."""
    from scipy.stats import t as student

    q = float(student.ppf(0.5 + CI_LEVEL / 2, dof)) if dof > 0 else math.nan
    for name, v, e in zip(names, values, errors):
        out[name + "_ci"] = (float(v - q * e), float(v + q * e))


def _blank(names, n: int, k: int) -> dict:
    out = {"n": int(n), "k": k, "ssr": math.nan, "rse": math.nan, "aic": math.nan,
           "aicc": math.nan, "bic": math.nan, "bounded": []}
    for name in names:
        out[name], out[name + "_err"], out[name + "_ci"] = math.nan, math.nan, (math.nan,
                                                                                 math.nan)
    return out


def _ls(A: np.ndarray, v: np.ndarray, names) -> dict:
    """Ordinary least squares of v on the columns of A, with errors, intervals, criteria."""
    n, k = A.shape
    coef, *_ = np.linalg.lstsq(A, v, rcond=None)
    resid = v - A @ coef
    ssr = float(np.sum(resid**2))
    rse = _residual_se(resid, k)
    cov = rse**2 * np.linalg.inv(A.T @ A)
    out = _blank(names, n, k)
    errs = np.sqrt(np.diag(cov))
    out.update({nm: float(c) for nm, c in zip(names, coef)})
    out.update({nm + "_err": float(e) for nm, e in zip(names, errs)})
    _intervals(out, names, coef, errs, n - k)
    out.update(ssr=ssr, rse=rse, **_criteria(ssr, n, k))
    return out


def fit_origin(s, v) -> dict[str, Any]:
    """Least squares v = b sin theta (the line through the origin: a viscous friction, v
    proportional to sin theta): b (m/s) with its standard error and `CI_LEVEL` interval
    ``b_ci``, ssr, rse = sqrt(SSR / (n - 1)), aic / aicc / bic (`_criteria`), n, k = 1;
    NaN for fewer than 2 points."""
    s, v = np.asarray(s, float), np.asarray(v, float)
    if len(s) < 2:
        return _blank(("b",), len(s), 1)
    return _ls(s[:, None], v, ("b",))


def fit_linear(s, v) -> dict[str, Any]:
    """Least squares v = a + b sin theta: a, b (m/s) with standard errors and intervals
    (``a_ci``, ``b_ci``), ssr, rse = sqrt(SSR / (n - 2)) (m/s), aic / aicc / bic, n, k = 2;
    NaN for fewer than 4 points."""
    s, v = np.asarray(s, float), np.asarray(v, float)
    if len(s) < 4:
        return _blank(("a", "b"), len(s), 2)
    return _ls(np.column_stack((np.ones_like(s), s)), v, ("a", "b"))


#: The square-root law's bounds (v0 in m/s, f in m/s, sin theta_AB: up to the first point).
SQRT_BOUNDS = {"v0": (-2.0, 2.0), "f": (0.0, 100.0), "sin_AB": (0.0, None)}


def fit_sqrt(s, v) -> dict[str, Any]:
    """Least squares of the 2D law, eq. (1): v = v0 + f sqrt(sin theta - sin theta_AB)
    (scipy.optimize.curve_fit within `SQRT_BOUNDS`: f >= 0, 0 <= sin theta_AB <= the first
    point): v0, f, sin_AB with standard errors and intervals, ssr, rse = sqrt(SSR / (n - 3))
    (m/s), aic / aicc / bic (k = 3 also for a bounded fit), n, and ``bounded``: the
    parameters that ended on a bound (their errors and intervals then come from the
    curvature at the bound and are not a confidence region); NaN for fewer than 4 points."""
    from scipy.optimize import curve_fit

    names = ("v0", "f", "sin_AB")
    s, v = np.asarray(s, float), np.asarray(v, float)
    if len(s) < 4:
        return _blank(names, len(s), 3)

    def model(x, v0, f, sab):
        return v0 + f * np.sqrt(np.clip(x - sab, 0.0, None))

    smin = float(s.min())
    lo = [SQRT_BOUNDS[k][0] for k in names]
    hi = [SQRT_BOUNDS["v0"][1], SQRT_BOUNDS["f"][1], smin]
    best = None
    for start in (0.0, 0.5 * smin, 0.95 * smin):  # the fit has local minima: keep the best
        try:
            popt, pcov = curve_fit(model, s, v, p0=(float(v.min()), 1.0, start),
                                   bounds=(lo, hi), maxfev=20000)
        except (RuntimeError, ValueError):
            continue
        ssr = float(np.sum((model(s, *popt) - v) ** 2))
        if best is None or ssr < best[0]:
            best = (ssr, popt, pcov)
    out = _blank(names, len(s), 3)
    if best is None:
        return out
    ssr, popt, pcov = best
    perr = np.sqrt(np.clip(np.diag(pcov), 0, None))
    out.update({nm: float(x) for nm, x in zip(names, popt)})
    out.update({nm + "_err": float(e) for nm, e in zip(names, perr)})
    _intervals(out, names, popt, perr, len(s) - 3)
    tol = 1e-6
    out["bounded"] = [nm for nm, x, a, b in zip(names, popt, lo, hi)
                      if abs(x - a) <= tol * max(1.0, abs(a)) or abs(x - b) <= tol * max(1.0,
                                                                                       abs(b))]
    out.update(ssr=ssr, rse=_residual_se(model(s, *popt) - v, 3), **_criteria(ssr, len(s), 3))
    return out


#: The laws `compare_laws` sets side by side, by name.
LAWS = ("origin", "linear", "sqrt")
#: A law is "supported" on a curve when its AICc is within this of the smallest.
DELTA_SUPPORT = 2.0
#: Fewest points for a decision between the laws (AICc of the 3-parameter law needs n >= 6).
MIN_DECIDE = 6


def compare_laws(s, v) -> dict[str, Any]:
    """The three laws fitted to the same points (`fit_origin`, `fit_linear`, `fit_sqrt`),
    compared by AICc: ``delta`` (each law's AICc above the smallest), ``supported`` (the laws
    within `DELTA_SUPPORT`), ``best`` and ``decision``: "proportional" when the line through
    the origin is supported and the square root is not, "square root" for the reverse,
    "undecided" otherwise, None with fewer than `MIN_DECIDE` points."""
    s, v = np.asarray(s, float), np.asarray(v, float)
    fits = {"origin": fit_origin(s, v), "linear": fit_linear(s, v), "sqrt": fit_sqrt(s, v)}
    out = dict(fits)
    out.update(n=int(len(s)), delta={}, supported=[], best=None, decision=None)
    if len(s) < MIN_DECIDE:
        return out
    crit = {k: f["aicc"] for k, f in fits.items()}
    if not all(math.isfinite(c) for c in crit.values()):
        return out
    low = min(crit.values())
    out["delta"] = {k: float(c - low) for k, c in crit.items()}
    out["supported"] = [k for k in LAWS if out["delta"][k] <= DELTA_SUPPORT]
    out["best"] = min(crit, key=crit.get)
    prop, sq = "origin" in out["supported"], "sqrt" in out["supported"]
    out["decision"] = ("proportional" if prop and not sq else "square root" if sq and not prop
                       else "undecided")
    return out


def fit_power(x, y, y_err=None) -> dict[str, float]:
    """y = c x^alpha by least squares on log y against log x (weighted by the relative errors
    when given): alpha with its standard error, c, n; NaN for fewer than 3 points."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    out = {"alpha": math.nan, "alpha_err": math.nan, "c": math.nan, "n": int(ok.sum())}
    if ok.sum() < 3:
        return out
    lx, ly = np.log(x[ok]), np.log(y[ok])
    if y_err is not None:
        rel = np.asarray(y_err, float)[ok] / y[ok]
        w = np.where(np.isfinite(rel) & (rel > 0), 1.0 / np.maximum(rel, 1e-6) ** 2, 1.0)
    else:
        w = np.ones_like(lx)
    A = np.column_stack((np.ones_like(lx), lx))
    W = np.diag(w)
    cov = np.linalg.inv(A.T @ W @ A)
    coef = cov @ A.T @ W @ ly
    resid = ly - A @ coef
    dof = len(lx) - 2
    scale = float(np.sum(w * resid**2) / dof) if dof > 0 else 1.0
    # the larger of the error from the error bars and from the scatter about the line
    cov = cov * max(scale, 1.0) if y_err is not None else cov * scale
    out.update(alpha=float(coef[1]), alpha_err=float(math.sqrt(cov[1, 1])),
               c=float(math.exp(coef[0])))
    return out


def rel_change(values, errors=None) -> dict[str, float]:
    """How much a quantity changes over a parameter's range: change = (max - min) / mean and
    factor = max / min of the finite values, and whether the change is significant (max - min
    above 3 combined errors of the two extremes)."""
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    out = {"change": math.nan, "factor": math.nan, "significant": False, "n": int(ok.sum()),
           "lo": math.nan, "hi": math.nan}
    if ok.sum() < 2:
        return out
    vv = v[ok]
    i_lo, i_hi = int(np.argmin(vv)), int(np.argmax(vv))
    out.update(change=float((vv.max() - vv.min()) / vv.mean()), lo=float(vv.min()),
               hi=float(vv.max()),
               factor=float(vv.max() / vv.min()) if vv.min() > 0 else math.inf)
    if errors is not None:
        e = np.asarray(errors, float)[ok]
        comb = math.hypot(e[i_lo], e[i_hi])
        out["significant"] = bool(np.isfinite(comb) and vv.max() - vv.min() > 3.0 * comb)
    return out


def grid(p: PlanePreset, plane: str | None = None) -> list[float]:
    """The inclinations of a velocity curve: every `sin_step_dense` on the dense disordered
    plane (where the claims are judged, and the laws need 6 or more steady points), every
    `sin_step` on the lattices and the 2D line (`plane` None)."""
    step = p.sin_step_dense if plane == "disordered" else p.sin_step
    return common.frange(p.sin_lo, p.sin_hi, step)
