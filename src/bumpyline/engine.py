"""`simulate(scenario) -> Run`: one run of a ball on a bumpy inclined line, and its measurements.

The engine packs a validated `Scenario` into arrays, drives the compiled kernel
(`bumpyline._kernel.advance`) in chunks, and turns the raw record into a frozen `Run`:
the regime (A, B, C), the steady mean velocity and its fluctuation, the impact table, the
windowed time series and the energy budget (Dippel, Batrouni & Wolf, PRE 1996, sec. III).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from . import _kernel as K
from .scenario import ParameterError, Scenario

__all__ = ["Run", "simulate", "build_line", "IMPACT_DTYPE", "WINDOW_DTYPE", "SECTION_DTYPE",
           "MODEL_VERSION", "SimulationError"]

#: Bumped whenever a change alters the numbers a run produces (the sweep store keys on it).
MODEL_VERSION = "4"

#: Line balls generated uphill of the starting ball (index 0), beyond the ball's reach.
BACK_MARGIN = 50
#: The window table is kept below this many rows (at least 2): when full, neighbouring windows
#: merge in pairs and the window length doubles, so memory stays bounded however long the run
#: (2**16 rows: 4.7 MB; at the paper's default point they hold 315 s of simulated time, more
#: than the default max_time, before a merge).
MAX_WINDOWS = 1 << 16
#: Rows of the impact and section tables at the start; each doubles whenever it is full.
INITIAL_IMPACT_ROWS = 256
#: A drift of the steady v_x (last third against first) counts only beyond this many standard
#: errors, besides exceeding Scenario.drift_tol.
DRIFT_SIGMAS = 3.0
#: Kernel steps per call (sets how often the progress bar updates: ~10 ms of work).
CHUNK_STEPS = 1 << 18

IMPACT_DTYPE = np.dtype([
    ("t", "f8"), ("line_ball", "i8"), ("gamma", "f8"), ("v_n", "f8"), ("v_t", "f8"),
    ("omega", "f8"), ("flight_time", "f8"), ("contact_duration", "f8"),
])
"""One row per impact (the start of a contact with a line ball not touched the step before).

t (s), line_ball (index; 0 is the ball the run starts on), gamma (impact angle, rad, negative
on the uphill side of the line ball), v_n = v.n and v_t = v.s just before impact (m/s; n points
from the line-ball centre to the ball's, s = (n_y, -n_x); v_n < 0 approaching), omega (rad/s),
flight_time (s since the ball last touched no line ball; 0 when another contact was on),
contact_duration (s; NaN for a contact still on when the run ended)."""

WINDOW_DTYPE = np.dtype([
    ("t", "f8"), ("duration", "f8"), ("x", "f8"), ("y", "f8"), ("phi", "f8"),
    ("vx", "f8"), ("vy", "f8"), ("omega", "f8"), ("contact", "f8"),
])
"""One row per averaging window: end time t (s), duration (s), position x, y (m) and rotation
angle phi (rad) at its end, time averages of vx, vy (m/s) and omega (rad/s), and the fraction of
the window with a contact."""

class SimulationError(ParameterError):
    """A run that cannot go on, caused by its inputs (the ball passed through the line, the
    state became non-finite, a table cannot grow); the message is one line naming the cause."""


SECTION_DTYPE = np.dtype([
    ("t", "f8"), ("line_ball", "i8"), ("v_x", "f8"), ("v_y", "f8"), ("omega", "f8"),
    ("height", "f8"), ("contacts", "i8"), ("direction", "i8"),
])
"""One row each time the ball's centre passes above the top of a line ball (x = the line ball's
x), in either direction (`simulate(..., record_section=True)`): t (s), line_ball (index; 0 is
the ball the run starts on), v_x, v_y (m/s) and omega (rad/s) at that instant, height =
y - (R + r) (m: the centre's height above its height touching the top; negative when it presses
into it), contacts (line balls in contact during the step of the crossing; 0 in flight) and
direction (+1 downhill, -1 uphill).  Exact in the hybrid's flights; interpolated on the Gear
polynomial of the step (fifth order) for Gear and the hybrid's contacts, second order for
Verlet (docs: the kernel module's docstring)."""

_TABLES = {K.GROW_IMPACTS: "impact", K.GROW_WINDOWS: "window", K.GROW_SECTION: "section"}

_TERMINATION = {
    K.DONE_LINE: "line_balls",
    K.DONE_TIME: "max_time",
    K.AT_REST: "rest",
    K.RUNAWAY: "runaway",
    K.LINE_END: "line_end",
}


def build_line(scenario: Scenario) -> tuple[np.ndarray, int]:
    """Centres (m) of the line balls along x, and the index of the ball the run starts on.

    Ball `i0` sits at x = 0.  Neighbouring centres are 2 r (1 + eps_k) apart; eps_k = epsilon
    for the regular line, uniform on [0, epsilon_max] for the disordered one.  The gaps downhill
    of ball 0 come from their own random stream, in order, so a longer run sees the same line.
    """
    s = scenario
    forward = s.line_balls + int(math.ceil(s.phi)) + 4
    back = BACK_MARGIN + int(math.ceil(s.phi))
    x = np.empty(back + 1 + forward)
    x_f = x[back + 1:]  # built in place: a long line needs no temporary copies
    if s.disordered:
        fwd_seq, back_seq = np.random.SeedSequence(s.seed).spawn(2)
        x_f[:] = np.random.default_rng(fwd_seq).uniform(0.0, s.epsilon_max, forward)
        eps_b = np.random.default_rng(back_seq).uniform(0.0, s.epsilon_max, back)
    else:
        x_f[:] = s.epsilon
        eps_b = np.full(back, s.epsilon)
    x_f += 1.0
    x_f *= 2.0 * s.r  # the gaps 2 r (1 + eps)
    np.cumsum(x_f, out=x_f)
    x[back] = 0.0
    x[:back] = -np.cumsum(2.0 * s.r * (1.0 + eps_b))[::-1]
    return x, back


@dataclass(frozen=True, eq=False)
class Run:
    """The result of `simulate`: what the run measured (SI units), and its raw record.

    Attributes
    ----------
    scenario : Scenario
    regime : str
        "A" (came to rest, or trapped with a steady v_x below rest_speed), "B" (steady motion)
        or "C" (a runaway flight, or v_x drifting up by more than drift_tol); docs/model.md.
    termination : str
        Why the run ended: "line_balls", "max_time", "rest", "runaway" or "line_end".
    steady : bool
        True when the windowed v_x of the steady part shows no drift beyond drift_tol.
    mean_velocity : float
        m/s: in regime B the steady v̄, the duration-weighted mean of the windowed v_x after the
        transient; otherwise the last window's v_x.
    steady_velocity : float
        m/s: the mean windowed v_x after the transient whatever the regime (NaN if none).
    velocity_std : float
        m/s: standard deviation of the windowed v_x after the transient.
    mean_omega_R : float
        m/s: -mean(omega) R after the transient, the rolling speed (positive rolling downhill);
        equal to v̄ for rolling without slip.
    impacts_per_line_ball, contact_fraction : float
        Impacts per line ball passed and the fraction of time with a contact, after the transient.
    line_balls_passed : int
    steps, simulated_time, wall_time : int, float, float
        MD timesteps done (for the hybrid integrator: inside contacts only), s, s.
    flights : int
        Free flights done in closed form (hybrid integrator; 0 otherwise).
    impacts : numpy structured array of IMPACT_DTYPE
    windows : numpy structured array of WINDOW_DTYPE
    transient_windows : int
        Number of leading windows treated as the transient.
    energy : dict
        J: kinetic_translational, kinetic_rotational, potential (relative to the start),
        elastic (in the contact springs), dissipated_normal, dissipated_tangential, initial,
        balance_error (final total + dissipated - initial).
    max_flight : float
        Longest flight, m (horizontal distance between losing and regaining contact).
    line_x : ndarray
        Line-ball centres, m (index `line_origin` is ball 0).
    section : numpy structured array of SECTION_DTYPE, or None
        The crossings above the line-ball tops, with `simulate(..., record_section=True)`.
    """

    scenario: Scenario
    regime: str
    termination: str
    steady: bool
    mean_velocity: float
    steady_velocity: float
    velocity_std: float
    mean_vy: float
    mean_omega_R: float
    impacts_per_line_ball: float
    contact_fraction: float
    line_balls_passed: int
    steps: int
    flights: int
    simulated_time: float
    wall_time: float
    impacts: np.ndarray
    windows: np.ndarray
    transient_windows: int
    energy: dict
    max_flight: float
    final: dict
    window_merges: int
    line_x: np.ndarray
    line_origin: int
    section: np.ndarray | None = None

    @property
    def steady_windows(self) -> np.ndarray:
        """The windows after the transient."""
        return self.windows[self.transient_windows:]

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.wall_time if self.wall_time > 0 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """The summary as a JSON-ready dict (the keys of `bumpyline run --json`)."""
        s = self.scenario
        d = {
            "regime": self.regime,
            "termination": self.termination,
            "steady": self.steady,
            "mean_velocity": self.mean_velocity,
            "steady_velocity": self.steady_velocity,
            "velocity_std": self.velocity_std,
            "mean_vy": self.mean_vy,
            "mean_omega_R": self.mean_omega_R,
            "impacts_per_line_ball": self.impacts_per_line_ball,
            "contact_fraction": self.contact_fraction,
            "collision_time": s.collision_time,
            "slip_time": s.slip_time,
            "gamma_n": s.gamma_n,
            "dt": s.timestep,
            "steps": self.steps,
            "flights": self.flights,
            "simulated_time": self.simulated_time,
            "wall_time": self.wall_time,
            "steps_per_second": self.steps_per_second,
            "line_balls_passed": self.line_balls_passed,
            "n_impacts": int(len(self.impacts)),
            "max_flight": self.max_flight,
            "energy": dict(self.energy),
            "scenario": s.to_dict(),
        }
        return {k: _jsonable(v) for k, v in d.items()}

    def __repr__(self) -> str:
        return (f"Run(regime={self.regime!r}, mean_velocity={self.mean_velocity:.6g}, "
                f"steps={self.steps}, scenario={self.scenario!r})")


def _jsonable(v):
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def launch_position(s: Scenario, line_x: np.ndarray, i0: int) -> tuple[float, float]:
    """Just in contact (zero overlap) on top of line ball 0, or in the valley after it, m."""
    if s.start == "top":
        return float(line_x[i0]), s.R + s.r
    half = 0.5 * (line_x[i0 + 1] - line_x[i0])
    return float(line_x[i0] + half), math.sqrt((s.R + s.r) ** 2 - half**2)


def _pack(scenario: Scenario, line_x: np.ndarray, i0: int, record_impacts: bool = True,
          record_section: bool = False):
    """The kernel's parameter array and its state at t = 0 (prm, st, ist)."""
    s = scenario
    cos_t = math.sqrt(1.0 - s.sin_theta**2)
    prm = np.zeros(K.NP)
    prm[K.P_R] = s.R
    prm[K.P_RL] = s.r
    prm[K.P_INV_M] = 1.0 / s.mass
    prm[K.P_INV_J] = 1.0 / s.moment_of_inertia
    prm[K.P_KN] = s.k_n
    prm[K.P_GN] = s.gamma_n
    prm[K.P_GS] = s.gamma_s
    prm[K.P_MU] = s.mu
    prm[K.P_GX] = s.g * s.sin_theta
    prm[K.P_GY] = -s.g * cos_t
    dt = s.timestep
    prm[K.P_DT] = dt
    prm[K.P_REST_V2] = s.rest_speed**2
    prm[K.P_REST_T] = s.rest_time
    prm[K.P_RUNAWAY] = s.runaway_flight * s.pitch
    prm[K.P_TMAX] = s.max_time
    prm[K.P_XSTOP] = line_x[i0 + s.line_balls]
    prm[K.P_WTIME] = s.window * dt
    prm[K.P_SCHEME] = {"gear": K.SCHEME_GEAR, "verlet": K.SCHEME_VERLET,
                       "hybrid": K.SCHEME_HYBRID}[s.integrator]
    pitch_min, pitch_max = _pitch_range(line_x)
    prm[K.P_PITCH_MIN] = pitch_min
    half_max = 0.5 * pitch_max
    reach = s.R + s.r
    prm[K.P_Y_FLOOR] = math.sqrt(max(reach**2 - half_max**2, 0.0))
    prm[K.P_Y_LO] = prm[K.P_Y_FLOOR] - 0.05 * reach
    prm[K.P_HALF_WIDTH] = math.sqrt(max(reach**2 - prm[K.P_Y_LO] ** 2, 0.0))
    # centres in an open interval of length 2 (R + r), plus one on each side: the most line
    # balls a step can start or end contacts with (the kernel's per-step event buffers)
    prm[K.P_SLOTS] = int(2.0 * reach / prm[K.P_PITCH_MIN]) + 3
    prm[K.P_RECORD] = ((K.RECORD_IMPACTS if record_impacts else 0)
                       | (K.RECORD_SECTION if record_section else 0))
    # beyond this overlap the ball is passing through the line (kernel docstring)
    prm[K.P_XI_STOP] = K.OVERLAP_STOP * min(s.r, reach - half_max)
    prm[K.P_Y_DEEP] = reach - prm[K.P_XI_STOP]

    st = np.zeros(K.NS)
    ist = np.zeros(K.NIS, dtype=np.int64)
    x, y = launch_position(s, line_x, i0)
    st[K.S_X + 0], st[K.S_X + 1] = x, s.vx0 * dt
    st[K.S_Y + 0], st[K.S_Y + 1] = y, s.vy0 * dt
    st[K.S_P + 1] = s.omega0 * dt
    # second derivatives: the free-flight accelerations (gravity only, no torque)
    st[K.S_X + 2] = 0.5 * dt * dt * prm[K.P_GX]
    st[K.S_Y + 2] = 0.5 * dt * dt * prm[K.P_GY]
    st[K.S_LIFTOFF_X] = x
    ist[K.I_KLO] = i0
    ist[K.I_KSEC] = int(np.searchsorted(line_x, x, side="right")) - 1
    return prm, st, ist


class KernelState(NamedTuple):
    """The kernel's arrays: the line, the parameters, the state and the tables it fills."""

    line_x: np.ndarray  # line-ball centres, m
    i0: int  # index of the ball the run starts on
    prm: np.ndarray  # parameters (K.P_*)
    st: np.ndarray  # float state (K.S_*)
    ist: np.ndarray  # int state (K.I_*)
    active_row: np.ndarray  # per line ball: the impact row of its open contact, or -1 (int32)
    imp: np.ndarray  # impact table (K.C_* columns), grown as needed
    win: np.ndarray  # window table (K.W_* columns), grown or merged as needed
    sec: np.ndarray  # section table (K.SC_* columns), grown as needed


def _pitch_range(line_x: np.ndarray, block: int = 1 << 16) -> tuple[float, float]:
    """Smallest and largest distance between neighbouring centres, m (in blocks, so that a long
    line needs no temporary copy of its size)."""
    lo, hi = math.inf, -math.inf
    for i in range(0, line_x.shape[0] - 1, block):
        gaps = np.diff(line_x[i: i + block + 1])
        lo, hi = min(lo, float(gaps.min())), max(hi, float(gaps.max()))
    return lo, hi


def initial_state(scenario: Scenario, record_impacts: bool = True,
                  record_section: bool = False) -> KernelState:
    """The kernel's arrays at t = 0 (see KernelState).  A table that is not recorded has a
    single row that is never written (impacts are still counted)."""
    line_x, i0 = build_line(scenario)
    prm, st, ist = _pack(scenario, line_x, i0, record_impacts, record_section)
    # int32 (4 bytes a line ball): an impact table of 2**31 rows would need 137 GB
    active_row = np.full(line_x.shape[0], -1, dtype=np.int32)
    imp = np.empty((INITIAL_IMPACT_ROWS if record_impacts else 1, K.NI))
    # all MAX_WINDOWS rows at once: memory the run never writes is never touched (not resident)
    win = np.empty((MAX_WINDOWS, K.NW))
    sec = np.empty((INITIAL_IMPACT_ROWS if record_section else 1, K.NSC))
    return KernelState(line_x, i0, prm, st, ist, active_row, imp, win, sec)


def simulate(scenario: Scenario, progress: bool | None = None, *,
             record_impacts: bool = True, record_section: bool = False) -> Run:
    """Run one scenario to its end and return its measurements.

    In pseudocode (HOOMD's Simulation.run states its order the same way)::

        build the line (regular, or disordered from `seed`), place the ball on line ball 0
        load the compiled kernel; start the clock (wall_time excludes the loading)
        repeat, in chunks of CHUNK_STEPS, until a stop condition:
            for each timestep:
                predict (Gear) / drift (Verlet)
                for each line ball within reach R + r:           # O(1), not O(line length)
                    overlap -> normal and tangential forces, dissipation
                    contact starts -> record an impact (velocities before the force acts)
                    contact ends   -> record its duration
                correct (Gear) / kick (Verlet)
                accumulate the window; close it every `window` steps
                stop at rest, at a runaway flight, past `line_balls` balls or at `max_time`
            grow a full impact table; grow the window table, or merge its windows in pairs
            (doubling the window length) once it has MAX_WINDOWS rows
        classify the regime and average the windows after the transient

    Parameters
    ----------
    scenario : Scenario
    progress : bool or None
        Show a progress bar on stderr.  None: only when stderr is a terminal and the run
        lasts more than a second.
    record_impacts : bool, default True
        Keep the impact table.  Without it (long runs) impacts are still counted, `impacts`
        is empty and `impacts_per_line_ball` NaN; the trajectory is the same.
    record_section : bool, default False
        Record the section, the state each time the ball passes above a line ball's top, into
        `Run.section` (SECTION_DTYPE; None when off).  The trajectory is the same.

    Returns
    -------
    Run

    Raises
    ------
    SimulationError
        When the run cannot go on: the ball passed through the line (an overlap beyond the
        kernel's limit, half a line-ball radius: k_n too soft for the load), the state became
        non-finite, or a table cannot grow.  Ctrl-C (KeyboardInterrupt) propagates: nothing
        is returned.
    """
    raw = _integrate(scenario, progress, record_impacts=record_impacts,
                     record_section=record_section)
    run = _measure(scenario, raw.line_x, raw.i0, raw.prm, raw.st, raw.ist,
                   raw.imp if record_impacts else None, raw.win, raw.termination,
                   raw.wall_time, raw.merges)
    if record_section:
        run = dataclasses.replace(run, section=_section_table(raw.sec, raw.i0))
    return run


def _section_table(sec: np.ndarray, i0: int) -> np.ndarray:
    """The kernel's section rows as a SECTION_DTYPE array, line balls counted from ball 0."""
    out = np.empty(len(sec), dtype=SECTION_DTYPE)
    for name, col in zip(SECTION_DTYPE.names, range(K.NSC)):
        out[name] = sec[:, col]
    out["line_ball"] -= i0
    return out


class _Raw(NamedTuple):
    """The kernel's arrays at the end of a run, and how the run ended."""

    line_x: np.ndarray
    i0: int
    prm: np.ndarray
    st: np.ndarray
    ist: np.ndarray
    imp: np.ndarray  # the recorded impact rows (none without impact recording)
    win: np.ndarray  # the window rows
    sec: np.ndarray  # the section rows (none without section recording)
    termination: str
    wall_time: float  # s, the kernel's chunks and the table growth, not the kernel's loading
    merges: int  # times the windows were merged in pairs
    load_time: float  # s, loading the compiled kernel (a zero-step call before the clock)


def _integrate(scenario: Scenario, progress: bool | None = None, *,
               record_impacts: bool = True, record_section: bool = False) -> _Raw:
    """Drive the kernel from t = 0 to a stop condition, growing or merging its tables."""
    if MAX_WINDOWS < 2:
        raise ValueError(f"MAX_WINDOWS must be at least 2, not {MAX_WINDOWS}")
    s = scenario
    line_x, i0, prm, st, ist, active_row, imp, win, sec = initial_state(s, record_impacts,
                                                                       record_section)
    advance = K.advance_section if record_section else K.advance
    merges = 0
    bar = None
    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=s.line_balls, unit="ball", desc="line balls", delay=1.0,
                   file=sys.stderr, leave=False)
    # load the compiled kernel (from numba's cache: ~0.3 s) before the clock starts
    loading = time.perf_counter()
    advance(st, ist, prm, line_x, active_row, imp, win, sec, 0)
    start = time.perf_counter()
    last_request = None
    try:
        while True:
            status = advance(st, ist, prm, line_x, active_row, imp, win, sec, CHUNK_STEPS)
            if status in (K.GROW_IMPACTS, K.GROW_WINDOWS, K.GROW_SECTION):
                # a request that comes back unchanged would loop forever: refuse it
                request = (status, int(ist[K.I_STEP]), float(st[K.S_T]), int(ist[K.I_NIMP]),
                           int(ist[K.I_NWIN]), int(ist[K.I_NSEC]), imp.shape[0], win.shape[0],
                           sec.shape[0], float(prm[K.P_WTIME]))
                if request == last_request:
                    raise SimulationError(
                        f"The kernel's {_TABLES[status]} table could not make room for "
                        f"{int(ist[K.I_NEED])} more rows.")
                last_request = request
                if status == K.GROW_IMPACTS:
                    imp = _grown(imp, int(ist[K.I_NIMP]), int(ist[K.I_NIMP] + ist[K.I_NEED]),
                                 "impact", "run with record_impacts=False")
                elif status == K.GROW_SECTION:
                    sec = _grown(sec, int(ist[K.I_NSEC]), int(ist[K.I_NSEC] + ist[K.I_NEED]),
                                 "section", "run with record_section=False")
                elif int(ist[K.I_NWIN] + ist[K.I_NEED]) <= MAX_WINDOWS:
                    win = _grown(win, int(ist[K.I_NWIN]), int(ist[K.I_NWIN] + ist[K.I_NEED]),
                                 "window", "", MAX_WINDOWS)
                else:  # full: neighbouring windows merge in pairs, the window length doubles
                    ist[K.I_NWIN] = _merge_pairs_in_place(win, int(ist[K.I_NWIN]))
                    prm[K.P_WTIME] *= 2.0
                    merges += 1
                continue
            if status != K.RUNNING:
                if status not in _TERMINATION:
                    raise _failure(status, s, line_x, i0, prm, st, ist)
                termination = _TERMINATION[status]
                break
            if bar is not None:
                passed = int(np.searchsorted(line_x, st[K.S_X], side="right")) - 1 - i0
                bar.n = max(0, min(passed, s.line_balls))
                bar.refresh()
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    n_imp = int(ist[K.I_NIMP]) if record_impacts else 0
    return _Raw(line_x, i0, prm, st, ist, imp[:n_imp], win[: ist[K.I_NWIN]],
                sec[: ist[K.I_NSEC]], termination, wall, merges, start - loading)


def _failure(status, s: Scenario, line_x, i0, prm, st, ist) -> SimulationError:
    """The error for a kernel status that ends a run without a result."""
    if status == K.THROUGH_LINE:
        xi = st[K.S_STOP_OVERLAP]
        speed = math.hypot(st[K.S_X + 1], st[K.S_Y + 1]) / prm[K.P_DT]
        return SimulationError(
            f"The ball passed through the line: k_n is too soft for this load (an overlap of "
            f"{xi:.3g} m = {xi / s.r:.3g} r at t = {st[K.S_T]:.4g} s, beyond the limit of "
            f"{prm[K.P_XI_STOP]:.3g} m = {prm[K.P_XI_STOP] / s.r:.3g} r; k_n = {s.k_n:.4g} N/m "
            f"holds the weight M g = {s.mass * s.g:.4g} N at an overlap M g / k_n = "
            f"{s.mass * s.g / s.k_n:.3g} m, and an impact at the ball's speed {speed:.4g} m/s "
            f"overlaps by about v sqrt(M / k_n) = {speed * math.sqrt(s.mass / s.k_n):.3g} m).")
    if status == K.NONFINITE:
        return SimulationError(
            f"The ball's state became non-finite at t = {st[K.S_T]:.6g} s (x = {st[K.S_X]:.6g} m, "
            f"y = {st[K.S_Y]:.6g} m, after {int(ist[K.I_STEP])} steps of dt = "
            f"{prm[K.P_DT]:.4g} s): the integration overflowed for these inputs.")
    if status == K.BUFFER_FULL:
        return SimulationError(
            f"More than {int(prm[K.P_SLOTS])} line balls started or ended a contact with the "
            f"ball at once (t = {st[K.S_T]:.6g} s); the kernel's event buffer is sized for the "
            f"line balls within reach R + r = {s.R + s.r:.4g} m.")
    return SimulationError(f"The kernel stopped with status {status} at t = {st[K.S_T]:.6g} s.")


def _grown(table: np.ndarray, n: int, rows: int, what: str, hint: str,
           most: int | None = None) -> np.ndarray:
    """A copy of table's first n rows in a table of at least `rows` rows (twice as many, up to
    `most`); SimulationError if memory does not allow it."""
    size = max(2 * table.shape[0], rows)
    if most is not None:
        size = min(size, most)
    try:
        bigger = np.empty((size, table.shape[1]))
    except MemoryError:
        gb = size * table.shape[1] * 8 / 1e9
        raise SimulationError(f"The {what} table cannot grow to {size} rows ({gb:.3g} GB): "
                              f"out of memory{'; ' + hint if hint else ''}.") from None
    bigger[:n] = table[:n]
    return bigger


def _merge_pairs(w: np.ndarray) -> np.ndarray:
    """Merge neighbouring windows in pairs, duration-weighted; an odd last window joins the
    pair before it, so that no window's time is lost."""
    out = w.copy()
    return out[: _merge_pairs_in_place(out, len(out))]


def _merge_pairs_in_place(win: np.ndarray, n: int, block: int = 4096) -> int:
    """`_merge_pairs` of win[:n] written into win[:m]; returns m.  Block by block, so that the
    temporaries stay small (large ones, freed and allocated again at every merge, fragment
    the heap)."""
    if n < 2:
        return n
    m = n // 2
    for j in range(0, m, block):
        k = min(j + block, m)
        win[j:k] = _merge(win[2 * j: 2 * k: 2], win[2 * j + 1: 2 * k: 2])
    if n % 2:
        win[m - 1: m] = _merge(win[m - 1: m], win[n - 1: n])
    return m


def _merge(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows a[i] and b[i] (b the later) as one window each: b's end, the summed duration and
    the duration-weighted averages."""
    out = b.copy()
    da, db = a[:, K.W_DUR], b[:, K.W_DUR]
    dur = da + db
    out[:, K.W_DUR] = dur
    for c in (K.W_VX, K.W_VY, K.W_OMEGA, K.W_CONTACT):
        out[:, c] = (a[:, c] * da + b[:, c] * db) / dur
    return out


def _recent_mean_vx(windows: np.ndarray) -> float:
    """Duration-weighted mean windowed v_x over the last quarter of the run's time, m/s."""
    t_end = windows["t"][-1]
    recent = windows[windows["t"] >= t_end - 0.25 * t_end]
    return float((recent["vx"] * recent["duration"]).sum() / recent["duration"].sum())


def _batch_mean_se(w: np.ndarray, batches: int = 5) -> tuple[float, float]:
    """Duration-weighted mean of the windowed v_x and its standard error by batch means.

    The windows are split into `batches` consecutive batches of about equal duration; the
    standard error is the spread of the batch means over sqrt(batches - 1).  Neighbouring
    windows are correlated (the motion repeats on each line ball), which batches absorb.
    """
    dur = w["duration"]
    mean = float((w["vx"] * dur).sum() / dur.sum())
    if len(w) < 2 * batches:
        return mean, float("inf")
    edges = np.linspace(0.0, dur.sum(), batches + 1)
    which = np.minimum(np.searchsorted(edges, np.cumsum(dur) - 0.5 * dur, side="right") - 1,
                       batches - 1)
    bm = np.array([(w["vx"][which == i] * dur[which == i]).sum() / dur[which == i].sum()
                   for i in range(batches)])
    return mean, float(bm.std(ddof=1) / math.sqrt(batches))


def _weighted_mean_std(values, weights):
    wsum = weights.sum()
    mean = float((values * weights).sum() / wsum)
    var = float((weights * (values - mean) ** 2).sum() / wsum)
    return mean, math.sqrt(max(var, 0.0))


def _measure(s, line_x, i0, prm, st, ist, imp, win, termination, wall, merges) -> Run:
    n_imp = 0 if imp is None else len(imp)
    n_win = len(win)
    impacts = np.empty(n_imp, dtype=IMPACT_DTYPE)
    for name, col in zip(IMPACT_DTYPE.names, range(K.NI)):
        if n_imp:
            impacts[name] = imp[:n_imp, col]
    impacts["line_ball"] -= i0
    windows = np.empty(n_win, dtype=WINDOW_DTYPE)
    for name, col in zip(WINDOW_DTYPE.names, range(K.NW)):
        windows[name] = win[:n_win, col]

    dt = prm[K.P_DT]
    x, y, phi = st[K.S_X], st[K.S_Y], st[K.S_P]
    vx, vy, w = st[K.S_X + 1] / dt, st[K.S_Y + 1] / dt, st[K.S_P + 1] / dt
    t = st[K.S_T]
    x_start = line_x[i0]
    x_launch, y_launch = launch_position(s, line_x, i0)
    passed = int(np.searchsorted(line_x, x, side="right")) - 1 - i0
    passed = max(passed, 0)

    # transient: the windows before the ball passed `transient_line_balls` line balls
    n_tr = min(s.transient_line_balls, s.line_balls // 2)
    x_tr = line_x[i0 + n_tr]
    # windows["x"] is not monotonic (the ball can roll back): the first window that reached x_tr
    reached = np.nonzero(windows["x"] >= x_tr)[0]
    first = int(reached[0]) + 1 if len(reached) else n_win
    if n_tr == 0:
        first = 0
    steady_w = windows[first:]
    nan = float("nan")
    if len(steady_w):
        dur = steady_w["duration"]
        v_mean, v_std = _weighted_mean_std(steady_w["vx"], dur)
        vy_mean = float((steady_w["vy"] * dur).sum() / dur.sum())
        omega_r = -float((steady_w["omega"] * dur).sum() / dur.sum()) * s.R
        contact = float((steady_w["contact"] * dur).sum() / dur.sum())
        t_steady = float(steady_w["t"][0] - steady_w["duration"][0])
        balls_steady = passed - n_tr
        n_imp_steady = int(np.count_nonzero(impacts["t"] >= t_steady))
        per_ball = n_imp_steady / balls_steady if balls_steady > 0 and imp is not None else nan
    else:
        v_mean = v_std = vy_mean = omega_r = per_ball = nan
        contact = st[K.S_CONTACT_TIME] / t if t > 0 else nan

    # drift of the steady part: last third against first third, by time.  It counts when it
    # exceeds drift_tol of v̄ and DRIFT_SIGMAS standard errors of the difference (batch means
    # within each third), so that the noise of a short run is not taken for a trend.
    drift = 0.0
    significant = False
    if len(steady_w) >= 6:
        tt = steady_w["t"]
        t0, t1 = tt[0], tt[-1]
        a = steady_w[tt <= t0 + (t1 - t0) / 3.0]
        b = steady_w[tt >= t1 - (t1 - t0) / 3.0]
        ma, sa = _batch_mean_se(a)
        mb, sb = _batch_mean_se(b)
        scale = abs(v_mean) if abs(v_mean) > 0 else 1.0
        drift = (mb - ma) / scale
        significant = abs(mb - ma) > DRIFT_SIGMAS * math.hypot(sa, sb)
    steady = len(steady_w) >= 6 and not (abs(drift) > s.drift_tol and significant)

    if termination == "rest":
        regime = "A"
    elif termination == "runaway":
        regime = "C"
    elif len(steady_w) and abs(v_mean) < s.rest_speed:
        regime = "A"  # trapped: oscillating in place without coming to rest (e.g. e_n = 1)
    elif not len(steady_w) and n_win and abs(_recent_mean_vx(windows)) < s.rest_speed:
        # trapped before the end of the transient, never at rest: a ball chattering in a
        # valley (seen at e_n = 0.1, small theta, whose instantaneous speed keeps crossing
        # rest_speed while its windowed v_x stays near 1e-4 m/s)
        regime = "A"
    elif drift > s.drift_tol and significant:
        regime = "C"
    else:
        regime = "B"
    last_vx = float(windows["vx"][-1]) if n_win else vx
    mean_velocity = v_mean if regime == "B" else last_vx

    m, j = s.mass, s.moment_of_inertia
    gx, gy = prm[K.P_GX], prm[K.P_GY]
    e0 = 0.5 * m * (s.vx0**2 + s.vy0**2) + 0.5 * j * s.omega0**2
    ek = 0.5 * m * (vx * vx + vy * vy)
    er = 0.5 * j * w * w
    ep = -m * (gx * (x - x_launch) + gy * (y - y_launch))
    ee = K.elastic_energy(x, y, s.R, s.r, s.k_n, line_x, int(ist[K.I_KLO]))
    dn, dtg = st[K.S_DISS_N], st[K.S_DISS_T]
    energy = {
        "initial": e0,
        "kinetic_translational": ek,
        "kinetic_rotational": er,
        "potential": ep,
        "elastic": ee,
        "dissipated_normal": dn,
        "dissipated_tangential": dtg,
        "balance_error": ek + er + ep + ee + dn + dtg - e0,
    }
    final = {"x": x - x_start, "y": y, "phi": phi, "vx": vx, "vy": vy, "omega": w}
    return Run(
        scenario=s, regime=regime, termination=termination, steady=bool(steady),
        mean_velocity=float(mean_velocity), steady_velocity=float(v_mean),
        velocity_std=float(v_std), mean_vy=float(vy_mean), mean_omega_R=float(omega_r),
        impacts_per_line_ball=float(per_ball), contact_fraction=float(contact),
        line_balls_passed=passed, steps=int(ist[K.I_STEP]), flights=int(ist[K.I_NFLIGHT]),
        simulated_time=float(t),
        wall_time=float(wall), impacts=impacts, windows=windows, transient_windows=first,
        energy={k: float(v) for k, v in energy.items()}, max_flight=float(st[K.S_MAX_FLIGHT]),
        final=final, window_merges=merges, line_x=line_x - x_start, line_origin=i0,
    )

