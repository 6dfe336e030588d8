"""Fig. 11 of the paper: how little v̄ depends on the material, for Phi = 2.25, epsilon = 0.

(a) v̄ against theta for e_n = 0.4 (circles), 0.5 (squares), 0.6 (diamonds), 0.8 (triangles),
mu = 0.13.  (b) v̄ and the rolling speed omega-bar R against theta for mu = 0.1, 0.3, 0.5, 0.7,
1.0 at e_n = 0.7.

Trend the paper reports (sec. III.C): v̄ is nearly independent of e_n and of mu; a lower e_n
gives a slightly *higher* v̄; e_n changes the extent of region B: theta_BC moves to larger
theta as e_n decreases, while theta_AB is hardly affected; mu changes neither v̄ nor omega-bar
nor the phase boundaries; on average the ball rolls without slipping, omega-bar R ~ v̄.

Measured: relative spread (max - min)/mean of v̄ over e_n (over mu) at each inclination in
region B for all of them; the Spearman correlation of v̄ with e_n at each such inclination;
theta_AB and theta_BC for each e_n by `bumpyline.phase` at Phi = 2.25; omega-bar R / v̄ over
the region-B points of (b), beside the ratio gamma_max / sin(gamma_max) of the path length
over the line balls to the line's length (rolling over arcs: docs/model.md).

Claims checked here: 11 (v̄ hardly depends on e_n or mu), 12 (rolling without slip: the rms
slip velocity in contact against v̄), 16 (the share of the dissipated energy due to the
tangential force, over the region-B runs of both panels), 20 (mu leaves the phase
boundaries where they are, on the grid of panel (b)), 22 (theta_BC moves to larger theta as
e_n falls, towards the static angle gamma_max), 25 (lower e_n, slightly higher v̄) and 26
(theta_AB hardly affected by e_n).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from . import _common as common
from . import fig02_velocity_vs_inclination as fig02

KEY = "11"
OUTPUTS = ("fig11a", "fig11b")
TITLE = "Fig. 11: influence of e_n and mu"
CAPTION = ("Phi = 2.25, epsilon = 0; (a) e_n = 0.4, 0.5, 0.6, 0.8 (mu = 0.13); (b) mu = 0.1, 0.3, "
           "0.5, 0.7, 1.0 (e_n = 0.7), v̄ and omega-bar R.")
PAPER = ("v̄ is nearly independent of e_n and mu; lower e_n gives a slightly higher v̄; theta_BC "
         "grows as e_n decreases, theta_AB hardly changes; omega-bar R is close to v̄.")
CLAIMS = (11, 12, 16, 20, 22, 25, 26)

PHI = 2.25
E_NS = (0.4, 0.5, 0.6, 0.8)
MUS = (0.1, 0.3, 0.5, 0.7, 1.0)
#: The mu of the phase searches of claim 20 (the smallest, a middle and the largest of MUS).
MUS_PHASE = (0.1, 0.5, 1.0)
MARKERS_A = ("o", "s", "D", "^")
MARKERS_B = ("o", "s", "D", "^", "*")  # the caption's: circle, square, diamond, triangle, star


def _bases(quick, runner):
    p = common.preset(quick)
    a = {e: runner.scenario(phi=PHI, e_n=e, line_balls=p.line_balls) for e in E_NS}
    b = {m: runner.scenario(phi=PHI, mu=m, line_balls=p.line_balls) for m in MUS}
    return a, b


def plan(quick: bool = False, runner=None):
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        a, b = _bases(quick, r)
        out = []
        for base in list(a.values()) + list(b.values()):
            out += [(s, False) for s in common.curve_scenarios(base, fig02.grid(quick), p.launches)]
        return out


def phase_requests(quick: bool = False, runner=None):
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        return ([(r.scenario(e_n=e, line_balls=p.phase_line_balls), (PHI,)) for e in E_NS]
                + [(r.scenario(mu=m, line_balls=p.phase_line_balls), (PHI,)) for m in MUS_PHASE])


def common_B(curves: dict) -> np.ndarray:
    """Mask of the inclinations in region B for every curve."""
    masks = [common.in_B(c) for c in curves.values()]
    return np.logical_and.reduce(masks)


def spread_numbers(curves: dict, values) -> dict:
    """Relative spread of v̄ over the curves and its rank correlation with `values`, at each
    inclination in region B for all."""
    m = common_B(curves)
    v = np.array([c["v"] for c in curves.values()])
    spreads = [common.rel_spread(v[:, i]) for i in np.nonzero(m)[0]]
    rhos = [common.spearman(values, v[:, i]) for i in np.nonzero(m)[0]]
    first = next(iter(curves.values()))
    return {"sin_theta": first["sin_theta"][m], "spreads": np.array(spreads),
            "rhos": np.array(rhos),
            "max_spread": float(np.max(spreads)) if spreads else math.nan,
            "mean_spread": float(np.mean(spreads)) if spreads else math.nan,
            "median_rho": float(np.nanmedian(rhos)) if rhos else math.nan}


def data(quick: bool = False, runner=None) -> dict:
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        a, b = _bases(quick, r)
        grid = fig02.grid(quick)
        ca = {e: common.velocity_curve(r, base, grid, p.launches) for e, base in a.items()}
        cb = {m: common.velocity_curve(r, base, grid, p.launches) for m, base in b.items()}
        res_all = r.phase(phase_requests(quick, r), p)
    res, res_mu = res_all[:len(E_NS)], res_all[len(E_NS):]
    mu_search = {k: np.array([getattr(x[0], k) for x in res_mu])
                 for k in ("sin_theta_AB", "sin_theta_AB_err", "sin_theta_BC", "sin_theta_BC_err")}
    ab = np.array([x[0].sin_theta_AB for x in res])
    bc = np.array([x[0].sin_theta_BC for x in res])
    ab_err = np.array([x[0].sin_theta_AB_err for x in res])
    bc_err = np.array([x[0].sin_theta_BC_err for x in res])
    ratios, shares, slips = [], [], []
    for c in cb.values():
        bmask = common.in_B(c)
        ratios += list(c["omega_R"][bmask] / c["v"][bmask])
        ok = (c["regime"] == "B") & c["steady"] & bmask[:, None]
        slips += list((c["slip"] / c["mean_velocity"])[ok])
    for c in list(ca.values()) + list(cb.values()):
        ok = (c["regime"] == "B") & c["steady"] & common.in_B(c)[:, None]
        shares += list(c["tangential_share"][ok])
    gm = math.asin(1.0 / (1.0 + PHI))
    # mu and the phase boundaries: theta_AB and theta_BC on the grid of each mu's curve
    mu_ab = np.array([c["sin_AB_grid"] for c in cb.values()])
    mu_bc = np.array([c["sin_BC_grid"] for c in cb.values()])
    step = float(np.min(np.diff(grid)))
    return {"figure": "fig11", "quick": quick, "phi": PHI, "e_ns": list(E_NS), "mus": list(MUS),
            "curves_a": ca, "curves_b": cb,
            "e_n_effect": spread_numbers(ca, E_NS), "mu_effect": spread_numbers(cb, MUS),
            "sin_AB": ab, "sin_AB_err": ab_err, "sin_BC": bc, "sin_BC_err": bc_err,
            "rho_BC_e_n": common.spearman(E_NS, bc),
            "AB_rel_spread": common.rel_spread(ab),
            "omega_ratio": np.array(ratios), "geometric_ratio": gm / math.sin(gm),
            "tangential_shares": np.array(shares), "slip_ratios": np.array(slips),
            "gamma_max": gm, "sin_gamma_max": math.sin(gm),
            "mu_AB_grid": mu_ab, "mu_BC_grid": mu_bc, "grid_step": step,
            "mus_phase": list(MUS_PHASE), "mu_search": mu_search,
            "resolution": p.phase_resolution,
            "omega_effect": spread_numbers({m: dict(c, v=c["omega_R"]) for m, c in cb.items()},
                                           MUS)}


def plot(data: dict, ax=None, panel: str = "a"):
    """(a) v̄ against sin theta per e_n, one marker per launch, runaways as carets at the top
    edge, theta_AB and theta_BC of each e_n (phase searches) as ticks at the bottom edge;
    (b) v̄ (filled, solid) and omega-bar R (open, dashed) per mu in region B, with the
    caption's markers; ``ax`` may be two axes for (b): the second gets the relative deviation
    of each mu's v̄ from the mean over mu."""
    if panel == "a":
        fig, ax = common.new_axes(ax)
        top = common.curve_top([data["curves_a"][e] for e in data["e_ns"]])
        for k, e in enumerate(data["e_ns"]):
            col = common.plot_curve(ax, data["curves_a"][e], label=f"$e_n$ = {e:g}",
                                    marker=MARKERS_A[k], top=top, row=k)
            for s, m in ((data["sin_AB"][k], "|"), (data["sin_BC"][k], "|")):
                if math.isfinite(s):
                    ax.plot([s], [0.0], marker=m, ms=10, mew=1.5, color=col, clip_on=False)
        ax.set_ylim(0.0, top)
        ax.set_title(r"Fig. 11a: $\Phi$ = 2.25, $\epsilon$ = 0, varying $e_n$", fontsize="small")
        ax.set_ylabel(r"$\bar v$ (m/s)")
        ax.set_xlabel(r"sin $\theta$")
        # upper left: the curves rise from the lower left, the error bars grow to the right
        ax.legend(fontsize="x-small", loc="upper left",
                  title="one marker per launch\nticks: θ_AB, θ_BC; ^: regime C",
                  title_fontsize="xx-small")
        return common.finish(fig, ax)
    fig = None
    if ax is None:
        plt = common.pyplot()
        fig, ax = plt.subplots(2, 1, figsize=(5.6, 5.6), sharex=True,
                               gridspec_kw={"height_ratios": (2, 1)})
    axes = list(np.atleast_1d(ax))
    main = axes[0]
    curves = [data["curves_b"][m] for m in data["mus"]]
    common_b = common_B(data["curves_b"])
    vs = np.array([c["v"] for c in curves])
    n_v = np.isfinite(vs).sum(axis=0)
    mean_v = np.where(n_v > 0, np.nansum(vs, axis=0) / np.maximum(n_v, 1), np.nan)
    for k, m in enumerate(data["mus"]):
        c = data["curves_b"][m]
        b = common.in_B(c)
        mk = MARKERS_B[k % len(MARKERS_B)]
        line, = main.plot(c["sin_theta"][b], c["v"][b], marker=mk, ls="-", lw=0.9, ms=4.5,
                          label=rf"$\mu$ = {m:g}")
        col = line.get_color()
        main.plot(c["sin_theta"][b], c["omega_R"][b], marker=mk, mfc="none", ls="--",
                  lw=0.8, color=col, ms=4.5)
        if len(axes) > 1:
            sel = common_b & np.isfinite(c["v"])
            axes[1].plot(c["sin_theta"][sel], 100 * (c["v"][sel] / mean_v[sel] - 1),
                         marker=mk, ls="-", lw=0.8, ms=4, color=col)
    main.set_title(r"Fig. 11b: $\bar v$ (filled) and $\bar\omega R$ (open, dashed) in "
                   r"region B, $e_n$ = 0.7", fontsize="small")
    main.set_ylabel(r"$\bar v$, $\bar\omega R$ (m/s)")
    main.legend(fontsize="x-small", loc="lower right")
    if len(axes) > 1:
        axes[1].axhline(0.0, color="0.5", lw=0.6)
        axes[1].set_ylabel(r"$\bar v$ / mean over $\mu$ - 1 (%)", fontsize="small")
        axes[1].set_xlabel(r"sin $\theta$")
    else:
        main.set_xlabel(r"sin $\theta$")
    if fig is not None:
        fig.tight_layout()
    return axes


def _draw(plot, data, outdir, stem: str):
    """Fig. 11a alone (STEM a) and Fig. 11b over its second panel (STEM b)."""
    paths = common.make_single(functools.partial(plot, panel="a"), data, outdir, stem + "a")
    return paths + common.make_panels(functools.partial(plot, panel="b"), data, outdir,
                                      stem + "b", 2, 1, figsize=(5.6, 5.6), sharex=True,
                                      gridspec_kw={"height_ratios": (2, 1)})


make = common.maker(data, plot, _draw, "fig11")


def _deg(s):
    return math.degrees(math.asin(s)) if math.isfinite(s) else math.nan


def measured(data: dict) -> list[str]:
    ea, mb = data["e_n_effect"], data["mu_effect"]
    r = data["omega_ratio"]
    sh = data["tangential_shares"]
    return [
        f"(a) spread of v̄ over e_n at {len(ea['spreads'])} common B inclinations: mean "
        f"{100 * ea['mean_spread']:.1f} %, max {100 * ea['max_spread']:.1f} %; median Spearman "
        f"rho(e_n, v̄) = {ea['median_rho']:.2f} (negative: lower e_n, higher v̄).",
        "(a) theta_AB / theta_BC for e_n = " + ", ".join(
            f"{e:g}: {_deg(a):.2f}° / {_deg(b):.2f}°"
            for e, a, b in zip(data["e_ns"], data["sin_AB"], data["sin_BC"]))
        + f"; Spearman rho(e_n, theta_BC) = {data['rho_BC_e_n']:.2f}; relative spread of "
          f"sin theta_AB {100 * data['AB_rel_spread']:.0f} %.",
        f"(b) spread of v̄ over mu at {len(mb['spreads'])} common B inclinations: mean "
        f"{100 * mb['mean_spread']:.1f} %, max {100 * mb['max_spread']:.1f} %.",
        f"(b) omega-bar R / v̄ over the B points: mean {np.mean(r):.3f} (min {np.min(r):.3f}, "
        f"max {np.max(r):.3f}); rolling over arcs would give gamma_max/sin(gamma_max) = "
        f"{data['geometric_ratio']:.3f}." if len(r) else "(b) no B points",
        f"tangential share of the dissipated energy over {len(sh)} steady B runs: median "
        f"{100 * np.median(sh):.1f} %, range {100 * np.min(sh):.1f}-{100 * np.max(sh):.1f} %."
        if len(sh) else "no steady B runs",
        f"(b) rms slip velocity in contact / v̄ over {len(data['slip_ratios'])} settled B runs: "
        f"median {100 * np.median(data['slip_ratios']):.1f} %, largest "
        f"{100 * np.max(data['slip_ratios']):.1f} %." if len(data["slip_ratios"]) else
        "(b) no settled B runs",
        "(b) grid theta_AB / theta_BC (sin theta, step "
        f"{data['grid_step']:g}) for mu = " + ", ".join(
            f"{m:g}: {a:.3g} / {b:.3g}" for m, a, b in zip(data["mus"], data["mu_AB_grid"],
                                                        data["mu_BC_grid"])) + ".",
        f"(a) theta_BC against gamma_max = {math.degrees(data['gamma_max']):.2f}° (sin "
        f"{data['sin_gamma_max']:.3f}): " + ", ".join(
            f"e_n {e:g}: {_deg(b):.2f}°" for e, b in zip(data["e_ns"], data["sin_BC"])) + ".",
    ]
