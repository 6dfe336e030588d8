"""Beyond the paper: the bifurcation diagram through theta_BC, and theta_BC predicted from
the periodic orbit of the section map beside theta_BC measured.

The paper (sec. V) leaves theta_BC without theory: predicting it for e_n > 0 is "cumbersome,
though in principle possible".  Here (`bumpyline.dynamics`):

* the bifurcation diagram: the section v_x (the ball's v_x each time its centre passes above
  a line-ball top) of the last `last` line balls of long runs, against sin theta, on a grid
  through theta_BC, for Phi = 2.25 and 2.5 and e_n = 0.5, 0.7, 0.8 (epsilon = 0, mu = 0.13,
  launch v_x0 = 0.3 m/s on top of line ball 0);
* the predicted theta_BC: the period-1 orbit of the section map, followed up in sin theta by
  Newton continuation, until it loses stability (a Floquet multiplier leaves the unit circle)
  or ceases to exist, bisected to 1/16 of the grid step; beside it theta_BC measured as the
  first sin theta of the grid where the phase search's B/C criterion holds
  (`bumpyline.phase.PlateauOnset`, applied to each run of the diagram, or of a grid of step
  0.01 for the points of the table only, as a one-launch point), for Phi = 1.5-4 and
  e_n = 0.4-0.8.

All runs go through `bumpyline.sweep.run_scenarios` (the Runner's store); the orbits are
short runs of one pitch each, not stored.
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "bifurcation"
OUTPUTS = ("beyond_bifurcation",)
TITLE = "Beyond the paper: bifurcation diagram and predicted theta_BC"
CAPTION = ("Section v_x of the last line balls of long runs against sin theta (epsilon = 0, "
           "mu = 0.13, hybrid integrator); the predicted theta_BC (loss of the period-1 orbit) "
           "and the measured one (the phase search's plateau criterion on the grid).")
PAPER = ("The paper sees periodic motion in mid-region B (same impact angles on every line "
         "ball, its Fig. 7) and gives no theory of theta_BC for e_n > 0 (sec. V).")
CLAIMS = ()

#: (Phi, e_n) of the bifurcation diagrams
DIAGRAMS = ((2.25, 0.5), (2.25, 0.7), (2.25, 0.8), (2.5, 0.5), (2.5, 0.7), (2.5, 0.8))
#: (Phi, e_n) of the theta_BC table (full form; the quick form takes a subset)
TABLE_PHIS = (1.5, 2.25, 3.0, 4.0)
TABLE_E_N = (0.4, 0.6, 0.8)


def _settings(quick: bool) -> dict:
    if quick:
        return {"step": 0.02, "line_balls": 300, "last": 60, "diagrams": DIAGRAMS[1:2],
                "table": ((2.25, 0.5), (2.25, 0.7)), "hi": 0.30}
    return {"step": 0.005, "line_balls": 2000, "last": 200, "diagrams": DIAGRAMS,
            "table": tuple((p, e) for p in TABLE_PHIS for e in TABLE_E_N) + DIAGRAMS,
            "hi": 0.40, "table_step": 0.01}


def plan(quick: bool = False, runner=None):
    """The long runs of the diagrams and the table, (scenario, keep_arrays) for prefetching."""
    import dataclasses

    st = _settings(quick)
    with common.borrowed(runner) as r:
        cases = list(dict.fromkeys(st["diagrams"] + st["table"]))
        return [(dataclasses.replace(r.scenario(phi=phi, e_n=e_n), sin_theta=x,
                                     line_balls=st["line_balls"], section=True), True)
                for phi, e_n in cases for x in _grid(st, (phi, e_n))]


def _grid(st: dict, case) -> list[float]:
    """The sin theta grid of a case: fine for the diagrams, `table_step` for the table only."""
    step = st["step"] if case in st["diagrams"] else st.get("table_step", st["step"])
    return common.frange(0.02, st["hi"], step)


def data(quick: bool = False, runner=None) -> dict:
    from .. import dynamics

    st = _settings(quick)
    diagrams, table = {}, []
    with common.borrowed(runner) as r:
        cases = list(dict.fromkeys(st["diagrams"] + st["table"]))
        for phi, e_n in cases:
            grid = _grid(st, (phi, e_n))
            base = r.scenario(phi=phi, e_n=e_n)
            b = dynamics.bifurcation(base, grid, line_balls=st["line_balls"], last=st["last"],
                              store=r.store, workers=r.workers, progress=r.progress)
            if (phi, e_n) in st["diagrams"]:
                diagrams[(phi, e_n)] = b
            if (phi, e_n) in st["table"]:
                measured = b.measured_sin_theta_bc
                # the orbit is followed on the grid's B points only up to the first C
                up = [s for s in grid if not (math.isfinite(measured) and s > measured)]
                try:
                    pred = dynamics.predict_theta_bc(base, up, bisections=4)
                    p, how, mm = pred.sin_theta_bc, pred.how, pred.max_multiplier
                except dynamics.OrbitError as exc:
                    p, how, mm = math.nan, f"no orbit: {exc}", np.array([])
                table.append({"phi": phi, "e_n": e_n, "measured": measured, "predicted": p,
                              "first_c": b.first_c,
                              "how": how, "period1_end": _period1_end(b),
                              "windows": [(float(x), int(k)) for x, k, reg in
                                          zip(b.sin_theta, b.period, b.regime)
                                          if k > 1 and reg == "B"],
                              "max_multiplier": [float(x) for x in mm]})
    return {"figure": "beyond_bifurcation", "quick": quick,
            "grid": common.frange(0.02, st["hi"], st["step"]),
            "line_balls": st["line_balls"], "last": st["last"], "diagrams": diagrams,
            "table": table}


def _period1_end(b) -> float:
    """The last sin theta of the band of period-1 runs that starts at the first period-1 run
    (runs not in regime B inside the band end it too); NaN if no run is period 1."""
    end = math.nan
    for x, k, reg in zip(b.sin_theta, b.period, b.regime):
        if math.isnan(end) and k != 1:
            continue
        if k != 1 or reg != "B":
            break
        end = float(x)
    return end


def plot(data: dict, ax=None):
    plt = common.pyplot()
    keys = list(data["diagrams"])
    n = len(keys) + 1
    if ax is None:
        cols = 2
        rows = (n + 1) // 2
        fig, axes = plt.subplots(rows, cols, figsize=(10, 3.2 * rows), squeeze=False)
        axes = list(axes.ravel())
        for extra in axes[n:]:
            extra.set_visible(False)
    else:
        axes = list(np.atleast_1d(ax))
        fig = axes[0].figure
    by = {(row["phi"], row["e_n"]): row for row in data["table"]}
    for a, key in zip(axes, keys):
        b = data["diagrams"][key]
        b.plot(a)
        row = by.get(key)
        if row is not None and math.isfinite(row["predicted"]):
            a.axvline(row["predicted"], color="C2", lw=0.8, label="period-1 orbit lost")
            a.legend(loc="upper left", fontsize=7)
    if len(axes) >= n:
        a = axes[n - 1]
        t = data["table"]
        meas = np.array([row["measured"] for row in t])
        pred = np.array([row["predicted"] for row in t])
        for phi in sorted({row["phi"] for row in t}):
            sel = [i for i, row in enumerate(t) if row["phi"] == phi]
            a.plot(meas[sel], pred[sel], "o", label=f"Φ = {phi:g}")
        lim = [0, np.nanmax(np.concatenate([meas, pred, [0.1]])) * 1.05]
        a.plot(lim, lim, "k-", lw=0.6)
        a.set_xlabel("sin θ_BC measured (plateau criterion)")
        a.set_ylabel("sin θ where the period-1 orbit is lost")
        a.legend(fontsize=7)
    fig.tight_layout()
    return axes


make = common.maker(data, plot, common.make_own, "beyond_bifurcation")


def measured(data: dict) -> list[str]:
    lines = []
    for row in data["table"]:
        m, p = row["measured"], row["predicted"]
        ratio = p / m if math.isfinite(m) and math.isfinite(p) and m > 0 else math.nan
        win = ", ".join(f"{x:g} (period {k})" for x, k in row["windows"])
        fc = row.get("first_c", math.nan)
        lines.append(f"Phi = {row['phi']:g}, e_n = {row['e_n']:g}: sin theta_BC measured "
                     f"{m:.4g} (plateau criterion; first regime C at {fc:.4g}), period-1 orbit lost at {p:.4g} ({row['how']}), ratio "
                     f"{ratio:.3g}; long runs period 1 up to {row['period1_end']:.4g}"
                     + (f"; periodic windows above it at {win}" if win else "") + ".")
    return lines
