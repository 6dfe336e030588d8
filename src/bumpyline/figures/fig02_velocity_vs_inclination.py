"""Fig. 2 of the paper: the mean velocity v̄ against the inclination for several size ratios.

Paper's parameters: Phi = 1.5, 2.0, 2.5, 3.0; epsilon = 0 (regular line, no gaps); e_n = 0.7,
mu = 0.13, k_n = 2e6 N/m, gamma_s = 100 kg/s, r = 5 mm, steel.

Trend the paper reports (sec. III.A): region B starts at theta_AB with a finite v̄; v̄ grows
with theta; every curve shows a sudden increase of v̄ at theta_BC, above which v̄ depends on
the launch velocity; a steady state is reached after only a few line balls.

We run every inclination of the grid with several launch velocities vx0 and classify it as
`bumpyline.phase` does (moving / plateau / coexisting).  Plotted: one marker per launch that
ends settled in B (filled in region B, open on the plateau above theta_BC), the mean over
those launches in region B joined by a line (error bars from the spread over windows and
launches), and every launch in regime C (no v̄) as a caret at the top edge, never averaged.
theta_BC comes from the phase searches of Fig. 4 (the same for every figure and claim).

Claims checked here: 1 (steady state after a few line balls: per-line-ball velocities from
the windows of one mid-B inclination per Phi and every settled launch), 3 (the jump of v̄ at
theta_BC, on each launch's curve), 17 (v̄ independent of the launch below theta_BC, fast
launches included once settled), 18 (the v_x fluctuations rise at theta_BC) and 24
(intermittent braking on the plateau: excursions of the per-ball velocity, `excursions`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import _common as common

KEY = "2"
OUTPUTS = ("fig02",)
TITLE = "Fig. 2: v̄ against inclination"
CAPTION = "Phi = 1.5, 2.0, 2.5, 3.0; epsilon = 0; e_n = 0.7, mu = 0.13 (paper's defaults)."
PAPER = ("v̄ rises from a finite value at theta_AB; each curve shows a sudden increase at "
         "theta_BC, above which v̄ depends on the launch velocity; steady state after a few "
         "line balls.")
CLAIMS = (1, 3, 17, 18, 24)

PHIS = (1.5, 2.0, 2.5, 3.0)
SIN_MAX = 0.18
#: Per-line-ball velocities within max(SETTLE_TOL, 3 x their own late scatter) of v̄ count as
#: settled.
SETTLE_TOL = 0.05
#: The jump at theta_BC is looked for this far above it (in sin theta).
JUMP_WINDOW = 0.03


def grid(quick: bool) -> list[float]:
    """sin theta of the velocity curves: the preset's step up to 0.1 (region B of every Phi
    lies below), twice as coarse above (region C)."""
    p = common.preset(quick)
    fine = common.frange(p.sin_step, 0.1, p.sin_step)
    return fine + [x for x in common.frange(fine[-1] + 2 * p.sin_step, SIN_MAX, 2 * p.sin_step)]


def bases(quick: bool, runner) -> dict[float, object]:
    p = common.preset(quick)
    return {phi: runner.scenario(phi=phi, line_balls=p.line_balls) for phi in PHIS}


def plan(quick: bool = False, runner=None):
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        out = []
        for base in bases(quick, r).values():
            out += [(s, False) for s in common.curve_scenarios(base, grid(quick), p.launches)]
        return out


def settle_line_balls(scenario, windows, v_bar: float, tol: float = SETTLE_TOL) -> float:
    """Line balls passed before the run is steady.

    From the windows (position at each window end) we take the time the ball first passes
    each line-ball centre, hence the mean velocity over each line ball, u_k = pitch_k / time.
    The run has settled at the first k after which every u_j stays within max(tol, 3 sigma) of
    v̄, sigma being the relative scatter of u over the second half of the run (near theta_BC
    the motion is irregular from ball to ball even in the steady state).
    """
    from ..engine import build_line

    if not math.isfinite(v_bar) or v_bar <= 0 or len(windows) < 4:
        return math.nan
    line_x, i0 = build_line(scenario)
    xs = line_x[i0:i0 + scenario.line_balls + 1] - line_x[i0]
    reached = np.maximum.accumulate(windows["x"])
    xs = xs[xs <= reached[-1]]
    if len(xs) < 6:
        return math.nan
    tc = np.interp(xs, reached, windows["t"])
    dt = np.diff(tc)
    ok = dt > 0
    u = np.where(ok, np.diff(xs) / np.where(ok, dt, 1.0), np.inf)
    rel = np.abs(u / v_bar - 1.0)
    late = u[len(u) // 2:]
    sigma = float(np.std(late[np.isfinite(late)]) / v_bar)
    bad = np.nonzero(rel > max(tol, 3.0 * sigma))[0]
    return float(bad[-1] + 1) if len(bad) else 0.0


def phase_requests(quick: bool = False, runner=None):
    """The phase searches of Fig. 4's regular line (epsilon = 0), which every figure and claim
    takes theta_AB, theta_BC and theta_2 from."""
    from . import fig04_phase_diagram as fig04

    return fig04.phase_requests(quick, runner)[:1]


def boundaries(quick: bool, runner) -> dict:
    """{phi: PhaseBoundary} of the regular line, from the shared phase searches."""
    p = common.preset(quick)
    (res,) = runner.phase(phase_requests(quick, runner), p)
    return {b.phi: b for b in res}


def jump_metrics(curve: dict, sin_bc: float, bc_err: float = 0.0,
                 window: float = JUMP_WINDOW, at_window: float | None = None) -> dict:
    """The jump of v̄ and the rise of the v_x spread, on each launch's own curve.

    For each launch, the steps of its settled v̄ between neighbouring grid points (both
    settled in B) are taken over the curve above the middle of region B; the *typical* step
    is the median of their magnitudes below theta_BC (the upper half of region B), the *jump*
    the largest rise anywhere above the middle of region B.  The jump is *at
    theta_BC* when it lies within `at_window` (default `window`; the report passes the grid
    step, the resolution of where the jump is) of sin_bc plus its error; `ratios` are jump /
    typical.  The spread rise is the mean sigma/v̄ of the launch's settled points in
    (sin_bc, sin_bc + window] over that in [sin_bc - window, sin_bc).  Launches with fewer
    than 3 steps give NaN.  Returned: per launch (`ratios`, `at_bc`, `where`,
    `spread_rise`) and their medians.
    """
    s = curve["sin_theta"]
    mv = np.where((curve["regime"] == "B") & curve["steady"], curve["mean_velocity"], np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = curve["velocity_std"] / curve["mean_velocity"]
    out = {"ratios": [], "at_bc": [], "where": [], "spread_rise": [], "sin_BC": sin_bc}
    at_w = window if at_window is None else at_window
    ab = curve["sin_AB_grid"]

    def none():
        out["ratios"].append(math.nan)
        out["at_bc"].append(math.nan)
        out["where"].append(math.nan)
        out["spread_rise"].append(math.nan)

    for j in range(mv.shape[1]):
        v = mv[:, j]
        ok = np.isfinite(v)
        if ok.sum() < 4 or not math.isfinite(sin_bc):
            none()
            continue
        idx = np.nonzero(ok)[0]
        mid = 0.5 * (ab + sin_bc) if math.isfinite(ab) else s[idx[0]]
        pairs = [(a, b) for a, b in zip(idx[:-1], idx[1:]) if b == a + 1 and s[a] >= mid]
        if len(pairs) < 3:
            none()
            continue
        steps = np.array([(v[b] - v[a]) / (s[b] - s[a]) for a, b in pairs])
        below = np.array([s[b] <= sin_bc for a, b in pairs])
        if below.sum() < 2:
            none()
            continue
        typical = float(np.median(np.abs(steps[below])))
        k = int(np.argmax(steps))
        where = 0.5 * (s[pairs[k][0]] + s[pairs[k][1]])
        out["ratios"].append(float(steps[k] / typical) if typical > 0 else math.inf)
        out["where"].append(float(where))
        out["at_bc"].append(float(abs(where - sin_bc) <= at_w + bc_err))
        lo = ok & (s >= sin_bc - window) & (s < sin_bc)
        hi = ok & (s > sin_bc) & (s <= sin_bc + window)
        out["spread_rise"].append(float(np.mean(rel[hi, j]) / np.mean(rel[lo, j]))
                                  if lo.any() and hi.any() else math.nan)
    for k in ("ratios", "spread_rise"):
        a = np.array(out[k], float)
        out[k] = a
        out["median_" + k] = float(np.nanmedian(a)) if np.isfinite(a).any() else math.nan
    out["at_bc"] = np.array(out["at_bc"], float)
    out["where"] = np.array(out["where"], float)
    return out


#: A fast launch has braked when its windowed v_x first comes within this fraction of the
#: slow launch's v̄ (the braking study's tolerance, `bumpyline.dynamics.braking`).
BRAKED_TOL = 0.1


def braked_within_half(windows, v_ref: float, line_length: float,
                       tol: float = BRAKED_TOL) -> bool:
    """Whether a launch faster than the steady state has braked in the first half of its line:
    the first window whose v_x lies within `tol` of `v_ref` (m/s) ends before
    `line_length` / 2 (m).  The braking study's definition of a braked launch
    (docs/dynamics.md, "Braking of a fast ball"); a launch that gets there only later
    is still braking over most of the steady part the summary averages."""
    w = windows
    if len(w) == 0 or not math.isfinite(v_ref) or v_ref <= 0:
        return False
    near = np.nonzero(np.abs(w["vx"] - v_ref) <= tol * v_ref)[0]
    return bool(len(near)) and float(w["x"][near[0]] - w["x"][0]) < 0.5 * line_length


def launch_independence(curve: dict, runner=None, base=None, sin_2: float = math.inf) -> dict:
    """Below theta_BC (region B on the grid): the relative spread (max - min) / mean of the
    settled v̄ over the launches, at each inclination with at least two settled launches, and
    how many of those inclinations include a fast launch (faster than 3 x v̄) that settled.

    With `runner` and `base`, a launch faster than the slowest settled launch's v̄ (by more
    than `BRAKED_TOL`) counts as settled only if it braked in the first half of its line
    (`braked_within_half`); the others are counted in ``still_braking`` and left out.
    ``above_2`` says, per spread, whether its inclination lies at or above `sin_2` (theta_2:
    where the phase search finds some launch ending in another state)."""
    b = common.in_B(curve)
    spreads, fast, braking, above = [], 0, 0, []
    launches = curve["launches"]
    for i in np.nonzero(b)[0]:
        ok = (curve["regime"][i] == "B") & curve["steady"][i] & np.isfinite(
            curve["mean_velocity"][i])
        if not ok.any():
            continue
        if runner is not None and base is not None:
            j0 = int(np.nonzero(ok)[0][np.argmin(launches[ok])])
            v_ref = float(curve["mean_velocity"][i][j0])
            for j in np.nonzero(ok)[0]:
                if launches[j] <= (1 + BRAKED_TOL) * v_ref:
                    continue
                sc = dataclasses.replace(base, sin_theta=float(curve["sin_theta"][i]),
                                         vx0=float(launches[j]))
                _, win = runner.arrays(sc)
                if not braked_within_half(win, v_ref, base.line_balls * base.pitch):
                    ok[j] = False
                    braking += 1
        if ok.sum() >= 2:
            v = curve["mean_velocity"][i][ok]
            spreads.append(float((v.max() - v.min()) / v.mean()))
            above.append(bool(curve["sin_theta"][i] >= sin_2))
            fast += int(np.any(launches[ok] > 3 * v.mean()))
    return {"spreads": np.array(spreads), "with_fast": fast, "still_braking": braking,
            "above_2": np.array(above, bool)}


#: An excursion of intermittent braking: a batch of INTERMITTENT_BATCH line balls whose mean
#: v_x is at least INTERMITTENT_RISE above the run's v̄, after which v_x falls back below it.
INTERMITTENT_BATCH = 5
INTERMITTENT_RISE = 0.2


def excursions(record) -> dict:
    """Intermittent braking in one settled run (sec. III.B: the ball "will accelerate a
    little, even start to jump a little, but then suddenly get braked again"): over batches
    of 5 line balls after the transient, the number of excursions -- runs of batches at least
    20 % faster than the run's v̄ that end with a batch slower than v̄ -- per 100 line balls."""
    from ..analysis import batch_velocities, measure

    m = measure(record)
    start, y = batch_velocities(record, INTERMITTENT_BATCH)
    y = y[start >= m.transient_balls]
    if len(y) < 4 or not math.isfinite(m.mean_vx) or m.mean_vx <= 0:
        return {"per_100": math.nan, "n": 0, "balls": 0}
    n, up = 0, False
    for u in y:
        if u >= (1 + INTERMITTENT_RISE) * m.mean_vx:
            up = True
        elif up and u < m.mean_vx:
            n, up = n + 1, False
    balls = len(y) * INTERMITTENT_BATCH
    return {"per_100": 100.0 * n / balls, "n": n, "balls": balls}


def intermittency(runner, base, curve, sin_bc: float) -> dict:
    """`excursions` of the slowest settled launch at the plateau inclination of the grid just
    above theta_BC, and at the middle of region B (for comparison)."""
    s = curve["sin_theta"]
    out = {"plateau": {"per_100": math.nan}, "mid_B": {"per_100": math.nan}}
    if not math.isfinite(sin_bc):
        return out
    settled = (curve["regime"] == "B") & curve["steady"]
    above = [i for i in range(len(s)) if s[i] > sin_bc and settled[i].any()]
    inb = [i for i in np.nonzero(common.in_B(curve))[0] if settled[i].any()]
    picks = {"plateau": above[:1], "mid_B": inb[len(inb) // 2:len(inb) // 2 + 1]}
    for name, idx in picks.items():
        if not idx:
            continue
        i = idx[0]
        j = int(np.nonzero(settled[i])[0][0])
        sc = dataclasses.replace(base, sin_theta=float(s[i]), vx0=float(curve["launches"][j]))
        out[name] = dict(excursions(runner.record(sc)), sin_theta=float(s[i]),
                         vx0=float(curve["launches"][j]))
    return out


def data(quick: bool = False, runner=None) -> dict:
    """Velocity curves for each Phi, the settling of one mid-B inclination per Phi (every
    settled launch), the jump at theta_BC (from the shared phase searches) and the launch
    independence below it."""
    p = common.preset(quick)
    with common.borrowed(runner) as r:
        bnd = boundaries(quick, r)
        curves, settle, jumps, indep, inter = {}, {}, {}, {}, {}
        for phi, base in bases(quick, r).items():
            cur = common.velocity_curve(r, base, grid(quick), p.launches)
            curves[phi] = cur
            b = bnd.get(phi)
            sbc = b.sin_theta_BC if b is not None else cur["sin_BC_grid"]
            err = b.sin_theta_BC_err if b is not None else 0.0
            jumps[phi] = jump_metrics(cur, sbc, err if math.isfinite(err) else 0.0,
                                      at_window=p.sin_step)
            s2 = b.sin_theta_2 if b is not None and b.coexistence else math.inf
            indep[phi] = launch_independence(cur, r, base, s2 if math.isfinite(s2) else math.inf)
            inter[phi] = intermittency(r, base, cur, sbc)
            ok = np.nonzero(common.in_B(cur) & (cur["n_B"] >= 1))[0]
            if len(ok) == 0:
                settle[phi] = {"sin_theta": math.nan, "line_balls": []}
                continue
            # the B point closest to the middle of region B
            mid = 0.5 * (cur["sin_theta"][ok[0]] + cur["sin_theta"][ok[-1]])
            i = ok[int(np.argmin(np.abs(cur["sin_theta"][ok] - mid)))]
            st = float(cur["sin_theta"][i])
            balls = []
            for j, v0 in enumerate(p.launches):
                if not (cur["regime"][i, j] == "B" and cur["steady"][i, j]):
                    continue
                sc = dataclasses.replace(base, sin_theta=st, vx0=float(v0))
                _, win = r.arrays(sc)
                balls.append(settle_line_balls(sc, win, float(cur["mean_velocity"][i, j])))
            settle[phi] = {"sin_theta": st, "launches": list(p.launches), "line_balls": balls}
    all_settle = [b for v in settle.values() for b in v["line_balls"] if math.isfinite(b)]
    table = {phi: {"sin_theta_AB": b.sin_theta_AB, "sin_theta_AB_err": b.sin_theta_AB_err,
                   "sin_theta_BC": b.sin_theta_BC, "sin_theta_BC_err": b.sin_theta_BC_err,
                   "sin_theta_2": b.sin_theta_2, "sin_theta_2_err": b.sin_theta_2_err}
             for phi, b in bnd.items()}
    return {
        "figure": "fig02", "quick": quick, "phis": list(PHIS), "launches": list(p.launches),
        "line_balls": p.line_balls, "curves": curves, "settle": settle, "jumps": jumps,
        "boundaries": table, "independence": indep, "intermittency": inter,
        "excursions_plateau": np.array([inter[phi]["plateau"]["per_100"] for phi in PHIS]),
        "excursions_mid_B": np.array([inter[phi]["mid_B"]["per_100"] for phi in PHIS]),
        "settle_line_balls": np.array(all_settle),
        "jump_ratios": np.array([jumps[phi]["median_ratios"] for phi in PHIS]),
        "jump_at_bc": np.array([float(np.nanmean(jumps[phi]["at_bc"]))
                                if np.isfinite(jumps[phi]["at_bc"]).any() else math.nan
                                for phi in PHIS]),
        "jump_window": p.sin_step + float(np.nanmedian(
            [b["sin_theta_BC_err"] for b in table.values()] or [0.0])),
        "spread_rises": np.array([jumps[phi]["median_spread_rise"] for phi in PHIS]),
        "independence_spreads": np.concatenate([indep[phi]["spreads"] for phi in PHIS]),
        "independence_with_fast": int(sum(indep[phi]["with_fast"] for phi in PHIS)),
        "independence_braking": int(sum(indep[phi]["still_braking"] for phi in PHIS)),
        "independence_above_2": np.concatenate([indep[phi]["above_2"] for phi in PHIS]),
    }


def plot(data: dict, ax=None):
    """v̄ against sin theta, one curve per Phi (markers as the paper: circles, squares,
    triangles, stars): one marker per launch (filled in region B, open on the plateau above
    theta_BC), the mean over the launches in region B joined by a line, every launch in C a
    caret at the top edge; theta_BC of each Phi a tick at the bottom edge."""
    fig, ax = common.new_axes(ax, figsize=(6.0, 4.2))
    top = common.curve_top([data["curves"][phi] for phi in data["phis"]])
    for k, phi in enumerate(data["phis"]):
        c = common.plot_curve(ax, data["curves"][phi], label=rf"$\Phi$ = {phi:g}",
                              marker=common.MARKERS[k], top=top, row=k)
        b = data["boundaries"].get(phi)
        if b and math.isfinite(b["sin_theta_BC"]):
            ax.plot([b["sin_theta_BC"]], [0.0], marker="|", ms=10, mew=1.5, color=c,
                    clip_on=False)
    ax.set_ylim(0.0, top)
    ax.set_xlabel(r"sin $\theta$")
    ax.set_ylabel(r"$\bar v$ (m/s)")
    ax.set_title(r"Fig. 2: $\bar v$ against inclination, $\epsilon$ = 0", fontsize="medium")
    # upper right, below the runaway carets: the data of every Phi rise from the left
    ax.legend(fontsize="x-small", loc="upper right", bbox_to_anchor=(1.0, 0.9),
              title="one marker per launch; open: above\nθ_BC (ticks); ◇: settled in another"
              "\nstate (not averaged); ^ at the top:\na launch in regime C (no v̄)",
              title_fontsize="xx-small")
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "fig02", figsize=(6.0, 4.4))


def measured(data: dict) -> list[str]:
    lines = []
    for phi in data["phis"]:
        c, j, st = data["curves"][phi], data["jumps"][phi], data["settle"][phi]
        b = data["boundaries"].get(phi, {})
        inb = common.in_B(c)
        vr = (f"v̄ from {np.nanmin(c['v'][inb]):.3f} to {np.nanmax(c['v'][inb]):.3f} m/s"
              if inb.any() else "no region B on the grid")
        bc = b.get("sin_theta_BC", math.nan)
        lines.append(
            f"Phi = {phi:g}: theta_BC at sin theta = {bc:.4f} (phase search); {vr}; largest "
            f"rise of each launch's v̄ {', '.join(f'{x:.1f}' for x in j['ratios'])} x its "
            f"typical step, at sin theta = {', '.join(f'{x:.4g}' for x in j['where'])}; "
            f"sigma/v̄ across theta_BC x {', '.join(f'{x:.2f}' for x in j['spread_rise'])}; "
            f"steady after {', '.join(f'{b:.0f}' for b in st['line_balls'])} line balls "
            f"(sin theta = {st['sin_theta']:.3g}).")
    for phi in data["phis"]:
        it = data["intermittency"][phi]
        pl, mb = it["plateau"], it["mid_B"]
        if math.isfinite(pl["per_100"]):
            lines.append(f"Phi = {phi:g}: intermittent braking on the plateau (sin theta = "
                         f"{pl['sin_theta']:g}, vx0 = {pl['vx0']:g}): {pl['per_100']:.1f} "
                         f"excursions of +20 % per 100 line balls; in the middle of region B "
                         f"{mb['per_100']:.1f}.")
    ind = data["independence_spreads"]
    if len(ind):
        lines.append(f"Below theta_BC the settled launches' v̄ agree within a median "
                     f"{100 * np.median(ind):.2f} % (largest {100 * np.max(ind):.2f} %) at "
                     f"{len(ind)} inclinations, {data['independence_with_fast']} of them with "
                     "a fast launch (above 3 x v̄) that settled.")
    return lines
