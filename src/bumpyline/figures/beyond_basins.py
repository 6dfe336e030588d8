"""Beyond the paper: the basins of the final states below and near theta_BC.

The paper (sec. V) asks whether the motion in region B depends on how the ball is launched.
Here (`bumpyline.dynamics.basins`) each launch of a grid of launch speed v_x0 (in units of
the steady v̄, up to 20 v̄) and spin omega0 (as a fraction of rolling, -omega0 R / v_x0) is
run on a long line and classified by its own summary: settled in B in the steady state of
the slow launch (0.1 m/s; within `phase.Coexistence`'s tolerance of its v̄), settled in
another state, still braking at the end of the line, regime C (runaway or persistent hops)
or regime A (stopped).  The inclinations are 0.5, 0.8 and 0.95 times theta_BC of the phase
search (`bumpyline.phase`, the settings of Fig. 4), for Phi = 2.25 and 2.5, e_n = 0.7,
mu = 0.13, epsilon = 0; the report sets the result beside theta_2, the search's own
coexistence criterion.

All runs go through `bumpyline.sweep.run_scenarios` (the Runner's store).
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "basins"
OUTPUTS = ("beyond_basins",)
TITLE = "Beyond the paper: basins of the final states"
CAPTION = ("The final state of launches over launch speed v_x0 / v̄ and spin -omega0 R / v_x0 "
           "at 0.5, 0.8 and 0.95 theta_BC (e_n = 0.7, mu = 0.13, epsilon = 0).")
PAPER = ("The paper launches every ball alike (\"a rather high v_x and quite low v_y\") and "
         "does not ask whether another launch would reach another state (sec. V).")
CLAIMS = ()

#: Fractions of theta_BC at which the basins are mapped.
FRACTIONS = (0.5, 0.8, 0.95)


def _settings(quick: bool) -> dict:
    if quick:
        return {"phis": (2.25,), "fractions": (0.5, 0.95), "factors": (1, 5, 20),
                "spins": (0.0, 1.0), "line_balls": 300}
    return {"phis": (2.25, 2.5), "fractions": FRACTIONS,
            "factors": (0.5, 1, 2, 3, 5, 8, 12, 20), "spins": (0.0, 0.5, 1.0),
            "line_balls": 1000}


def plan(quick: bool = False, runner=None):
    """The runs depend on the reference launches' v̄: none are planned ahead."""
    return []


def _inclinations(sin_bc: float, fractions) -> list[float]:
    """The inclinations of the maps: fractions of sin theta_BC rounded to 0.0025."""
    return sorted({round(round(f * sin_bc / 0.0025) * 0.0025, 6) for f in fractions})


def boundaries(quick: bool, runner, phis, e_n: float | None = None):
    """The phase boundaries of the regular line at `phis`, with Fig. 4's settings (its runs
    are shared through the store); at another `e_n` than Fig. 4's, the same settings."""
    import dataclasses

    from . import fig04_phase_diagram as fig4

    p = common.preset(quick)
    base, _ = fig4.phase_requests(quick, runner)[0]
    if e_n is not None and e_n != base.e_n:
        base = dataclasses.replace(base, e_n=e_n)
    return runner.phase([(base, tuple(phis))], p)[0]


def data(quick: bool = False, runner=None, *, phase_quick: bool | None = None,
         e_n: float | None = None) -> dict:
    """The basin maps.  `phase_quick` chooses the phase search's preset apart from the
    grids' (default: `quick`); `e_n` another restitution than the paper's 0.7 (the study
    script's option)."""
    from .. import dynamics

    st = _settings(quick)
    pq = quick if phase_quick is None else phase_quick
    maps, rows = {}, []
    with common.borrowed(runner) as r:
        bounds = boundaries(pq, r, st["phis"], e_n)
        for phi, b in zip(st["phis"], bounds):
            bc = b.sin_theta_BC if math.isfinite(b.sin_theta_BC) else 0.1
            grid = _inclinations(bc, st["fractions"])
            base = r.scenario(phi=phi) if e_n is None else r.scenario(phi=phi, e_n=e_n)
            kw = dict(factors=st["factors"], spins=st["spins"], line_balls=st["line_balls"],
                      store=r.store, workers=r.workers, progress=r.progress)
            try:
                m = dynamics.basins(base, grid, **kw)
            except dynamics.OrbitError:  # keep the inclinations whose slow launch settles
                ok = []
                for x in grid:
                    try:
                        dynamics.basins(base, [x], **kw)
                        ok.append(x)
                    except dynamics.OrbitError:
                        pass
                if not ok:
                    continue
                m = dynamics.basins(base, ok, **kw)  # every run is in the store by now
            maps[phi] = m
            rows.append({"phi": phi, "sin_theta_AB": b.sin_theta_AB,
                         "sin_theta_BC": b.sin_theta_BC, "sin_theta_2": b.sin_theta_2,
                         "coexistence": b.coexistence, "bc_found": math.isfinite(b.sin_theta_BC),
                         "sin_theta": m.sin_theta.tolist(), "counts": m.counts(),
                         "fastest_steady": m.fastest_steady().tolist(),
                         "fast_at_end": m.fast_at_end(),
                         "slowest_away": m.slowest_away().tolist(),
                         "steady_velocity": m.steady_velocity.tolist()})
    return {"figure": "beyond_basins", "quick": quick, "settings": st, "maps": maps,
            "table": rows, "e_n": 0.7 if e_n is None else e_n}


def plot(data: dict, ax=None):
    plt = common.pyplot()
    phis = list(data["maps"])
    if not phis:  # no inclination with a settled slow launch: an empty panel that says so
        if ax is None:
            fig, ax = plt.subplots(figsize=(5, 3))
        ax = np.atleast_1d(ax).flat[0]
        ax.text(0.5, 0.5, "no inclination where the slow launch settles in B",
                ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return [ax]
    ncol = max(len(m.sin_theta) for m in data["maps"].values())
    if ax is None:
        fig, axes = plt.subplots(len(phis), ncol, figsize=(3.4 * ncol + 1.6, 3.0 * len(phis)),
                                 squeeze=False)
    else:
        axes = np.atleast_2d(ax)
        fig = axes.flat[0].figure
    for row, phi in zip(axes, phis):
        m = data["maps"][phi]
        m.plot(list(row[: len(m.sin_theta)]))
        for a in row[len(m.sin_theta):]:
            a.set_visible(False)
        row[0].set_ylabel(f"Φ = {phi:g}\nspin −ω0 R / v_x0")
    fig.tight_layout()
    return list(axes.flat)


make = common.maker(data, plot, common.make_own, "beyond_basins")


def _f(x, fmt=".4g"):
    return "—" if x is None or not math.isfinite(x) else format(x, fmt)


def measured(data: dict) -> list[str]:
    st = data["settings"]
    lines = []
    n = len(st["factors"]) * len(st["spins"])
    for row in data["table"]:
        co = (f"theta_2 = {_f(row['sin_theta_2'])}" if row["coexistence"]
              else "no coexistence below theta_BC by the phase search (theta_2 = theta_BC)")
        en = f", e_n = {data['e_n']:g}" if data.get("e_n") not in (None, 0.7) else ""
        head = (f"Phi = {row['phi']:g}{en}: sin theta_BC = {_f(row['sin_theta_BC'])}, {co}"
                + ("" if row["bc_found"] else " (theta_BC not found: the maps use 0.1)"))
        parts = []
        for x, c, fs, sa, v, fast in zip(row["sin_theta"], row["counts"],
                                         row["fastest_steady"], row["slowest_away"],
                                         row["steady_velocity"], row["fast_at_end"]):
            names = {"steady": "the steady state", "other": "another steady state",
                     "braking": "still braking", "C": "C", "A": "A (at rest)",
                     "?": "still braking at the cap"}
            tally = ", ".join(f"{names[k]} {c[k]}" + (f" ({fast} of them faster than 2 v̄ at "
                                                      "the end)" if k in ("braking", "?") and fast
                                                      else "")
                              for k in ("steady", "other", "braking", "C", "A", "?") if c[k])
            def fac(y):
                return "none" if y is None or not math.isfinite(y) else f"{y:g} v̄"
            parts.append(f"at sin theta = {x:g} (v̄ = {v:.3g} m/s) of {n} launches: {tally}"
                         f"; the fastest launch reaching the steady state {fac(fs)}, the "
                         f"slowest settling elsewhere or stopping {fac(sa)}")
        lines.append(head + "; " + "; ".join(parts) + ".")
    if not lines:
        lines.append("No inclination where the slow launch settles in B: no basin map.")
    return lines
