"""Beyond the paper (2): does v̄ converge with the timestep dt?

The paper gives no timestep; a constant-timestep Gear integrator (the paper's) needs dt to
resolve the collision time t_c.  We vary dt from t_c / 40 to t_c / 200 at Phi = 3.0 (the
paper's parameters otherwise: epsilon = 0, e_n = 0.7; at Phi = 3 the whole range is below the
largest dt the engine accepts, min(t_c/10, tau_eff/8) = t_c/37.2):

* inside region B (sin theta = 0.05): v̄ should converge, and the same from every launch;
* above theta_BC (sin theta = 0.10): the hopping motion is irregular, v̄ depends on the launch
  and, through the timing of the impacts, on dt: it does not converge.

Both the Gear integrator at constant dt and the hybrid one (dt inside contacts only; exact
free flights) are run; the hybrid's agreement with converged Gear is the number that justifies
its use for the reproduction.  v̄ is the mean of the windowed v_x after the transient
(``mean_vx``) of each launch.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "dt"
OUTPUTS = ("beyond_dt",)
TITLE = "Beyond the paper: convergence with dt"
CAPTION = ("Phi = 3.0, epsilon = 0, e_n = 0.7; sin theta = 0.05 (region B) and 0.10 (above "
           "theta_BC); dt = t_c/40 ... t_c/200; Gear and hybrid integrators; several launches.")
PAPER = ("The paper does not give its dt; it warns of constant-timestep artefacts (brake "
         "failure) at grazing, fast impacts in the jumping regime.")
CLAIMS = ()

PHI = 3.0
SIN_B, SIN_C = 0.05, 0.10
INTEGRATORS = ("gear", "hybrid")


def _scenarios(quick, runner):
    from ..scenario import Scenario

    p = common.preset(quick)
    tc = Scenario(phi=PHI).collision_time
    out = {}
    for integ in INTEGRATORS:
        for s in (SIN_B, SIN_C):
            for v in p.launches:
                for n in p.dt_divisors:
                    out[(integ, s, v, n)] = Scenario(phi=PHI, sin_theta=s, vx0=v, dt=tc / n,
                                                     integrator=integ, line_balls=p.line_balls)
    return out, tc


def plan(quick: bool = False, runner=None):
    return [(s, False) for s in _scenarios(quick, runner)[0].values()]


def data(quick: bool = False, runner=None) -> dict:
    p = common.preset(quick)
    scs, tc = _scenarios(quick, runner)
    keys = list(scs)
    with common.borrowed(runner) as r:
        rows = r.run([scs[k] for k in keys])
    v = {k: (math.nan if row["mean_vx"] is None else row["mean_vx"])
         for k, row in zip(keys, rows)}
    regime = {k: row["regime"] for k, row in zip(keys, rows)}
    steady = {k: bool(row["steady"]) and row["regime"] == "B" for k, row in zip(keys, rows)}
    n = np.array(p.dt_divisors)
    curves = {(i, s, l): np.array([v[(i, s, l, x)] for x in n])
              for i in INTEGRATORS for s in (SIN_B, SIN_C) for l in p.launches}
    regimes = {(i, s, l): [regime[(i, s, l, x)] for x in n]
               for i in INTEGRATORS for s in (SIN_B, SIN_C) for l in p.launches}
    finest = n.argmax()
    # inside B, the launches settled in B at every dt: a fast launch still braking at the end
    # of its line (summary not steady) has a v̄ that measures its braking, not the dt
    settled_B = {i: [l for l in p.launches if all(steady[(i, SIN_B, l, x)] for x in n)]
                 for i in INTEGRATORS}
    # inside B: largest relative deviation from the finest dt, per integrator, over the
    # settled launches
    dev_B = {i: float(np.nanmax([np.nanmax(np.abs(curves[(i, SIN_B, l)] /
                                                   curves[(i, SIN_B, l)][finest] - 1))
                                 for l in settled_B[i]])) if settled_B[i] else math.nan
             for i in INTEGRATORS}
    # spread over dt (per launch), and over launches at the finest dt, above BC
    span_C = {i: float(np.nanmedian([common.rel_spread(curves[(i, SIN_C, l)]) for l in p.launches]))
              for i in INTEGRATORS}
    launch_C = {i: common.rel_spread([curves[(i, SIN_C, l)][finest] for l in p.launches])
                for i in INTEGRATORS}
    launch_B = {i: common.rel_spread([curves[(i, SIN_B, l)][finest] for l in settled_B[i]])
                for i in INTEGRATORS}
    both = [l for l in settled_B["gear"] if l in settled_B["hybrid"]]
    vg = np.nanmean([curves[("gear", SIN_B, l)][finest] for l in both]) if both else math.nan
    vh = np.nanmean([curves[("hybrid", SIN_B, l)][finest] for l in both]) if both else math.nan
    return {"figure": "beyond_dt", "quick": quick, "phi": PHI, "sin_B": SIN_B, "sin_C": SIN_C,
            "divisors": n, "collision_time": tc, "launches": list(p.launches),
            "curves": curves, "regimes": regimes, "dev_B": dev_B, "span_C": span_C,
            "launch_spread_C": launch_C, "launch_spread_B": launch_B, "settled_B": settled_B,
            "hybrid_vs_gear": float(vh / vg - 1.0)}


def plot(data: dict, ax=None):
    """Two panels (inside B, above theta_BC): v̄ against t_c / dt, one line per launch, solid
    for Gear and dashed for the hybrid integrator."""
    fig, ax = common.new_axes(ax, 1, 2, figsize=(10, 4.0))
    axes = np.atleast_1d(ax)
    n = data["divisors"]
    for a, s, title in zip(axes, (data["sin_B"], data["sin_C"]),
                           ("inside region B", "above θ_BC")):
        for k, l in enumerate(data["launches"]):
            for integ, ls, mk in (("gear", "-", "o"), ("hybrid", "--", "s")):
                y = data["curves"][(integ, s, l)]
                a.plot(n, y, ls=ls, marker=mk, ms=4, color=f"C{k}",
                       label=f"{integ}, vx0 = {l:g} m/s")
        from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

        a.set_xscale("log")
        a.xaxis.set_major_locator(FixedLocator(n))
        a.xaxis.set_minor_locator(NullLocator())
        a.xaxis.set_minor_formatter(NullFormatter())
        a.set_xticklabels([str(x) for x in n])
        a.set_xlabel(r"$t_c / dt$")
        a.set_ylabel(r"$\bar v$ (m/s)")
        a.set_title(rf"$\Phi$ = {data['phi']:g}, sin$\theta$ = {s:g}: {title}", fontsize="small")
    axes[0].legend(fontsize="xx-small")
    return common.finish(fig, axes)


make = common.maker(data, plot, common.make_panels, "beyond_dt", 1, 2, figsize=(10, 4.0))


def measured(data: dict) -> list[str]:
    sb = data.get("settled_B", {})
    left = sorted({lv for lv in data["launches"] for i in INTEGRATORS
                   if sb and lv not in sb.get(i, [])})
    return [
        f"Inside B (sin theta = {data['sin_B']:g}): v̄ within {100 * data['dev_B']['gear']:.2f} % "
        f"(Gear) and {100 * data['dev_B']['hybrid']:.2f} % (hybrid) of its value at dt = t_c/"
        f"{int(max(data['divisors']))} over dt = t_c/{int(min(data['divisors']))} ... t_c/"
        f"{int(max(data['divisors']))}; launches agree to {100 * data['launch_spread_B']['gear']:.2f} %"
        + (" (the launches settled in B at every dt; left out: vx0 = "
           + ", ".join(f"{lv:g}" for lv in left) + " m/s, still braking at the end of its "
           "line, so its v̄ measures the braking, not dt)." if left else "."),
        f"Hybrid against Gear at the finest dt, inside B: {100 * data['hybrid_vs_gear']:+.2f} %.",
        f"Above theta_BC (sin theta = {data['sin_C']:g}): v̄ varies over dt by a median "
        f"{100 * data['span_C']['gear']:.1f} % per launch (Gear; hybrid "
        f"{100 * data['span_C']['hybrid']:.1f} %), and between launches by "
        f"{100 * data['launch_spread_C']['gear']:.0f} % at the finest dt.",
    ]
