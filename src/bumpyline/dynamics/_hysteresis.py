"""Stop and start: the start angle from statics and from rest, and the stop of a ball on a
slow ramp down (the hysteresis band)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scenario import ParameterError, Scenario, check_int, check_real
from ._basins import classify_launch
from ._section import OrbitError, forward_rows, require_scenario
from ._store import run_store

#: The rest test of the runs that start at rest (`rest_scenario`): |v| and |omega| R below
#: REST_SPEED (m/s) for REST_TIME (s).  A ball just above the start angle accelerates at
#: about (5/7) g (theta - theta_start); the simulated start angle is biased up by at most
#: REST_SPEED / ((5/7) g REST_TIME) = 3e-5 rad.
REST_SPEED = 1e-4
REST_TIME = 0.5


def start_angle(scenario: Scenario) -> float:
    """sin theta_start: the inclination above which a ball at rest in a valley starts, from
    statics (docs/dynamics.md, "Stop and start").

    The ball rests on the uphill and the downhill line ball of its valley; the contact
    normals make the angle gamma with the line's normal, sin gamma = (1 + epsilon) r / (R + r)
    = (1 + epsilon) / (Phi + 1).  The balance of forces and of the torque about the centre
    has a solution with both normal forces >= 0 (and the friction forces zero, so within any
    Coulomb cone) exactly while theta <= gamma; at theta > gamma the uphill normal force
    would have to be negative and the ball rolls (mu > 0) or slides (mu = 0) over the downhill
    line ball.  Friction cannot hold it beyond: with the uphill contact gone, the torque
    balance about the centre forces the downhill friction force to zero.  Sliding cannot come
    first: gravity has no torque about the centre, so nothing drives a slip of both contacts.
    Hence sin theta_start = (1 + epsilon) / (Phi + 1), for every mu.  The static overlap
    (M g / k_n, 1e-5 of R + r at the paper's point) is neglected.
    """
    require_scenario(scenario)
    if scenario.geometry != "line" or scenario.disordered:
        raise ParameterError("The start angle from statics needs a regular line (every valley "
                             "alike); got " + ("the plane." if scenario.geometry != "line" else
                                               f"a disordered one (epsilon_max = "
                                               f"{scenario.epsilon_max:g})."))
    return (1.0 + scenario.epsilon) / (scenario.phi + 1.0)


def rest_scenario(base: Scenario, sin_theta: float, line_balls: int = 20) -> Scenario:
    """`base` placed at rest in the valley between line balls 0 and 1 at `sin_theta`
    (``start="valley"``, no velocity, the rest test `REST_SPEED`, `REST_TIME`): the run ends
    "rest" if the ball stays, else it passes `line_balls` line balls or runs away."""
    return dataclasses.replace(base, sin_theta=float(sin_theta), start="valley", vx0=0.0,
                               vy0=0.0, omega0=0.0, lift0=0.0, line_balls=line_balls,
                               rest_speed=REST_SPEED, rest_time=REST_TIME, section=False)


@dataclass(frozen=True)
class Hysteresis:
    """Stop and start of one base scenario (`hysteresis`): the start angle from statics and
    simulated, the quasi-static ramps of theta up and down, and the phase boundaries.

    Attributes
    ----------
    base : Scenario
    sin_start : float
        sin theta_start from statics (`start_angle`).
    start_bracket : (float, float)
        Simulated: the highest sin theta at which the ball placed at rest stays, and the
        lowest at which it starts (the up ramp refined by bisection).
    up_sin, up_moved : ndarray
        The up ramp: sin theta of each run and whether the ball (at rest before) started.
    down_sin : ndarray
        The down ramp's inclinations, from `down_from` down to the first stop.
    down_regime, down_state : list of str
        Each run's regime and final state (`classify_launch`: "steady" where it settles in
        B, "braking" in B unsettled, "C", "A").
    down_velocity : ndarray
        Each run's v̄ (m/s; NaN where not settled in B).
    down_launch : ndarray
        Each run's launch speed v_x0 (m/s): the previous run's final state.
    stop_bracket : (float, float)
        The lowest sin theta at which the moving ball still moves and the highest at which it
        stops (the down ramp refined by bisection, each run from the last moving state).
    sin_theta_AB, sin_theta_AB_err, sin_theta_BC, sin_theta_2 : float
        The phase search's boundaries (`bumpyline.phase`; NaN if none was given).
    notes : tuple of str
    """

    base: Scenario
    sin_start: float
    start_bracket: tuple
    up_sin: np.ndarray
    up_moved: np.ndarray
    down_sin: np.ndarray
    down_regime: list
    down_state: list
    down_velocity: np.ndarray
    down_launch: np.ndarray
    stop_bracket: tuple
    sin_theta_AB: float = math.nan
    sin_theta_AB_err: float = math.nan
    sin_theta_BC: float = math.nan
    sin_theta_2: float = math.nan
    notes: tuple = ()

    @property
    def sin_start_simulated(self) -> float:
        return 0.5 * (self.start_bracket[0] + self.start_bracket[1])

    @property
    def sin_stop(self) -> float:
        return 0.5 * (self.stop_bracket[0] + self.stop_bracket[1])

    def to_dict(self) -> dict[str, Any]:
        def f(v):
            return None if v is None or not math.isfinite(v) else float(v)
        return {"phi": self.base.phi, "e_n": self.base.e_n, "mu": self.base.mu,
                "integrator": self.base.integrator, "sin_start": self.sin_start,
                "start_bracket": [f(v) for v in self.start_bracket],
                "sin_start_simulated": f(self.sin_start_simulated),
                "stop_bracket": [f(v) for v in self.stop_bracket],
                "sin_stop": f(self.sin_stop),
                "sin_theta_AB": f(self.sin_theta_AB), "sin_theta_AB_err": f(self.sin_theta_AB_err),
                "sin_theta_BC": f(self.sin_theta_BC), "sin_theta_2": f(self.sin_theta_2),
                "up": {"sin_theta": self.up_sin.tolist(), "moved": self.up_moved.tolist()},
                "down": {"sin_theta": self.down_sin.tolist(), "regime": list(self.down_regime),
                         "state": list(self.down_state),
                         "mean_velocity": [f(v) for v in self.down_velocity],
                         "launch_velocity": [f(v) for v in self.down_launch]},
                "notes": list(self.notes)}

    def plot(self, ax=None):
        """The ramps: v̄ against sin theta down (from the steady state to the stop) and up
        (at rest to the start), the band between the stop and the start; returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5.6, 3.8))
        v = np.where(np.isfinite(self.down_velocity), self.down_velocity, 0.0)
        ax.plot(self.down_sin, v, "o-", ms=3, color="C0", label="ramp down (from the steady "
                "state)")
        ax.annotate("", xy=(self.down_sin[-1], 0.02 * max(v.max(), 1e-3)),
                    xytext=(self.down_sin[0], 0.02 * max(v.max(), 1e-3)),
                    arrowprops=dict(arrowstyle="->", color="C0", lw=0.6))
        up = self.up_sin[self.up_sin <= self.start_bracket[1] + 1e-12]
        ax.plot(up, np.zeros(len(up)), "s-", ms=3, color="C3", label="ramp up (from rest)")
        top = max(v.max(), 1e-3)
        ax.annotate("starts: runs away (C)", xy=(self.start_bracket[1], 0.9 * top),
                    xytext=(self.start_bracket[1], 0.05 * top), ha="right", fontsize=7,
                    color="C3", arrowprops=dict(arrowstyle="->", color="C3", lw=0.8,
                                                relpos=(1.0, 1.0)))
        ax.axvspan(self.sin_stop, self.sin_start_simulated, color="0.9", zorder=0,
                   label="hysteresis band")
        ax.axvline(self.sin_start, color="C3", ls="--", lw=0.8, label="start, statics")
        if math.isfinite(self.sin_theta_AB):
            ax.axvline(self.sin_theta_AB, color="C2", ls=":", lw=0.8, label="θ_AB (phase)")
        if math.isfinite(self.sin_theta_BC):
            ax.axvline(self.sin_theta_BC, color="C1", ls=":", lw=0.8, label="θ_BC (phase)")
        ax.set_xlabel("sin θ")
        ax.set_ylabel("v̄ (m/s)")
        ax.set_title(f"Φ = {self.base.phi:g}, e_n = {self.base.e_n:g}")
        ax.legend(fontsize=7, loc="center")
        return ax


def _last_state(record) -> tuple[float, float, float, float] | None:
    """The last forward section passage (v_x, v_y, omega, height) of a record, or None."""
    sec = record.tables.get("section") if record is not None else None
    if sec is None or len(sec) == 0:
        return None
    states, _, _ = forward_rows(sec)
    return None if len(states) == 0 else tuple(float(v) for v in states[-1])


def _chained(base: Scenario, sin_theta: float, state, line_balls: int) -> Scenario:
    """The ramp's run at `sin_theta` from `state` (a section state, or None: at rest)."""
    if state is None:
        sc = rest_scenario(base, sin_theta, line_balls)
        return dataclasses.replace(sc, section=True)
    vx, vy, w, h = state
    return dataclasses.replace(base, sin_theta=float(sin_theta), start="top", vx0=vx, vy0=vy,
                               omega0=w, lift0=h, line_balls=line_balls, section=True)


def hysteresis(bases, *, phases=None, up_step: float = 0.01, down_step: float = 0.005,
               down_from: float | None = None, refine: int = 6, line_balls: int = 300,
               store=None, workers: int | None = None, progress: bool | None = False
               ) -> list[Hysteresis]:
    """Stop and start: the start angle from statics and by simulation, and the quasi-static
    ramps of theta (docs/dynamics.md, "Stop and start"), for each base scenario.

    Up: the ball placed at rest in a valley (`rest_scenario`) at sin theta = up_step,
    2 up_step, ... up to 1.1 `start_angle`; each run starts from the previous one's final
    state, which is rest until the ball starts.  The first inclination at which it starts and
    the last at which it stays are refined by `refine` bisections.  A started ball runs away
    (the start angle is above theta_BC), a state with no steady motion to follow, so the up
    ramp ends there.

    Down: from the steady state (the base's own launch) at `down_from`, then down in steps of
    `down_step`, each run of `line_balls` line balls starting from the previous run's final
    state (its last passage above a line-ball top: v_x, v_y, omega and height), to the first
    run that ends at rest (regime A); the last interval is refined by `refine` bisections,
    each run from the last moving state.

    Parameters
    ----------
    bases : Scenario or sequence of Scenario
        Regular lines (one result each).
    phases : sequence of `bumpyline.phase.PhaseBoundary` (or None items) or None
        The phase boundaries of the bases (theta_AB, theta_BC, theta_2), in order; None runs
        `phase.phase_search` with the default settings in the same store.  A None item: no
        boundaries for that base (NaN in the result; `down_from` is then needed).
    up_step, down_step : float, defaults 0.01, 0.005
        Ramp steps in sin theta, in [1e-4, 0.1].
    down_from : float, None, or a sequence of them (one per base)
        Top of the down ramp, in (0, 1); None: the largest multiple of `down_step` below
        0.9 theta_2 (below theta_2 the slow launches share one steady state; theta_2 =
        theta_BC where the phase search finds no coexistence).
    refine : int, default 6
        Bisections of each bracket, in [0, 20].
    line_balls : int, default 300
        Line balls of every down-ramp run (how long each inclination is held), in [20, 10**5].
    store, workers, progress
        As in `bumpyline.sweep.run_scenarios` (None: a temporary store).
    """
    from ..phase import phase_search
    from ..sweep import run_scenarios

    own = "hysteresis"
    bases = [bases] if isinstance(bases, Scenario) else list(bases)
    if not bases:
        raise ParameterError("hysteresis needs at least one base scenario.")
    starts = [start_angle(b) for b in bases]
    up_step = check_real(own, "up_step", up_step, 1e-4, 0.1)
    down_step = check_real(own, "down_step", down_step, 1e-4, 0.1)
    refine = check_int(own, "refine", refine, 0, 20)
    line_balls = check_int(own, "line_balls", line_balls, 20, 10**5)
    if down_from is None or isinstance(down_from, (int, float, np.floating)):
        down_from = [down_from] * len(bases)
    down_from = list(down_from)
    if len(down_from) != len(bases):
        raise ParameterError(f"The 'down_from' parameter of hysteresis must be one value or one "
                             f"per base ({len(bases)}). Got {len(down_from)} instead.")
    down_from = [None if x is None else check_real(own, "down_from", x, 0, 1, lo_open=True,
                                                   hi_open=True) for x in down_from]
    if phases is not None:
        phases = list(phases)
        if len(phases) != len(bases):
            raise ParameterError(f"The 'phases' parameter of hysteresis must hold one phase "
                                 f"boundary per base ({len(bases)}). Got {len(phases)} instead.")

    def run(scs):
        return run_scenarios(scs, store=store, workers=workers, progress=progress)

    with run_store(store, "bumpyline-hysteresis-") as store:
        if phases is None:
            phases = phase_search(bases, run=run)
        grids, up_moved, brackets = _ramp_up(bases, starts, up_step, refine, run)
        tops = _down_tops(bases, phases, down_from, down_step)
        down, stopped, current, stop_br = _ramp_down(bases, tops, down_step, line_balls,
                                                     refine, run, store)
    out = []
    for i, b in enumerate(bases):
        notes = []
        d = down[i]
        # settled in B ("steady": each run against its own v̄), braking, C or A
        states = [classify_launch(r, r["mean_velocity"] or 1.0, _coexistence_tol())
                  for _, r, _ in d]
        if stopped[i] is None:
            notes.append(f"the down ramp did not stop down to sin theta = {current[i]:g}")
        ph = phases[i]
        nan = math.nan
        ab, ab_err, bc, t2 = ((ph.sin_theta_AB, ph.sin_theta_AB_err, ph.sin_theta_BC,
                               ph.sin_theta_2) if ph is not None else (nan, nan, nan, nan))
        out.append(Hysteresis(
            base=b, sin_start=starts[i], start_bracket=tuple(brackets[i]),
            up_sin=grids[i][: len(up_moved[i])], up_moved=up_moved[i],
            down_sin=np.array([x for x, _, _ in d]), down_regime=[r["regime"] for _, r, _ in d],
            down_state=states,
            down_velocity=np.array([r["mean_velocity"] if s in ("steady", "other") else math.nan
                                    for (_, r, _), s in zip(d, states)], dtype=float),
            down_launch=np.array([v for _, _, v in d]), stop_bracket=tuple(stop_br[i]),
            sin_theta_AB=ab, sin_theta_AB_err=ab_err, sin_theta_BC=bc, sin_theta_2=t2,
            notes=tuple(notes)))
    return out


def _ramp_up(bases, starts, up_step, refine, run):
    """`hysteresis`'s up ramps from rest: per base, the grid of sin theta, whether the ball
    moved at each inclination up to the first that it did, and the start bracket refined by
    `refine` bisections."""
    grids = []
    for s in starts:
        top = min(1.1 * s, 0.99)
        grids.append(np.round(np.arange(1, int(top / up_step) + 2) * up_step, 10))
    rows = run([rest_scenario(b, x) for b, g in zip(bases, grids) for x in g])
    up_moved, brackets = [], []
    i = 0
    for g in grids:
        moved = np.array([r["termination"] != "rest" for r in rows[i:i + len(g)]])
        i += len(g)
        if not moved.any():
            raise OrbitError(f"The ball at rest did not start up to sin_theta = {g[-1]:g} "
                             "(1.1 times the start angle from statics): see the rest test.")
        k = int(np.argmax(moved))
        up_moved.append(moved[: k + 1])
        brackets.append([float(g[k - 1]) if k else 0.0, float(g[k])])
    for _ in range(refine):
        mids = [0.5 * (lo + hi) for lo, hi in brackets]
        rows = run([rest_scenario(b, m) for b, m in zip(bases, mids)])
        for br, m, r in zip(brackets, mids, rows):
            br[1 if r["termination"] != "rest" else 0] = m
    return grids, up_moved, brackets


def _down_tops(bases, phases, down_from, down_step) -> list[float]:
    """The top of each base's down ramp: its `down_from`, or the largest multiple of
    `down_step` below 0.9 theta_2 (theta_BC without coexistence) of its phase boundary."""
    tops = []
    for b, ph, top in zip(bases, phases, down_from):
        if top is not None:
            tops.append(top)
            continue
        if ph is None:
            raise ParameterError("hysteresis without a phase boundary needs 'down_from', "
                                 "the top of the down ramp.")
        ref = ph.sin_theta_2 if math.isfinite(ph.sin_theta_2) else ph.sin_theta_BC
        if not math.isfinite(ref):
            raise OrbitError(f"At Phi = {b.phi:g} the phase search found no theta_BC: give "
                             "down_from, the top of the down ramp.")
        tops.append(max(down_step, math.floor(0.9 * ref / down_step - 1e-9) * down_step))
    return tops


def _ramp_down(bases, tops, down_step, line_balls, refine, run, store):
    """`hysteresis`'s down ramps from `tops`, each run from the last state of the one before:
    per base, the runs (sin theta, summary, launch speed), the inclination at which the ball
    stopped (None: it did not), the last inclination at which it moved, and the stop bracket
    refined by `refine` bisections."""
    n = len(bases)
    down = [[] for _ in range(n)]  # per base: (sin, summary, launch speed)
    state = [None] * n
    current = list(tops)
    first = [dataclasses.replace(b, sin_theta=float(t), line_balls=line_balls,
                                 section=True) for b, t in zip(bases, tops)]
    active = list(range(n))
    pending = {i: first[i] for i in active}
    stopped = [None] * n
    while active:
        scs = [pending[i] for i in active]
        rows = run(scs)
        nxt = []
        for i, sc, r in zip(active, scs, rows):
            down[i].append((float(sc.sin_theta), r, float(sc.vx0)))
            moving = r["regime"] != "A" and r["termination"] != "rest"
            if not moving:
                stopped[i] = float(sc.sin_theta)
                continue
            state[i] = _last_state(store.get_record(sc))
            current[i] = float(sc.sin_theta)
            x = round(current[i] - down_step, 10)
            if x < 0.5 * down_step:  # the last steps halve the inclination, down to 1e-4
                x = round(0.5 * current[i], 10)
            if x < 1e-4 or state[i] is None:
                continue
            try:
                pending[i] = _chained(bases[i], x, state[i], line_balls)
            except ParameterError:
                continue
            nxt.append(i)
        active = nxt
    stop_br = [[stopped[i] if stopped[i] is not None else 0.0, current[i]]
               for i in range(n)]
    for _ in range(refine):
        todo = [i for i in range(n) if stopped[i] is not None and state[i] is not None]
        if not todo:
            break
        scs = []
        for i in todo:
            lo, hi = stop_br[i]
            scs.append(_chained(bases[i], 0.5 * (lo + hi), state[i], line_balls))
        rows = run(scs)
        for i, sc, r in zip(todo, scs, rows):
            if r["regime"] != "A" and r["termination"] != "rest":
                stop_br[i][1] = float(sc.sin_theta)
                s_new = _last_state(store.get_record(sc))
                state[i] = s_new if s_new is not None else state[i]
            else:
                stop_br[i][0] = float(sc.sin_theta)
    return down, stopped, current, stop_br


def _coexistence_tol() -> float:
    from ..phase import Coexistence

    return Coexistence().tol


def plot_hysteresis_band(results: Sequence[Hysteresis], ax=None):
    """The stop-and-start band against Phi: the start angle (statics and simulated), the
    down ramp's stop and the phase search's theta_AB, theta_BC and theta_2; returns the axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5.6, 3.8))
    hs = sorted(results, key=lambda h: h.base.phi)
    phi = np.array([h.base.phi for h in hs])
    start = np.array([h.sin_start_simulated for h in hs])
    stop = np.array([h.sin_stop for h in hs])
    ax.fill_between(phi, stop, start, color="0.9", label="hysteresis band")
    fine = np.linspace(phi.min(), phi.max(), 100) if len(phi) > 1 else phi
    eps = hs[0].base.epsilon
    ax.plot(fine, (1 + eps) / (fine + 1), "-", color="C3", lw=0.8,
            label="start, statics (1+ε)/(Φ+1)")
    ax.plot(phi, start, "s", color="C3", ms=4, label="start from rest (simulated)")
    ax.plot(phi, stop, "o", color="C0", ms=4, label="stop, ramp down")
    for attr, style, label in (("sin_theta_AB", "x", "θ_AB (phase)"),
                               ("sin_theta_BC", "^", "θ_BC (phase)"),
                               ("sin_theta_2", "v", "θ_2 (phase)")):
        v = np.array([getattr(h, attr) for h in hs])
        if np.isfinite(v).any():
            ax.plot(phi, v, style, ms=4, mfc="none", label=label)
    ax.set_xlabel("Φ = R / r")
    ax.set_ylabel("sin θ")
    ax.set_ylim(0, None)
    ax.legend(fontsize=7)
    return ax
