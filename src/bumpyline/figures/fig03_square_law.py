"""Fig. 3 of the paper: the square law (v̄ - v0(Phi))^2 against sin theta, eq. (1).

(a) The parameters of Fig. 2: Phi = 1.5, 2.0, 2.5, 3.0, epsilon = 0.  (b) Phi = 2.25 with
the balls of the line regularly spaced, epsilon = 0 (stars), 0.1 (triangles), 0.2 (circles),
and a disordered line with epsilon_max = 0.2 (squares).  e_n = 0.7, mu = 0.13.

Trend the paper reports (sec. III.A): in region B, v̄ = v0(Phi) + f(Phi) sqrt(sin theta -
sin theta_AB(Phi)) (eq. (1)), so (v̄ - v0)^2 is linear in sin theta; v0 is "typically of the
order of 4 cm/s" and depends slightly on Phi; the error bars are the variance of the windowed
velocities averaged over runs with different launch velocities.  In (b), the disordered line
with epsilon_max = 0.2 is approximated by the regular line with epsilon = 0.1 (its mean
spacing); theta_BC depends on Phi and on the arrangement, the largest v̄ only on Phi.

Here eq. (1) is fitted (scipy.optimize.curve_fit, weighted by the error bars; v0, f and
sin theta_AB free) to the region-B points of each curve; error bars combine the spread of the
windowed v_x and the spread over launch velocities (and, for the disordered line, over
seeds); in (v̄ - v0)^2 they are propagated as 2 |v̄ - v0| sigma.  The straight lines are
f^2 (sin theta - sin theta_AB).

Claims checked here: 2 (v0 about 4 cm/s), 4 (disordered epsilon_max = 0.2 ~ regular
epsilon = 0.1), 19 (the largest v̄ in region B depends only on Phi, not on the spacing) and
21 (eq. (1) describes region B for epsilon > 0 and the disordered line too).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from . import _common as common
from . import fig02_velocity_vs_inclination as fig02

KEY = "3"
OUTPUTS = ("fig03a", "fig03b")
TITLE = "Fig. 3: the square law of eq. (1)"
CAPTION = ("(a) as Fig. 2: Phi = 1.5, 2.0, 2.5, 3.0, epsilon = 0; (b) Phi = 2.25: epsilon = 0, "
           "0.1, 0.2 and disordered epsilon_max = 0.2; e_n = 0.7.")
PAPER = ("(v̄ - v0)^2 is linear in sin theta in region B (eq. (1)); v0 ~ 4 cm/s; the disordered "
         "line (epsilon_max = 0.2) moves like the regular line with epsilon = 0.1.")
CLAIMS = (2, 4, 19, 21)

PHI_B = 2.25
SPACINGS = (("ε = 0", {"epsilon": 0.0}), ("ε = 0.1", {"epsilon": 0.1}),
            ("ε = 0.2", {"epsilon": 0.2}), ("disordered ε_max = 0.2", {"epsilon_max": 0.2}))
MARKERS_B = ("*", "^", "o", "s")


def _bases_b(quick, runner):
    p = common.preset(quick)
    out = {}
    for label, kw in SPACINGS:
        # disordered: several seeds, and longer lines (on a short one the line's own variation
        # can pass the engine's drift test for an acceleration)
        dis = "epsilon_max" in kw
        seeds = p.seeds if dis else (0,)
        n = max(p.line_balls, 300) if dis else p.line_balls
        out[label] = [runner.scenario(phi=PHI_B, line_balls=n, seed=sd, **kw) for sd in seeds]
    return out


def plan(quick: bool = False, runner=None):
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        out = fig02.plan(quick, r)
        for bases in _bases_b(quick, r).values():
            for base in bases:
                out += [(s, False)
                        for s in common.curve_scenarios(base, fig02.grid(quick), p.launches)]
        return out


def compare_curves(a: dict, b: dict) -> float:
    """Mean relative difference |v̄_a - v̄_b| / v̄_b over the inclinations in region B of both
    (NaN if none)."""
    both = common.in_B(a) & common.in_B(b)
    if not both.any():
        return math.nan
    return float(np.mean(np.abs(a["v"][both] - b["v"][both]) / b["v"][both]))


def plateau_velocity(curve: dict) -> float:
    """The v̄ of the flying plateau of one velocity curve (`_common.velocity_curve`): the
    median v̄ of the launches settled in regime B at the grid's plateau inclinations above
    theta_BC (region C of the grid); NaN if none settled there."""
    sel = (curve["region"] == "C") & curve["plateau"]
    ok = (curve["regime"] == "B") & curve["steady"] & np.isfinite(curve["mean_velocity"])
    v = curve["mean_velocity"][sel][ok[sel]]
    return float(np.median(v)) if len(v) else math.nan


def data(quick: bool = False, runner=None) -> dict:
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        d2 = fig02.data(quick, r)
        curves_a = d2["curves"]
        fits_a = {phi: common.fit_eq1(c) for phi, c in curves_a.items()}
        curves_b, fits_b = {}, {}
        for label, bases in _bases_b(quick, r).items():
            cs = [common.velocity_curve(r, base, fig02.grid(quick), p.launches) for base in bases]
            curves_b[label] = common.combine_curves(cs)
            fits_b[label] = common.fit_eq1(curves_b[label])
    dis, e1 = curves_b["disordered ε_max = 0.2"], curves_b["ε = 0.1"]
    e0, e2 = curves_b["ε = 0"], curves_b["ε = 0.2"]
    return {
        "figure": "fig03", "quick": quick, "phis": list(fig02.PHIS), "curves_a": curves_a,
        "fits_a": fits_a, "curves_b": curves_b, "fits_b": fits_b,
        "v0_values": np.array([fits_a[phi]["v0"] for phi in fig02.PHIS]),
        "v0_errors": np.array([fits_a[phi]["v0_err"] for phi in fig02.PHIS]),
        "dis_vs_eps01": compare_curves(dis, e1),
        "dis_vs_eps0": compare_curves(dis, e0),
        "dis_vs_eps02": compare_curves(dis, e2),
        "seeds": list(p.seeds),
        "max_v_b": {k: float(np.nanmax(c["v"][common.in_B(c)])) if common.in_B(c).any()
                    else math.nan
                    for k, c in curves_b.items()},
        # claim 19: the plateau value above theta_BC (where v̄ "remains roughly constant")
        "plateau_v_b": {k: plateau_velocity(c) for k, c in curves_b.items()},
        # claim 21: how well eq. (1) describes each curve of (b), rms residual / mean v̄
        "fit_rel_rms_b": {k: (fits_b[k]["rms"] / float(np.nanmean(c["v"][common.in_B(c)]))
                              if fits_b[k]["n"] >= 4 and math.isfinite(fits_b[k]["rms"])
                              else math.nan) for k, c in curves_b.items()},
        "fit_rel_rms_a": {phi: (fits_a[phi]["rms"] / float(np.nanmean(c["v"][common.in_B(c)]))
                                if fits_a[phi]["n"] >= 4 and math.isfinite(fits_a[phi]["rms"])
                                else math.nan) for phi, c in curves_a.items()},
    }


def _square_panel(ax, curves, fits, labels, markers):
    for (key, label), m in zip(labels, markers):
        c, fit = curves[key], fits[key]
        b = common.in_B(c)
        if not b.any() or not math.isfinite(fit["v0"]):
            continue
        s = c["sin_theta"][b]
        dv = c["v"][b] - fit["v0"]
        err = 2.0 * np.abs(dv) * c["v_err"][b]
        line = ax.errorbar(s, dv**2 * 1e4, yerr=err * 1e4, marker=m, ls="none", ms=4,
                           capsize=2, label=label + f" (v0 = {100 * fit['v0']:.1f} cm/s)")
        xs = np.linspace(fit["sin_AB"], s.max(), 50)
        ax.plot(xs, fit["f"] ** 2 * (xs - fit["sin_AB"]) * 1e4, lw=0.9,
                color=line[0].get_color())
    ax.set_xlabel(r"sin $\theta$")
    ax.set_ylabel(r"$(\bar v - v_0)^2$ (cm$^2$/s$^2$)")
    ax.legend(fontsize="x-small")


def plot(data: dict, ax=None, panel: str = "a"):
    """Panel (a): Phi = 1.5 ... 3.0; panel (b): the spacings at Phi = 2.25.  Region-B points
    and the fitted line f^2 (sin theta - sin theta_AB) of eq. (1)."""
    fig, ax = common.new_axes(ax)
    if panel == "a":
        _square_panel(ax, data["curves_a"], data["fits_a"],
                      [(phi, rf"$\Phi$ = {phi:g}") for phi in data["phis"]], common.MARKERS)
        ax.set_title(r"Fig. 3a: $\epsilon$ = 0", fontsize="medium")
    else:
        keys = [k for k, _ in SPACINGS]
        _square_panel(ax, data["curves_b"], data["fits_b"], [(k, k) for k in keys], MARKERS_B)
        ax.set_title(rf"Fig. 3b: $\Phi$ = {PHI_B:g}, spacings", fontsize="medium")
    return common.finish(fig, ax)


def plot_velocity_b(data: dict, ax=None):
    """v̄ itself against sin theta for the spacings of panel (b) (an extra view)."""
    fig, ax = common.new_axes(ax)
    top = common.curve_top([data["curves_b"][k] for k, _ in SPACINGS])
    for row, ((k, _), m) in enumerate(zip(SPACINGS, MARKERS_B)):
        common.plot_curve(ax, data["curves_b"][k], label=k, marker=m, top=top, row=row)
    ax.set_ylim(0.0, top)
    ax.set_xlabel(r"sin $\theta$")
    ax.set_ylabel(r"$\bar v$ (m/s)")
    ax.legend(fontsize="x-small")
    return common.finish(fig, ax)


def _draw(plot, data, outdir, stem: str):
    """Fig. 3a alone (STEM a) and Fig. 3b beside the runs' v̄ (STEM b)."""
    paths = common.make_single(functools.partial(plot, panel="a"), data, outdir, stem + "a")
    return paths + common.make_panels(_plot_b, data, outdir, stem + "b", 1, 2, figsize=(10, 4.0))


make = common.maker(data, plot, _draw, "fig03")


def _plot_b(data: dict, axes) -> None:
    """Fig. 3b on ``axes[0]`` and, beside it, v̄ of the same runs."""
    plot(data, axes[0], panel="b")
    plot_velocity_b(data, axes[1])
    axes[1].set_title(r"$\bar v$ of the same runs", fontsize="medium")


def measured(data: dict) -> list[str]:
    lines = []
    for phi in data["phis"]:
        f = data["fits_a"][phi]
        lines.append(f"(a) Phi = {phi:g}: v0 = {100 * f['v0']:.2f} ± {100 * f['v0_err']:.2f} cm/s, "
                     f"f = {f['f']:.3f} m/s, sin theta_AB = {f['sin_AB']:.4f} ± "
                     f"{f['sin_AB_err']:.4f} ({f['n']} points, rms {1000 * f['rms']:.2g} mm/s)")
    for k, _ in SPACINGS:
        f = data["fits_b"][k]
        c = data["curves_b"][k]
        lines.append(f"(b) {k}: v0 = {100 * f['v0']:.2f} cm/s, sin theta_AB (fit) = "
                     f"{f['sin_AB']:.4f}, grid theta_BC at sin = {c['sin_BC_grid']:.3g}, largest "
                     f"v̄ in B {data['max_v_b'][k]:.3f} m/s, plateau v̄ "
                     f"{data['plateau_v_b'][k]:.3f} m/s")
    lines.append("eq. (1) rms residual / mean v̄: (a) " + ", ".join(
        f"Phi {phi:g}: {100 * x:.1f} %" for phi, x in data["fit_rel_rms_a"].items())
        + "; (b) " + ", ".join(f"{k}: {100 * x:.1f} %" for k, x in data["fit_rel_rms_b"].items())
        + ".")
    lines.append(f"(b) mean |v̄_disordered - v̄_ε|/v̄_ε over common B points: ε = 0.1: "
                 f"{100 * data['dis_vs_eps01']:.1f} %, ε = 0: {100 * data['dis_vs_eps0']:.1f} %, "
                 f"ε = 0.2: {100 * data['dis_vs_eps02']:.1f} % (seeds {data['seeds']}).")
    return lines
