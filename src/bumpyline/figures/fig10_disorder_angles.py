"""Fig. 10 of the paper: impact-angle distributions on regular and disordered lines.

Paper's parameters: Phi = 2.25, sin theta = 0.088; (a) regular, epsilon = 0, (b) disordered,
epsilon_max = 0.2, (c) regular, epsilon = 0.2, (d) regular, epsilon = 0.1 (e_n = 0.7).

Trend the paper reports (sec. III.B): the distribution of the disordered line lies between
those of epsilon = 0 and epsilon = 0.2; the peaks of epsilon = 0.1 sit at the centres of the
peaks of the disordered line; the epsilon = 0 peaks are wide because v̄ is already high there.

Measured: the Wasserstein (earth mover's) distance, in degrees, of the disordered line's
distribution to each regular one (scipy.stats.wasserstein_distance), and the distance of each
epsilon = 0.1 peak (`_common.find_angle_peaks`) to the nearest peak of the disordered line.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from .fig07_impact_angles import plot_panel

KEY = "10"
OUTPUTS = ("fig10",)
TITLE = "Fig. 10: impact angles with disorder"
CAPTION = ("Phi = 2.25, sin theta = 0.088: (a) epsilon = 0, (b) disordered epsilon_max = 0.2, "
           "(c) epsilon = 0.2, (d) epsilon = 0.1.")
PAPER = ("The disordered line's distribution lies between epsilon = 0 and 0.2; the epsilon = 0.1 "
         "peaks sit at the centres of the disordered line's peaks.")
CLAIMS = ()

PHI, SIN_THETA = 2.25, 0.088
CASES = (("(a) ε = 0", {"epsilon": 0.0}), ("(b) disordered ε_max = 0.2", {"epsilon_max": 0.2}),
         ("(c) ε = 0.2", {"epsilon": 0.2}), ("(d) ε = 0.1", {"epsilon": 0.1}))


def _scenarios(quick, runner):
    return common.case_scenarios(runner, quick, PHI, SIN_THETA, CASES)


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as r:
        return [(s, True) for s in _scenarios(quick, r)]


def half_vs_whole(steady) -> float:
    """The Wasserstein distance (deg) between the impact angles on the first half of the line
    balls the steady part crosses and those on the whole of it: a line half as long against
    the full one (sec. III.B: "The angle distributions do not change when the size of the
    system is increased")."""
    from scipy.stats import wasserstein_distance

    if len(steady) < 40:
        return math.nan
    lb = steady["line_ball"]
    mid = 0.5 * (int(lb.min()) + int(lb.max()))
    g = np.degrees(steady["gamma"])
    first = g[lb <= mid]
    return float(wasserstein_distance(first, g)) if len(first) >= 20 else math.nan


def data(quick: bool = False, runner=None) -> dict:
    from scipy.stats import wasserstein_distance

    panels = []
    with common.borrowed(runner) as r:
        for (label, _), sc in zip(CASES, _scenarios(quick, r)):
            row = r.run([sc], keep_arrays=True)[0]
            st = common.steady_impacts(r.record(sc))
            g = st["gamma"]
            c, dens = common.angle_density(g)
            panels.append({"label": label, "sin_theta": SIN_THETA, "centres": c, "density": dens,
                           "gamma": g, "n": int(len(g)), "regime": row["regime"],
                           "moving": row["regime"] in ("B", "C"),
                           "launch_dependent": row["regime"] == "C",
                           "fraction_positive": float(np.mean(g > 0)) if len(g) else math.nan,
                           "peaks": common.find_angle_peaks(g, sc.gamma_max), "gamma_max": sc.gamma_max,
                           "mean_velocity": row["mean_velocity"],
                           "half_vs_whole": half_vs_whole(st)})
    gd = {p["label"]: np.degrees(p["gamma"]) for p in panels}
    dis = gd["(b) disordered ε_max = 0.2"]
    w = {k: float(wasserstein_distance(dis, v)) if len(v) and len(dis) else math.nan
         for k, v in gd.items() if not k.startswith("(b)")}
    p01 = panels[3]["peaks"]["positions"]
    pdis = panels[1]["peaks"]["positions"]
    near = [float(np.min(np.abs(pdis - x))) for x in p01] if len(pdis) else []
    return {"figure": "fig10", "quick": quick, "phi": PHI, "sin_theta": SIN_THETA,
            "panels": panels, "wasserstein": w,
            "closest_regular": min(w, key=lambda k: w[k]) if w else "",
            "peak_offsets_01": np.array(near)}


def plot(data: dict, ax=None):
    """Four panels (a)-(d); ``ax`` may be a sequence of four axes."""
    fig, ax = common.new_axes(ax, 4, 1, figsize=(5.6, 8.5), sharex=True)
    axes = np.atleast_1d(ax)
    for a, pn in zip(axes, data["panels"]):
        plot_panel(pn, a, pn["label"].split(" ")[0])
        a.set_ylabel("density (1/deg)")
        a.text(0.98, 0.95, pn["label"][4:], transform=a.transAxes, ha="right", va="top",
               fontsize="x-small")
        a.set_xlim(-25, 25)
    axes[-1].set_xlabel(r"impact angle $\gamma$ (degrees)")
    axes[0].set_title(rf"Fig. 10: $\Phi$ = {data['phi']:g}, sin$\theta$ = {data['sin_theta']:g}",
                      fontsize="medium")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "fig10", 4, 1, figsize=(5.6, 8.5), sharex=True)


def measured(data: dict) -> list[str]:
    w = data["wasserstein"]
    lines = [f"{p['label']}: regime {p['regime']}, v̄ = {p['mean_velocity']:.3f} m/s, "
             f"{p['n']} impacts" for p in data["panels"]]
    lines.append("Wasserstein distance of the disordered line's distribution to ε = 0: "
                 f"{w.get('(a) ε = 0', math.nan):.2f}°, ε = 0.2: {w.get('(c) ε = 0.2', math.nan):.2f}°, "
                 f"ε = 0.1: {w.get('(d) ε = 0.1', math.nan):.2f}° (closest: {data['closest_regular']}).")
    off = data["peak_offsets_01"]
    if len(off):
        lines.append("ε = 0.1 peaks lie " + ", ".join(f"{x:.2f}°" for x in off)
                     + " from the nearest peak of the disordered line.")
    return lines
