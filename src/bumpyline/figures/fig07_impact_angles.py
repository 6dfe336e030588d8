"""Fig. 7 of the paper: impact-angle distributions for Phi = 2.5, epsilon = 0.

Paper's parameters: Phi = 2.5, epsilon = 0 (e_n = 0.7, mu = 0.13) and (a) sin theta = 0.057
(the middle of region B), (b) 0.075 (a little below theta_BC), (c) 0.091 (as close as
possible to theta_BC), (d) 0.103 (a little above).

Trend the paper reports (sec. III.B): clear peaks at gamma < 0 that broaden and merge as gamma
grows; a very pronounced peak at -gamma_max; more impacts at positive than at negative gamma;
near theta_BC the -gamma_max peak broadens and develops a side peak.

Each panel is the steady part of one long run launched at vx0 = 0.3 m/s and says the regime
of that run (B or C); whether the inclination is on the plateau above theta_BC, or has a
launch ending in another state, is judged over the preset's launch velocities as in
`bumpyline.phase`.  Our theta_BC at Phi = 2.5 is not the paper's, so the four panels need
not sit where the paper's do relative to theta_BC; the report says where they fall.

Claims checked here: 8 (share of impacts at gamma > 0) and the first half of 9 (the peak at
-gamma_max is the highest at gamma < 0; its height over the next peak), peaks found as in
Fig. 8 (`_common.find_angle_peaks`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import _common as common

KEY = "7"
OUTPUTS = ("fig07",)
TITLE = "Fig. 7: impact-angle distributions, Phi = 2.5"
CAPTION = "Phi = 2.5, epsilon = 0; sin theta = 0.057, 0.075, 0.091, 0.103."
PAPER = ("Peaks at gamma < 0, a pronounced one at -gamma_max; more impacts at gamma > 0 than at "
         "gamma < 0; the -gamma_max peak broadens near theta_BC.")
CLAIMS = (8, 9)

PHI = 2.5
SIN_THETAS = (0.057, 0.075, 0.091, 0.103)


def _scenarios(quick, runner):
    p = common.preset(quick)
    base = runner.scenario(phi=PHI, line_balls=p.long_line_balls)
    main = [dataclasses.replace(base, sin_theta=s) for s in SIN_THETAS]
    launches = [[dataclasses.replace(b, vx0=v) for v in p.launches] for b in main]
    return main, launches


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as r:
        main, launches = _scenarios(quick, r)
        return [(s, True) for s in main] + [(s, False) for g in launches for s in g]


def angle_panel(runner, sc, launches, tol: float = 0.05) -> dict:
    """Distribution, peaks and regime of one inclination."""
    from ..phase import PhasePoint

    summ = runner.run([sc], keep_arrays=True)[0]
    st = common.steady_impacts(runner.record(sc))
    rows = runner.run(launches)
    pp = PhasePoint.from_summaries(sc.sin_theta, tuple(s.vx0 for s in launches), rows, tol)
    centres, dens = common.angle_density(st["gamma"])
    g = st["gamma"]
    return {"sin_theta": sc.sin_theta, "centres": centres, "density": dens, "gamma": g,
            "n": int(len(g)), "regime": summ["regime"], "settled": bool(summ["steady"]),
            "plateau": pp.plateau, "coexisting": pp.coexisting,
            "launch_dependent": pp.coexisting or pp.plateau, "moving": pp.moving, "fraction_positive": float(np.mean(g > 0)) if len(g) else math.nan,
            "peaks": common.find_angle_peaks(g, sc.gamma_max), "gamma_max": sc.gamma_max,
            "mean_velocity": summ["mean_velocity"]}


def data(quick: bool = False, runner=None) -> dict:
    with common.borrowed(runner) as r:
        main, launches = _scenarios(quick, r)
        panels = [angle_panel(r, sc, ls) for sc, ls in zip(main, launches)]
    inB = [pn["regime"] == "B" for pn in panels]
    return {"figure": "fig07", "quick": quick, "phi": PHI, "panels": panels, "in_B": inB,
            "fractions_positive": np.array([pn["fraction_positive"] for pn in panels]),
            "edge_highest": np.array([pn["peaks"]["edge_is_highest_negative"] for pn in panels]),
            "edge_ratios": np.array([pn["peaks"]["edge_ratio"] for pn in panels]),
            "edge_weight_ratios": np.array([pn["peaks"]["edge_weight_ratio"] for pn in panels])}


def plot_panel(pn: dict, ax, label: str = ""):
    ax.fill_between(pn["centres"], pn["density"], step="mid", color="C0", alpha=0.35, lw=0)
    ax.step(pn["centres"], pn["density"], where="mid", color="C0", lw=0.7)
    gm = common.gamma_max_lines(ax, pn["gamma_max"], lw=0.6)
    for x in pn["peaks"]["positions"]:
        ax.axvline(x, color="C3", ls=":", lw=0.6)
    reg = pn["regime"] + (" (plateau)" if pn.get("plateau") and pn["regime"] == "B" else "")
    ax.text(0.02, 0.95, f"{label} sin θ = {pn['sin_theta']:g}: regime {reg}\n"
            f"{100 * pn['fraction_positive']:.0f} % at γ > 0", transform=ax.transAxes,
            va="top", fontsize="x-small", zorder=5,
            bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1.5))
    ax.set_xlim(-gm - 3, gm + 3)
    ax.set_ylim(0, 1.45 * float(np.max(pn["density"])) if len(pn["density"]) and
                np.max(pn["density"]) > 0 else 1.0)  # the text sits above the histogram


def plot(data: dict, ax=None):
    """Four panels (a)-(d); ``ax`` may be a sequence of four axes."""
    fig, ax = common.new_axes(ax, 4, 1, figsize=(5.6, 8.5), sharex=True)
    axes = np.atleast_1d(ax)
    for a, pn, lab in zip(axes, data["panels"], "abcd"):
        plot_panel(pn, a, f"({lab})")
        a.set_ylabel("density (1/deg)")
    axes[-1].set_xlabel(r"impact angle $\gamma$ (degrees)")
    axes[0].set_title(rf"Fig. 7: $\Phi$ = {data['phi']:g}, $\epsilon$ = 0", fontsize="medium")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "fig07", 4, 1, figsize=(5.6, 8.5), sharex=True)


def measured(data: dict) -> list[str]:
    out = []
    for pn, lab in zip(data["panels"], "abcd"):
        reg = (f"regime {pn['regime']} (the run plotted)"
               + ("; the settled launches are on the plateau above theta_BC" if pn["plateau"]
                  else "") + ("; some launch ends in another state" if pn["coexisting"]
                              else ""))
        pk = pn["peaks"]
        out.append(f"({lab}) sin theta = {pn['sin_theta']:g}: {reg}; {pn['n']} impacts, "
                   f"{100 * pn['fraction_positive']:.1f} % at gamma > 0; peak at -gamma_max "
                   f"({-math.degrees(pn['gamma_max']):.2f}°) at {pk['edge_position']:.2f}°, "
                   f"{'the highest' if pk['edge_is_highest_negative'] else 'not the highest'} at "
                   f"gamma < 0 ({pk['edge_ratio']:.2g} x the next); other peaks at gamma < 0: "
                   + (", ".join(f"{x:.1f}°" for x in pk["positions"]) or "none"))
    return out
