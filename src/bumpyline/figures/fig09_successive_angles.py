"""Fig. 9 of the paper: successive impact angles, gamma_(n+1) against gamma_n.

Paper's parameters: Phi = 2.25, sin theta = 0.094, (a) a regular line, epsilon = 0, (b) a
disordered line, epsilon_max = 0.2 (e_n = 0.7, mu = 0.13).

Trend the paper reports (sec. III.B): in region B successive impact angles are very strongly
correlated, and the correlation remains on the disordered line.

We take consecutive rows of the steady part of the impact table (each gamma measured on its
own line ball).  The strength of the correlation is measured by the correlation ratio
eta^2 = 1 - E[Var(gamma_(n+1) | gamma_n)] / Var(gamma_(n+1)) (gamma_n in 60 bins): the share
of the variance of the next angle that the present one explains, whatever the shape of the
return map (1: a function; ~0: independent).  The same number for the pairs shuffled is
given as the baseline, and so is the uncertainty coefficient U = I(gamma_n; gamma_(n+1)) /
H(gamma_(n+1)) (mutual information over entropy, 20 x 20 bins), which does not penalise a
return map with several branches (from gamma_n near +gamma_max the next impact is either
further down the same line ball or at -gamma_max on the next).  Claim checked here: 10.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "9"
OUTPUTS = ("fig09",)
TITLE = "Fig. 9: successive impact angles"
CAPTION = "Phi = 2.25, sin theta = 0.094; (a) epsilon = 0, (b) disordered epsilon_max = 0.2."
PAPER = "gamma_(n+1) is strongly correlated with gamma_n, on the regular and on the disordered line."
CLAIMS = (10,)

PHI, SIN_THETA = 2.25, 0.094
CASES = (("(a) ε = 0", {"epsilon": 0.0}), ("(b) disordered ε_max = 0.2", {"epsilon_max": 0.2}))


def _scenarios(quick, runner):
    return common.case_scenarios(runner, quick, PHI, SIN_THETA, CASES)


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as r:
        return [(s, True) for s in _scenarios(quick, r)]


def data(quick: bool = False, runner=None) -> dict:
    panels = []
    with common.borrowed(runner) as r:
        for (label, _), sc in zip(CASES, _scenarios(quick, r)):
            row = r.run([sc], keep_arrays=True)[0]
            g = common.steady_impacts(r.record(sc))["gamma"]
            a, b = g[:-1], g[1:]
            rng = np.random.default_rng(0)
            shuffled = rng.permutation(b)
            panels.append({"label": label, "gamma_n": a, "gamma_next": b,
                           "eta2": common.correlation_ratio(a, b),
                           "eta2_shuffled": common.correlation_ratio(a, shuffled),
                           "U": common.uncertainty_coefficient(a, b),
                           "U_shuffled": common.uncertainty_coefficient(a, shuffled),
                           "regime": row["regime"], "n": int(len(a)),
                           "gamma_max": sc.gamma_max, "mean_velocity": row["mean_velocity"]})
    return {"figure": "fig09", "quick": quick, "phi": PHI, "sin_theta": SIN_THETA,
            "panels": panels, "eta2": np.array([p["eta2"] for p in panels]),
            "eta2_shuffled": np.array([p["eta2_shuffled"] for p in panels]),
            "U": np.array([p["U"] for p in panels]),
            "U_shuffled": np.array([p["U_shuffled"] for p in panels])}


def plot(data: dict, ax=None):
    """Two panels; ``ax`` may be a sequence of two axes."""
    fig, ax = common.new_axes(ax, 1, 2, figsize=(10, 4.6), sharex=True, sharey=True)
    axes = np.atleast_1d(ax)
    # both panels on the same axes: the wider of the two lines' gamma_max ranges
    gm = max(math.degrees(pn["gamma_max"]) for pn in data["panels"])
    for a, pn in zip(axes, data["panels"]):
        a.plot(np.degrees(pn["gamma_n"]), np.degrees(pn["gamma_next"]), ".", ms=1.2,
               color="C0", rasterized=True)
        a.set_xlim(-gm - 3, gm + 3)
        a.set_ylim(-gm - 3, gm + 3)
        a.set_aspect("equal")
        a.set_xlabel(r"$\gamma_n$ (degrees)")
        if a is axes[0]:
            a.set_ylabel(r"$\gamma_{n+1}$ (degrees)")
        a.set_title(f"{pn['label']}: η² = {pn['eta2']:.2f} (shuffled {pn['eta2_shuffled']:.2f}), "
                    f"regime {pn['regime']}", fontsize="small")
    if fig is not None:
        fig.suptitle(rf"Fig. 9: $\Phi$ = {data['phi']:g}, sin$\theta$ = {data['sin_theta']:g}",
                     fontsize="medium")
    return common.finish(fig, axes)


def _draw(plot, data, outdir, stem: str):
    """Both panels under the figure's title."""
    fig, axes = common.pyplot().subplots(1, 2, figsize=(10, 4.6), sharex=True, sharey=True)
    plot(data, axes)
    fig.suptitle(rf"Fig. 9: $\Phi$ = {data['phi']:g}, sin$\theta$ = {data['sin_theta']:g}",
                 fontsize="medium")
    fig.tight_layout()
    return common.save(fig, outdir, stem)


make = common.maker(data, plot, _draw, "fig09")


def measured(data: dict) -> list[str]:
    return [f"{p['label']}: {p['n']} pairs, regime {p['regime']}, v̄ = {p['mean_velocity']:.3f} "
            f"m/s; eta^2 = {p['eta2']:.3f} (shuffled pairs: {p['eta2_shuffled']:.3f}); U = "
            f"{p['U']:.3f} (shuffled: {p['U_shuffled']:.3f})"
            for p in data["panels"]]
