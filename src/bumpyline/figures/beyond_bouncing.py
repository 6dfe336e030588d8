"""Beyond the paper: does a bouncing ball reach a steady state?

The paper stopped its runs in regime C at 50 m/s and left open whether the ball's speed
saturates (sec. V).  Two answers are shown side by side.

The soft model (`bumpyline.dynamics.bouncing`): the ball followed above theta_BC with the
runaway stop lifted, for up to 1e5 line balls (1 km of line), at Phi = 2.25 and 2.5,
e_n = 0.5 (epsilon = 0, mu = 0.13, launch v_x0 = 0.3 m/s on top of line ball 0, Gear at the
derived timestep), each run repeated with the timestep halved and with k_n x 10: v_x against
distance, the verdict of the saturation criterion (`dynamics.saturation`: the rise of v_x over
the last half against its error), and the scaling of the speed reached with sin theta.  These
runs are Gear's, as the study was first made (short contacts are sub-stepped in Gear and the
hybrid alike since model version 7: docs/model.md, "Short contacts").  At the paper's k_n the
soft ball at these speeds skims the line balls' tops rather than bouncing: it is not the
rigid limit (docs/event.md, "The rigid limit").

The rigid ball (`bumpyline.dynamics.event_bouncing`; docs/dynamics.md, "The bouncing regime,
event-driven"): the event-driven integrator's instantaneous collisions at sin theta = 0.25,
launched at 20 m/s, several launches per (Phi, e_n); the verdict of its steady-state criterion
(`dynamics.steady_state`: the launches' mean rise of v_x over the last half of the common
distance within t(0.975, N - 1) standard errors of zero), the v(x) law of least AIC, and the
largest Lyapunov exponent per impact of the impact map with its dependence on the speed.
The quick preset is one point, three launches of 5 km (its numbers are not converged in the
run length; the docs' study runs 100 km); the full preset is the docs' six points, six launches
of 100 km each (`benchmarks/results/event_bouncing.txt`).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from . import _common as common

KEY = "bouncing"
OUTPUTS = ("beyond_bouncing",)
TITLE = "Beyond the paper: the bouncing regime, with the runaway stop lifted"
CAPTION = ("v_x against distance above theta_BC (Phi = 2.25 and 2.5, e_n = 0.5, epsilon = 0, "
           "mu = 0.13, the soft model with Gear), each run also with dt / 2 and k_n x 10; the "
           "speed reached against sin theta; and (last panel) the rigid ball of the "
           "event-driven integrator at sin theta = 0.25 (launch 20 m/s): the launch-mean v_x "
           "against distance with its standard error over the launches.")
PAPER = ("The paper stops its runs in regime C at 50 m/s and does not say whether the speed "
         "saturates (sec. V).")
CLAIMS = ()

PHIS = (2.25, 2.5)
E_N = 0.5
SIN_THETAS = (0.25, 0.3, 0.35, 0.4)
INTEGRATOR = "gear"
#: The event-driven study (docs/dynamics.md, "The bouncing regime, event-driven"): its
#: inclination and launch speed (m/s), the CLI's `bumpyline dynamics impacts` defaults.
EVENT_SIN_THETA = 0.25
EVENT_VX0 = 20.0
#: Its points (phi, e_n): the docs' six; the quick preset takes the second.
EVENT_POINTS = ((2.25, 0.3), (2.25, 0.5), (2.25, 0.7), (2.25, 0.9), (2.0, 0.5), (3.0, 0.5))


def _settings(quick: bool) -> dict:
    if quick:
        # the event study: one point, 3 launches of 5 km, the exponent from 2 x 60 impacts at
        # one FD step (3-8 s at load 3 once its loop is compiled; not kept in the store)
        return {"phis": PHIS[:1], "sin_thetas": SIN_THETAS[:2], "line_balls": 5000,
                "checks": ("dt/2",),
                "event": {"points": EVENT_POINTS[1:2], "launches": 3, "line_balls": 500_000,
                          "lyapunov_launches": 2, "lyapunov_impacts": 60,
                          "fd_steps": (1e-8,), "seeds": (0,)}}
    # the event study as in docs/dynamics.md (6-7 minutes at load 3-4.5)
    return {"phis": PHIS, "sin_thetas": SIN_THETAS, "line_balls": 100_000,
            "checks": ("dt/2", "k_n x10"),
            "event": {"points": EVENT_POINTS, "launches": 6, "line_balls": 10**7,
                      "lyapunov_launches": 3, "lyapunov_impacts": 200,
                      "fd_steps": (1e-7, 1e-8, 1e-9, 1e-10), "seeds": (0, 1, 2)}}


def _base(r, phi):
    return r.scenario(phi=phi, e_n=E_N, integrator=INTEGRATOR)


def plan(quick: bool = False, runner=None):
    """No prefetch: `bouncing` runs its own scenarios through the Runner's store."""
    return []


def data(quick: bool = False, runner=None) -> dict:
    from .. import dynamics

    st = _settings(quick)
    studies = {}
    with common.borrowed(runner) as r:
        for phi in st["phis"]:
            studies[phi] = dynamics.bouncing(_base(r, phi), st["sin_thetas"],
                                             line_balls=st["line_balls"], checks=st["checks"],
                                             store=r.store, workers=r.workers,
                                             progress=r.progress)
        base = r.scenario(sin_theta=EVENT_SIN_THETA, vx0=EVENT_VX0, integrator="event")
        tell = (lambda m: print(f"bouncing, event-driven: {m}", file=sys.stderr)) \
            if r.progress else None
        event = dynamics.event_bouncing(base, **st["event"], progress=tell).to_dict()
    event["base"]["g"] = base.g
    return {"figure": "beyond_bouncing", "quick": quick, "line_balls": st["line_balls"],
            "studies": studies, "event": event}


def plot(data: dict, ax=None):
    plt = common.pyplot()
    phis = list(data["studies"])
    n = len(phis) + 2
    if ax is None:
        fig, axes = plt.subplots(1, n, figsize=(5 * n, 3.8), squeeze=False)
        axes = list(axes.ravel())
    else:
        axes = list(np.atleast_1d(ax))
        fig = axes[0].figure
    for a, phi in zip(axes, phis):
        data["studies"][phi].plot(a)
    a = axes[len(phis)]
    for k, phi in enumerate(phis):
        b = data["studies"][phi]
        v = [row[0]["end_speed"] for row in b.saturation]
        a.loglog(b.sin_theta, v, "o-", color=f"C{k}",
                 label=f"Φ = {phi:g}: soft ball, v_x at the end")
        a.loglog(b.sin_theta, np.sqrt(2 * 9.81 * np.asarray(b.sin_theta)
                                      * np.asarray([row[0]["distance"] for row in b.saturation])),
                 ":", color=f"C{k}", lw=0.8, label=f"Φ = {phi:g}: free slide")
    a.set_xlabel("sin θ")
    a.set_ylabel("v_x (m/s)")
    a.set_title("soft ball (the paper's model)", fontsize=9)
    a.legend(fontsize=7)
    _plot_event(data.get("event"), axes[-1])
    fig.tight_layout()
    return axes


def _plot_event(event, a) -> None:
    """The event-driven study's launch-mean v_x against distance, one curve per point."""
    if not event:
        a.set_visible(False)
        return
    for i, p in enumerate(event["points"]):
        x, v, e = (np.asarray(q, dtype=float) for q in p["profile"])
        a.errorbar(x / 1000, v, e, color=f"C{i}", lw=1, capsize=2,
                   label=f"Φ = {p['phi']:g}, e_n = {p['e_n']:g}")
    a.set_xlabel("distance down the line (km)")
    a.set_ylabel("launch-mean v_x (m/s)")
    a.set_title(f"rigid ball (event-driven), sin θ = {event['base']['sin_theta']:g}",
                fontsize=9)
    a.legend(fontsize=7)


make = common.maker(data, plot, common.make_own, "beyond_bouncing")


def measured(data: dict) -> list[str]:
    lines = []
    for phi, b in data["studies"].items():
        for i, x in enumerate(b.sin_theta):
            parts = []
            for j, c in enumerate(b.checks):
                s = b.saturation[i][j]
                parts.append(f"{c}: " + (f"saturates at {s['speed']:.3g} m/s" if s["saturated"]
                                         else f"does not saturate up to {s['end_speed']:.3g} m/s")
                             + f" (rise over the last half {s['rise']:+.3g} +- "
                             f"{s['rise_error']:.2g} m/s; d(v_x^2/2)/dx over the four "
                             "quarters " + "/".join(f"{g:.2f}" for g in s["gain_by_quarter"])
                             + f" of g sin theta; {s['distance']:.0f} m)")
            lines.append(f"Phi = {phi:g}, e_n = {b.base.e_n:g}, sin theta = {x:g}: "
                         + "; ".join(parts) + ".")
        law = b.law
        if math.isfinite(law["A"]):
            lines.append(f"Phi = {phi:g}: {law['kind']} v_x = {law['A']:.3g} (sin theta)^"
                         f"{law['b']:.2f} m/s ({law['points']} points, rms log residual "
                         f"{law['rms']:.2g}).")
    if data.get("event"):
        lines += event_measured(data["event"])
    return lines


def _fd_scan_text(scan: dict[float, float]) -> str:
    """The exponent at each finite-difference step, and the spread of the steps at most
    `IMPACT_FD_STEP` (larger ones leave the map's linear range: docs/dynamics.md, "The
    bouncing regime, event-driven")."""
    from ..dynamics import IMPACT_FD_STEP

    each = ", ".join(f"{v:.3g} at {h:.0e}" for h, v in sorted(scan.items(), reverse=True))
    small = [v for h, v in scan.items() if h <= IMPACT_FD_STEP]
    if len(small) < 2:
        return f"FD step scanned: {each}"
    spread = (max(small) - min(small)) / abs(np.mean(small))
    return (f"FD step scanned: {each}; the steps <= {IMPACT_FD_STEP:.0e} agree to "
            f"{100 * spread:.2g} %")


def _law_text(name: str, params, g_sin: float) -> str:
    """One v(x) law of `fit_speed_laws` with its fitted parameters, in words."""
    if params is None or any(v is None for v in params):
        return f"{name} (no fit)"
    if name == "sqrt":
        return (f"v_x^2 = c0 + c1 x, c1 = {params[1]:.3g} m/s^2 = {params[1] / (2 * g_sin):.3g} "
                "x 2 g sin theta (that fraction of gravity's work kept as kinetic energy)")
    if name == "power":
        return f"v_x = {params[0]:.3g} x^{params[1]:.3f} (x in m)"
    if name == "linear":
        return f"v_x = {params[0]:.4g} + {params[1]:.3g} x"
    if name == "constant":
        return f"v_x = {params[0]:.4g} m/s"
    if name == "saturating":
        return (f"v_x = {params[0]:.4g} - {params[1]:.3g} exp(-x / {params[2]:.3g} m): "
                f"saturating at {params[0]:.4g} m/s")
    return name


def event_measured(event: dict) -> list[str]:
    """The report's lines on the event-driven study (`dynamics.event_bouncing(...).to_dict()`
    with ``base["g"]``): the verdict of its steady-state criterion, the v(x) law of least AIC
    and the Lyapunov exponent per impact with its speed dependence, each from `event`."""
    base, pts = event["base"], event["points"]
    g_sin = base["g"] * base["sin_theta"]
    km = min(p["steady"]["distance"] for p in pts) / 1000.0
    verdicts = [p["steady"]["verdict"] for p in pts]
    counts = ", ".join(f"{verdicts.count(v)} of {len(pts)} {v}"
                       for v in ("steady", "growing", "slowing") if v in verdicts)
    never = "the ball reaches no steady state at any point" if "steady" not in verdicts else \
        "a steady state at some point"
    lines = [f"Rigid ball (event-driven integrator, instantaneous collisions; sin theta = "
             f"{base['sin_theta']:g}, mu = {base['mu']:g}, launch v_x0 = {base['vx0']:g} m/s, "
             f"{event['launches']} launches per point of {event['line_balls']} line balls "
             f"({km:.3g} km reached by all), "
             f"runaway stop lifted). Steady-state criterion (`dynamics.steady_state`, fixed "
             "before the runs): steady when the launches' mean rise of v_x over the last half "
             "of their common distance is within t(0.975, N - 1) standard errors of zero. "
             f"Verdict over {km:.3g} km: {counts}, so {never} (a verdict for that run length)."]
    lams = []
    for p in pts:
        st, laws, ly = p["steady"], p["laws"], p["lyapunov"]
        best = laws["best"]
        others = ", ".join(f"{n} {laws[n]['delta_aic']:.3g}" for n in
                           ("constant", "linear", "sqrt", "power", "saturating")
                           if n != best and laws[n]["delta_aic"] is not None)
        text = (f"Phi = {p['phi']:g}, e_n = {p['e_n']:g}: {st['verdict']} (rise over the last "
                f"half {st['rise']:+.3g} +- {st['rise_error']:.2g} m/s against t = "
                f"{st['t_crit']:.3g} errors; mean v_x there {st['speed']:.4g} m/s); best v(x) "
                f"law by AIC {best}: {_law_text(best, laws[best]['params'], g_sin)} (delta AIC "
                f"of the others: {others})")
        if ly.get("lambda") is not None:
            lams.append(ly["lambda"])
            slope = (ly.get("log_speed_fit") or {}).get("slope")
            scan = {float(h): v for h, v in ly["fd_scan"].items() if v is not None}
            text += (f"; largest Lyapunov exponent {ly['lambda']:.3g} +- "
                     f"{ly['lambda_error']:.2g} per impact ("
                     + ("positive: chaotic" if ly["lambda"] > 0 else "not positive")
                     + f"; {len(ly['per_launch'])} map launches of up to "
                     f"{event['lyapunov_impacts']} impacts, co-moving variables; "
                     + (_fd_scan_text(scan) if len(scan) > 1 else "FD step not scanned")
                     + ")")
            if slope is not None:
                text += (", its per-impact log stretch " + ("growing" if slope > 0 else
                                                            "falling")
                         + f" with the speed: d lambda / d ln v = {slope:.3g}")
        else:
            text += "; no Lyapunov exponent (the map runs ended too early)"
        lines.append(text + f"; {p['impacts_per_km']:.3g} impacts/km, "
                     f"{p['soft_contacts']} soft contacts.")
    if len(lams) > 1:
        lines.append(f"Lyapunov exponent per impact over the {len(lams)} points: "
                     f"{min(lams):.3g} to {max(lams):.3g}"
                     + (", positive at every point." if min(lams) > 0 else "."))
    return lines
