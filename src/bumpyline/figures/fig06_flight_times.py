"""Fig. 6 of the paper: the time of flight after an impact against that impact's angle.

Paper's parameters: as Fig. 5 (Phi = 4, sin theta = 0.05, epsilon = 0, e_n = 0.7).

Trend the paper reports (sec. III.B): flight times and the preceding impact angles are as
strongly correlated as the impact velocities (Fig. 5); the typical flights correspond to
distances below 3 mm, less than the radius of a line ball, so the ball bounces on every line
ball several times.

The flight after impact n is the engine's ``flight_time`` of impact n + 1 (the time since the
ball last touched no line ball); pairs with no flight between (another contact still on) are
left out.  Distances are flight time x v̄.  Claim checked here: 6 (95th percentile of the
flight distance against 3 mm; impacts per line ball and the share of line balls hit at least
twice).
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common
from . import fig05_impact_velocities as fig05

KEY = "6"
OUTPUTS = ("fig06",)
TITLE = "Fig. 6: time of flight against impact angle"
CAPTION = "As Fig. 5: Phi = 4, sin theta = 0.05, epsilon = 0."
PAPER = ("Flight time and impact angle are strongly correlated; flights cover less than 3 mm; "
         "the ball hits every line ball several times.")
CLAIMS = (6,)

LIMIT_M = 3e-3


def plan(quick: bool = False, runner=None):
    return fig05.plan(quick, runner)


def hits_per_ball(line_ball: np.ndarray) -> dict:
    """Impacts per line ball over the line balls between the first and last one hit (the
    last is left out: the run may end on it)."""
    if len(line_ball) == 0:
        return {"impacts_per_ball": math.nan, "share_hit_twice": math.nan, "balls": 0}
    lo, hi = int(line_ball.min()), int(line_ball.max())
    counts = np.bincount(line_ball - lo, minlength=hi - lo + 1)[:-1]
    if len(counts) == 0:
        return {"impacts_per_ball": math.nan, "share_hit_twice": math.nan, "balls": 0}
    return {"impacts_per_ball": float(counts.mean()),
            "share_hit_twice": float(np.mean(counts >= 2)), "balls": int(len(counts)),
            "median_hits": float(np.median(counts))}


def rolling_numbers(imp: np.ndarray, sc, v_bar: float) -> dict:
    """Whether the ball ever rolls persistently (sec. III.B: "Persistent rolling thus is only
    possible in the case of vanishing normal restitution"): the share of the line balls
    (between the first and the last one hit) on which the ball lands at least once after a
    free flight, and the longest contact as a distance (contact duration x v̄) in pitches."""
    if len(imp) == 0 or not math.isfinite(v_bar):
        return {"share_balls_with_flight": math.nan, "longest_contact_pitches": math.nan}
    lo, hi = int(imp["line_ball"].min()), int(imp["line_ball"].max())
    landed = np.unique(imp["line_ball"][imp["flight_time"] > 0])
    landed = landed[landed < hi]
    n = max(hi - lo, 1)
    cd = imp["contact_duration"]
    cd = cd[np.isfinite(cd)]
    return {"share_balls_with_flight": float(len(landed)) / n,
            "longest_contact_pitches": float(cd.max() * v_bar / sc.pitch) if len(cd) else math.nan}


def data(quick: bool = False, runner=None) -> dict:
    with common.borrowed(runner) as r:
        d = fig05.impact_run(quick, r)
    imp, sc, summ = d["impacts"], d["scenario"], d["summary"]
    gamma, tf = common.flights_after(imp)
    v = summ["mean_velocity"]
    dist = tf * v
    # the distance of each flight as a projectile (bumpyline.analysis.flights): v_x at landing
    # from the impact's velocities, less the along-line gravity over the flight
    fl = imp[imp["flight_time"] > 0]
    vx = fl["v_n"] * np.sin(fl["gamma"]) + fl["v_t"] * np.cos(fl["gamma"])
    exact = fl["flight_time"] * (vx - 0.5 * sc.g * sc.sin_theta * fl["flight_time"])
    return {"figure": "fig06", "quick": quick, "phi": fig05.PHI, "sin_theta": fig05.SIN_THETA,
            "gamma_max": sc.gamma_max, "gamma": gamma, "flight_time": tf,
            "mean_velocity": v, "regime": summ["regime"],
            "distance_median": float(np.median(dist)) if len(dist) else math.nan,
            "distance_p95": float(np.percentile(dist, 95)) if len(dist) else math.nan,
            "max_flight": summ["max_flight"], "n_flights": int(len(tf)),
            "share_over_3mm": float(np.mean(exact > 3e-3)) if len(exact) else math.nan,
            "distance_exact_median": float(np.median(exact)) if len(exact) else math.nan,
            "eta2_flight": common.correlation_ratio(gamma, tf),
            **rolling_numbers(imp, sc, v),
            **hits_per_ball(imp["line_ball"])}


def plot(data: dict, ax=None):
    """Flight time (ms) after an impact against its angle (degrees)."""
    fig, ax = common.new_axes(ax)
    ax.plot(np.degrees(data["gamma"]), 1e3 * data["flight_time"], ".", ms=1.5, color="C2",
            rasterized=True)
    common.gamma_max_lines(ax, data["gamma_max"])
    t3 = 1e3 * LIMIT_M / data["mean_velocity"] if data["mean_velocity"] > 0 else math.nan
    if math.isfinite(t3):
        ax.axhline(t3, color="0.3", ls=":", lw=0.8, label=r"3 mm at $\bar v$")
        ax.legend(fontsize="small")
    ax.set_xlabel(r"impact angle $\gamma$ (degrees)")
    ax.set_ylabel("time of flight after the impact (ms)")
    ax.set_title(rf"Fig. 6: $\Phi$ = {data['phi']:g}, sin$\theta$ = {data['sin_theta']:g}",
                 fontsize="medium")
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "fig06")


def measured(data: dict) -> list[str]:
    return [f"{data['n_flights']} flights: distance (flight time x v̄) median "
            f"{1e3 * data['distance_median']:.2f} mm, 95th percentile "
            f"{1e3 * data['distance_p95']:.2f} mm, longest flight {1e3 * data['max_flight']:.2f} mm; "
            f"{data['impacts_per_ball']:.1f} impacts per line ball, "
            f"{100 * data['share_hit_twice']:.0f} % of {data['balls']} line balls hit at least "
            "twice."]
