"""Fig. 5 of the paper: the velocities just before each impact against the impact angle gamma.

Paper's parameters: Phi = 4, sin theta = 0.05, epsilon = 0 (e_n = 0.7, mu = 0.13).  One dot
per impact: the translational tangential velocity v_t = v.s (upper points) and the normal
velocity v_n (lower points).

Trend the paper reports (sec. III.B): impact angle and impact velocity are strongly
correlated; some range of angles is never hit; the normal velocities are largest for
negative gamma (hitting the uphill side of a line ball) and become very small as gamma
approaches gamma_max, where v_t is close to v̄.

We plot the impacts of the steady part of one long run (`Run.impacts`: v_n and v_t just
before the contact force acts).  Claim checked here: 7, by binning |v_n| in 1 degree bins of
gamma: mean |v_n| at gamma < 0 against gamma > 0, and the mean |v_n| within 2 degrees of
gamma_max against the largest bin mean.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "5"
OUTPUTS = ("fig05",)
TITLE = "Fig. 5: impact velocities against impact angle"
CAPTION = "Phi = 4, sin theta = 0.05, epsilon = 0; e_n = 0.7, mu = 0.13."
PAPER = ("v_n and v_t are strongly correlated with gamma; |v_n| is largest for gamma < 0 and "
         "nearly zero as gamma approaches gamma_max.")
CLAIMS = (7,)

PHI, SIN_THETA = 4.0, 0.05
NEAR_MAX_DEG = 2.0


def scenario(quick: bool, runner):
    p = common.preset(quick)
    return runner.scenario(phi=PHI, sin_theta=SIN_THETA, line_balls=p.long_line_balls)


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as r:
        return [(scenario(quick, r), True)]


def impact_run(quick: bool, runner) -> dict:
    """The run of Figs. 5 and 6: its summary, steady impacts and windows."""
    sc = scenario(quick, runner)
    summary = runner.run([sc], keep_arrays=True)[0]
    rec = runner.record(sc)
    return {"scenario": sc, "summary": summary, "impacts": common.steady_impacts(rec),
            "windows": rec.windows}


def vn_numbers(gamma: np.ndarray, v_n: np.ndarray, gamma_max: float,
               near_deg: float = NEAR_MAX_DEG, bin_deg: float = 1.0, min_count: int = 5) -> dict:
    """|v_n| on both sides of the line ball and near gamma_max (angles in rad, v_n in m/s)."""
    a = np.abs(v_n)
    g = np.degrees(gamma)
    gm = math.degrees(gamma_max)
    neg, pos = a[g < 0], a[g > 0]
    near = a[g >= gm - near_deg]
    edges = np.arange(-gm - bin_deg, gm + bin_deg + 1e-9, bin_deg)
    k = np.digitize(g, edges)
    means = [a[k == i].mean() for i in range(1, len(edges)) if np.sum(k == i) >= min_count]
    peak = max(means) if means else math.nan
    return {"mean_vn_negative": float(neg.mean()) if len(neg) else math.nan,
            "mean_vn_positive": float(pos.mean()) if len(pos) else math.nan,
            "mean_vn_near_max": float(near.mean()) if len(near) else math.nan,
            "max_bin_mean_vn": float(peak),
            "near_max_ratio": float(near.mean() / peak) if len(near) and peak > 0 else math.nan,
            "n_near_max": int(len(near))}


def data(quick: bool = False, runner=None) -> dict:
    with common.borrowed(runner) as r:
        d = impact_run(quick, r)
    imp, sc = d["impacts"], d["scenario"]
    return {"figure": "fig05", "quick": quick, "phi": PHI, "sin_theta": SIN_THETA,
            "line_balls": sc.line_balls, "gamma_max": sc.gamma_max, "gamma": imp["gamma"],
            "v_n": imp["v_n"], "v_t": imp["v_t"], "mean_velocity": d["summary"]["mean_velocity"],
            "regime": d["summary"]["regime"], "n_impacts": int(len(imp)),
            **vn_numbers(imp["gamma"], imp["v_n"], sc.gamma_max)}


def plot(data: dict, ax=None):
    """v_t (upper) and v_n (lower) against gamma in degrees; dashed: ±gamma_max and v̄."""
    fig, ax = common.new_axes(ax)
    g = np.degrees(data["gamma"])
    ax.plot(g, data["v_t"], ".", ms=1.5, color="C0", label=r"$v_t = \vec v\cdot\vec s$",
            rasterized=True)
    ax.plot(g, data["v_n"], ".", ms=1.5, color="C3", label=r"$v_n$", rasterized=True)
    common.gamma_max_lines(ax, data["gamma_max"])
    ax.axhline(data["mean_velocity"], color="0.3", ls=":", lw=0.8, label=r"$\bar v$")
    ax.axhline(0, color="k", lw=0.4)
    ax.set_xlabel(r"impact angle $\gamma$ (degrees)")
    ax.set_ylabel("velocity before impact (m/s)")
    ax.set_title(rf"Fig. 5: $\Phi$ = {data['phi']:g}, sin$\theta$ = {data['sin_theta']:g}, "
                 rf"$\epsilon$ = 0", fontsize="medium")
    ax.legend(fontsize="small", markerscale=5)
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "fig05")


def measured(data: dict) -> list[str]:
    return [f"{data['n_impacts']} steady impacts over {data['line_balls']} line balls (regime "
            f"{data['regime']}, v̄ = {data['mean_velocity']:.3f} m/s); mean |v_n| = "
            f"{100 * data['mean_vn_negative']:.2f} cm/s at gamma < 0, "
            f"{100 * data['mean_vn_positive']:.2f} cm/s at gamma > 0, "
            f"{100 * data['mean_vn_near_max']:.2f} cm/s within {NEAR_MAX_DEG:g}° of gamma_max = "
            f"{math.degrees(data['gamma_max']):.2f}° ({100 * data['near_max_ratio']:.0f} % of the "
            f"largest bin mean)."]
