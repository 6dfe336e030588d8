"""Beyond the paper: stop and start, the hysteresis band between theta_AB and the start
angle of a ball at rest.

A ball at rest in a valley starts only above sin theta_start = (1 + epsilon) / (Phi + 1)
(statics: it rolls over the downhill line ball; `bumpyline.dynamics.start_angle`), while a
moving ball stops only below theta_AB.  Here (`bumpyline.dynamics.hysteresis`), for the Phi
of Fig. 4 (e_n = 0.7, mu = 0.13, epsilon = 0): the ramp up from rest (a ball placed at
rest in a valley at increasing inclinations, bisected where it starts), and the ramp down
from the steady state just below theta_2 (each run starting from the previous run's final
state, bisected where the ball stops), beside theta_AB, theta_BC and theta_2 of the phase
search (the settings of Fig. 4).

All runs go through `bumpyline.sweep.run_scenarios` (the Runner's store).
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "hysteresis"
OUTPUTS = ("beyond_hysteresis",)
TITLE = "Beyond the paper: stop and start (hysteresis)"
CAPTION = ("Ramps of sin theta up from rest and down from the steady state; the band between "
           "the stop and the start against Phi (e_n = 0.7, mu = 0.13, epsilon = 0).")
PAPER = ("The paper measures where a launched ball stops (theta_AB) and does not ask where a "
         "ball at rest starts.")
CLAIMS = ()


#: The top of the down ramp where the phase search found no theta_BC (short lines).
FALLBACK_TOP = 0.05


def _settings(quick: bool) -> dict:
    if quick:
        return {"up_step": 0.02, "down_step": 0.01, "refine": 3, "line_balls": 150}
    return {"up_step": 0.01, "down_step": 0.005, "refine": 6, "line_balls": 300}


def plan(quick: bool = False, runner=None):
    """The ramps are sequences (each run from the previous one's end): none planned ahead."""
    return []


def data(quick: bool = False, runner=None, *, phase_quick: bool | None = None) -> dict:
    """The ramps at the Phi of Fig. 4's phase diagram.  `phase_quick` chooses the phase
    search's preset apart from the ramps' (default: `quick`)."""
    from .. import dynamics
    from . import fig04_phase_diagram as fig4

    st = _settings(quick)
    pq = quick if phase_quick is None else phase_quick
    p = common.preset(pq)
    with common.borrowed(runner) as r:
        base, phis = fig4.phase_requests(pq, r)[0]
        bounds = r.phase([(base, phis)], p)[0]
        # the down ramp starts below theta_2 (hysteresis' default); where the search found
        # neither theta_2 nor theta_BC, at FALLBACK_TOP
        tops = [None if (math.isfinite(b.sin_theta_2) or math.isfinite(b.sin_theta_BC))
                else FALLBACK_TOP for b in bounds]
        hs = dynamics.hysteresis([r.scenario(phi=phi) for phi in phis], phases=bounds,
                                 down_from=tops, store=r.store, workers=r.workers,
                                 progress=r.progress, **st)
    return {"figure": "beyond_hysteresis", "quick": quick, "settings": st, "results": hs,
            "table": [h.to_dict() for h in hs]}


def plot(data: dict, ax=None):
    from .. import dynamics

    plt = common.pyplot()
    hs = data["results"]
    show = [h for h in hs if h.base.phi in (min(h.base.phi for h in hs),
                                            max(h.base.phi for h in hs))]
    if ax is None:
        fig, axes = plt.subplots(1, len(show) + 1, figsize=(4.8 * (len(show) + 1), 3.8),
                                 squeeze=False)
        axes = list(axes[0])
    else:
        axes = list(np.atleast_1d(ax))
        fig = axes[0].figure
    for h, a in zip(show, axes):
        h.plot(a)
    dynamics.plot_hysteresis_band(hs, axes[len(show)])
    fig.tight_layout()
    return axes


make = common.maker(data, plot, common.make_own, "beyond_hysteresis")


def _f(x):
    return "—" if x is None or not math.isfinite(x) else f"{x:.4f}"


def measured(data: dict) -> list[str]:
    lines = []
    for h in data["results"]:
        lines.append(
            f"Phi = {h.base.phi:g}: a ball at rest starts at sin theta = "
            f"{_f(h.start_bracket[0])}-{_f(h.start_bracket[1])} (statics "
            f"{h.sin_start:.4f}); the ramp down from sin theta = {_f(float(h.down_sin[0]))} "
            f"stops at {_f(h.stop_bracket[0])}-{_f(h.stop_bracket[1])} (theta_AB of the "
            f"phase search {_f(h.sin_theta_AB)} ± {_f(h.sin_theta_AB_err)}); band "
            f"{h.sin_stop:.4f}-{h.sin_start_simulated:.4f}, start / stop = "
            f"{h.sin_start_simulated / h.sin_stop:.3g}."
            + (" " + "; ".join(h.notes) + "." if h.notes else ""))
    return lines
