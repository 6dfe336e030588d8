"""Fig. 2 of the paper: the mean velocity v̄ against the inclination for several size ratios.

Paper's parameters: Phi = 1.5, 2.0, 2.5, 3.0; epsilon = 0 (regular line, no gaps); e_n = 0.7,
mu = 0.13, k_n = 2e6 N/m, gamma_s = 100 kg/s, r = 5 mm, steel.

Trend the paper reports (sec. III.A): region B starts at theta_AB with a finite v̄; v̄ grows
with theta; every curve shows a sudden increase of v̄ at theta_BC, above which v̄ depends on
the launch velocity; a steady state is reached after only a few line balls.

We run every inclination of the grid with several launch velocities vx0 and classify it as
`bumpyline.phase` does (moving / launch-dependent).  Plotted: the mean v̄ over the launches
that reach a drift-free steady state B (filled, error bars from the spread over windows and
launches), and from theta_BC on every launch not at rest (open) with their mean (dotted).

Claims checked here: 1 (steady state after a few line balls: per-line-ball velocities from
the windows of one mid-B inclination per Phi and every launch) and 3 (the jump at theta_BC
and the launch dependence above it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import _common as common

KEY = "2"
OUTPUTS = ("fig02",)
TITLE = "Fig. 2: v̄ against inclination"
CAPTION = "Phi = 1.5, 2.0, 2.5, 3.0; epsilon = 0; e_n = 0.7, mu = 0.13 (paper's defaults)."
PAPER = ("v̄ rises from a finite value at theta_AB; each curve shows a sudden increase at "
         "theta_BC, above which v̄ depends on the launch velocity; steady state after a few "
         "line balls.")
CLAIMS = (1, 3)

PHIS = (1.5, 2.0, 2.5, 3.0)
SIN_MAX = 0.18
#: Per-line-ball velocities within max(SETTLE_TOL, 3 x their own late scatter) of v̄ count as
#: settled.
SETTLE_TOL = 0.05
#: The jump at theta_BC is looked for this far above it (in sin theta).
JUMP_WINDOW = 0.03


def grid(quick: bool) -> list[float]:
    """sin theta of the velocity curves: the preset's step up to 0.1 (region B of every Phi
    lies below), twice as coarse above (region C)."""
    p = common.preset(quick)
    fine = common.frange(p.sin_step, 0.1, p.sin_step)
    return fine + [x for x in common.frange(fine[-1] + 2 * p.sin_step, SIN_MAX, 2 * p.sin_step)]


def bases(quick: bool, runner) -> dict[float, object]:
    p = common.preset(quick)
    return {phi: runner.scenario(phi=phi, line_balls=p.line_balls) for phi in PHIS}


def plan(quick: bool = False, runner=None):
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        out = []
        for base in bases(quick, r).values():
            out += [(s, False) for s in common.curve_scenarios(base, grid(quick), p.launches)]
        return out


def settle_line_balls(scenario, windows, v_bar: float, tol: float = SETTLE_TOL) -> float:
    """Line balls passed before the run is steady.

    From the windows (position at each window end) we take the time the ball first passes
    each line-ball centre, hence the mean velocity over each line ball, u_k = pitch_k / time.
    The run has settled at the first k after which every u_j stays within max(tol, 3 sigma) of
    v̄, sigma being the relative scatter of u over the second half of the run (near theta_BC
    the motion is irregular from ball to ball even in the steady state).
    """
    from ..engine import build_line

    if not math.isfinite(v_bar) or v_bar <= 0 or len(windows) < 4:
        return math.nan
    line_x, i0 = build_line(scenario)
    xs = line_x[i0:i0 + scenario.line_balls + 1] - line_x[i0]
    reached = np.maximum.accumulate(windows["x"])
    xs = xs[xs <= reached[-1]]
    if len(xs) < 6:
        return math.nan
    tc = np.interp(xs, reached, windows["t"])
    dt = np.diff(tc)
    ok = dt > 0
    u = np.where(ok, np.diff(xs) / np.where(ok, dt, 1.0), np.inf)
    rel = np.abs(u / v_bar - 1.0)
    late = u[len(u) // 2:]
    sigma = float(np.std(late[np.isfinite(late)]) / v_bar)
    bad = np.nonzero(rel > max(tol, 3.0 * sigma))[0]
    return float(bad[-1] + 1) if len(bad) else 0.0


def jump_metrics(curve: dict, window: float = JUMP_WINDOW) -> dict:
    """How v̄ changes at theta_BC, from a velocity curve (`_common.velocity_curve`).

    y = v̄ in region B, the mean over the launches not at rest from theta_BC on.  The jump is
    the steepest slope dy/d(sin theta) between neighbouring grid points from the last B point
    up to `window` above theta_BC; `jump_ratio` divides it by the median slope between
    neighbouring points of the upper half of region B (`jump` and `typical_step` are these
    slopes times the finest grid step, m/s).  `dependent_fraction`: the share of the grid
    points in [theta_BC, theta_BC + window] whose launches disagree (regime C or a spread of
    v̄ above 5 %).
    """
    s, region = curve["sin_theta"], curve["region"]
    y = np.where(region == "B", curve["v"], curve["v_all"])
    ib = np.nonzero(region == "B")[0]
    ic = np.nonzero(region == "C")[0]
    out = {"jump": math.nan, "typical_step": math.nan, "jump_ratio": math.nan,
           "dependent_fraction": math.nan, "sin_BC": curve["sin_BC_grid"]}
    if len(ib) < 3 or len(ic) == 0:
        return out
    ds = np.diff(s)
    slope = np.diff(y) / ds
    h = float(np.min(ds))
    upper = ib[len(ib) // 2:-1]
    typical = float(np.nanmedian(slope[upper])) if len(upper) else math.nan
    s_bc = s[ic[0]]
    lo = ic[0] - 1
    hi_pts = [i for i in range(lo, len(s) - 1) if s[i + 1] <= s_bc + window + 1e-12]
    jump = float(np.nanmax(slope[hi_pts])) if hi_pts else math.nan
    sel = (s >= s_bc - 1e-12) & (s <= s_bc + window + 1e-12)
    out.update(jump=jump * h, typical_step=typical * h,
               jump_ratio=jump / typical if typical and typical > 0 else math.nan,
               dependent_fraction=float(np.mean(curve["launch_dependent"][sel])))
    return out


def data(quick: bool = False, runner=None) -> dict:
    """Velocity curves for each Phi, the settling of one mid-B inclination per Phi (all
    launches) and the jump at theta_BC."""
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        curves, settle, jumps = {}, {}, {}
        for phi, base in bases(quick, r).items():
            cur = common.velocity_curve(r, base, grid(quick), p.launches)
            curves[phi] = cur
            jumps[phi] = jump_metrics(cur)
            ok = np.nonzero(common.in_B(cur) & (cur["n_B"] == len(p.launches)))[0]
            if len(ok) == 0:
                settle[phi] = {"sin_theta": math.nan, "line_balls": []}
                continue
            # the launch-independent B point closest to the middle of region B
            mid = 0.5 * (cur["sin_theta"][ok[0]] + cur["sin_theta"][ok[-1]])
            i = ok[int(np.argmin(np.abs(cur["sin_theta"][ok] - mid)))]
            st = float(cur["sin_theta"][i])
            balls = []
            for j, v0 in enumerate(p.launches):
                sc = dataclasses.replace(base, sin_theta=st, vx0=float(v0))
                _, win = r.arrays(sc)
                balls.append(settle_line_balls(sc, win, float(cur["mean_velocity"][i, j])))
            settle[phi] = {"sin_theta": st, "launches": list(p.launches), "line_balls": balls}
    all_settle = [b for v in settle.values() for b in v["line_balls"] if math.isfinite(b)]
    return {
        "figure": "fig02", "quick": quick, "phis": list(PHIS), "launches": list(p.launches),
        "line_balls": p.line_balls, "curves": curves, "settle": settle, "jumps": jumps,
        "settle_line_balls": np.array(all_settle),
        "jump_ratios": np.array([jumps[phi]["jump_ratio"] for phi in PHIS]),
        "dependent_fractions": np.array([jumps[phi]["dependent_fraction"] for phi in PHIS]),
    }


def plot(data: dict, ax=None):
    """v̄ against sin theta, one curve per Phi (markers as the paper: circles, squares,
    triangles, stars)."""
    fig, ax = common.new_axes(ax)
    for k, phi in enumerate(data["phis"]):
        common.plot_curve(ax, data["curves"][phi], label=rf"$\Phi$ = {phi:g}",
                          marker=common.MARKERS[k])
    ax.set_xlabel(r"sin $\theta$")
    ax.set_ylabel(r"$\bar v$ (m/s)")
    ax.set_title(r"Fig. 2: $\bar v$ against inclination, $\epsilon$ = 0", fontsize="medium")
    ax.legend(fontsize="small", title="open: each launch, from θ_BC on",
              title_fontsize="x-small")
    return common.finish(fig, ax)


def make(outdir, quick: bool = False, *, runner=None, data=None):
    d = data if data is not None else globals()["data"](quick, runner)
    return common.make_single(plot, d, outdir, "fig02")


def measured(data: dict) -> list[str]:
    lines = []
    for phi in data["phis"]:
        c, j, st = data["curves"][phi], data["jumps"][phi], data["settle"][phi]
        b = common.in_B(c)
        vr = (f"v̄ from {np.nanmin(c['v'][b]):.3f} to {np.nanmax(c['v'][b]):.3f} m/s"
              if b.any() else "no region B on the grid")
        lines.append(
            f"Phi = {phi:g}: sin theta_AB ≈ {c['sin_AB_grid']:.3g}, sin theta_BC ≈ "
            f"{c['sin_BC_grid']:.3g} (grid); {vr}; jump at theta_BC {j['jump_ratio']:.2g} x the "
            f"typical step; launch-dependent above it at {100 * j['dependent_fraction']:.0f} % of "
            f"the points; steady after {', '.join(f'{b:.0f}' for b in st['line_balls'])} line "
            f"balls (sin theta = {st['sin_theta']:.3g}, launches {', '.join(f'{v:g}' for v in data['launches'])} m/s).")
    return lines
