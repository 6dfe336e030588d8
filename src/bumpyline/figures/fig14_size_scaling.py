"""Fig. 14 of the paper: v̄ scales with sqrt(r) at fixed Phi and epsilon.

Paper's parameters: r = 0.5 mm (diamonds), 1.25 mm (triangles), 5 mm (circles), Phi and
epsilon fixed (we take Phi = 2.25, epsilon = 0, e_n = 0.7, mu = 0.13, k_n and gamma_s as
printed, as the paper does: "throughout our simulations").

Trend the paper reports (sec. IV): from the theory, (R+r) gamma_dot ~ sqrt(r (Phi+1)) at fixed
geometry, so v̄ should scale with sqrt(r); the simulations show it.

Left: v̄ against sin theta; right: v̄ / sqrt(r / 5 mm), which collapses onto one curve if the
scaling holds.  The launch velocities are scaled by sqrt(r / 5 mm) too.  Note the cost: at
r = 0.5 mm the tangential damping sets dt = tau_eff / 10 ~ 7 ns, so these runs are shorter
(`Preset.small_r_line_balls`), use every other launch velocity of the preset (in quick mode
its middle one alone), and start at
sin theta = 0.05 in quick mode, 0.04 in full (near theta_AB the long rolling contacts take
10^8 steps and more), with max_time from a slowest v̄ of V_MIN sqrt(r / 5 mm).  Measured: the relative spread of v̄ / sqrt(r) over the
three radii at each inclination in region B for all.  Claim checked here: 15.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "14"
OUTPUTS = ("fig14",)
TITLE = "Fig. 14: sqrt(r) scaling"
CAPTION = "r = 0.5, 1.25, 5 mm at fixed Phi (2.25) and epsilon (0)."
PAPER = "v̄ scales with sqrt(r) at fixed Phi and epsilon (v̄/sqrt(r) collapses)."
CLAIMS = (15,)

PHI = 2.25
RADII = (0.5e-3, 1.25e-3, 5e-3)
R_REF = 5e-3
MARKERS_R = ("D", "^", "o")


#: Slowest mean velocity a run at r = 5 mm is given time for, m/s (v0 ~ 3 cm/s at theta_AB);
#: scaled by sqrt(r / 5 mm), it sets max_time (a trapped ball that keeps chattering is never
#: declared at rest and would otherwise run for the default 300 s at dt ~ 13 ns).
V_MIN = 0.01


def _grid(quick):
    return common.frange(0.05, 0.09, 0.01) if quick else common.frange(0.04, 0.09, 0.005)


def _launches(quick):
    p = common.preset(quick)
    # quick: the middle launch alone (0.3 m/s x sqrt(r / 5 mm), near the steady v̄): the
    # slowest launch takes longest to speed up, at r = 0.5 mm most of the figure's cost
    return p.launches[1:2] if quick else p.launches[::2]


def _bases(quick, runner):
    p = common.preset(quick)
    out = {}
    for r in RADII:
        n = p.small_r_line_balls if r < 1e-3 else p.line_balls
        pitch = 2.0 * r
        max_time = min(300.0, n * pitch / (V_MIN * _scaled(r)))
        out[r] = runner.scenario(phi=PHI, r=r, line_balls=n, max_time=max_time)
    return out


def _scaled(r):
    return math.sqrt(r / R_REF)


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as rr:
        out = []
        for r, base in _bases(quick, rr).items():
            out += [(s, False) for s in common.curve_scenarios(
                base, _grid(quick), [v * _scaled(r) for v in _launches(quick)])]
        return out


def data(quick: bool = False, runner=None) -> dict:
    with common.borrowed(runner) as rr:
        curves = {r: common.velocity_curve(rr, base, _grid(quick),
                                      [v * _scaled(r) for v in _launches(quick)])
                  for r, base in _bases(quick, rr).items()}
    m = np.logical_and.reduce([common.in_B(c) for c in curves.values()])
    scaled = np.array([c["v"] / _scaled(r) for r, c in curves.items()])
    spreads = np.array([common.rel_spread(scaled[:, i]) for i in np.nonzero(m)[0]])
    return {"figure": "fig14", "quick": quick, "phi": PHI, "radii": list(RADII),
            "curves": curves, "sin_common": curves[RADII[0]]["sin_theta"][m],
            "spreads": spreads,
            "max_spread": float(np.max(spreads)) if len(spreads) else math.nan,
            "mean_spread": float(np.mean(spreads)) if len(spreads) else math.nan}


def plot(data: dict, ax=None):
    """Two panels: v̄ and v̄ / sqrt(r / 5 mm) against sin theta; ``ax`` may be two axes."""
    fig, ax = common.new_axes(ax, 1, 2, figsize=(10, 4.0))
    axes = np.atleast_1d(ax)
    for k, r in enumerate(data["radii"]):
        c = data["curves"][r]
        lab = f"r = {1e3 * r:g} mm"
        common.plot_curve(axes[0], c, label=lab, marker=MARKERS_R[k])
        if len(axes) > 1:
            common.plot_curve(axes[1], c, label=lab, marker=MARKERS_R[k], scale=1.0 / _scaled(r))
    axes[0].set_ylabel(r"$\bar v$ (m/s)")
    axes[0].set_title(rf"Fig. 14: $\Phi$ = {data['phi']:g}, $\epsilon$ = 0", fontsize="medium")
    if len(axes) > 1:
        axes[1].set_ylabel(r"$\bar v\,/\sqrt{r / 5\,\mathrm{mm}}$ (m/s)")
        axes[1].set_title(r"scaled by $\sqrt{r}$: one curve", fontsize="medium")
    for a in axes:
        a.set_xlabel(r"sin $\theta$")
        a.legend(fontsize="small")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "fig14", 1, 2, figsize=(10, 4.0))


def measured(data: dict) -> list[str]:
    return [f"relative spread of v̄/sqrt(r) over r = 0.5, 1.25, 5 mm at {len(data['spreads'])} "
            f"common B inclinations: median {100 * float(np.median(data['spreads'])):.2f} %, "
            f"mean {100 * data['mean_spread']:.2f} %, max {100 * data['max_spread']:.2f} %."
            if len(data["spreads"]) else "no inclination in region B for every r."]
