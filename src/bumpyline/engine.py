"""`simulate(scenario) -> Run`: one run of a ball on a bumpy inclined line.

The engine packs a validated `Scenario` into arrays, drives the compiled kernel
(`bumpyline._kernel.advance`) in chunks, and turns what the kernel recorded into a
`bumpyline.analysis.Record` (windowed time series, impact table, final state, energy counters,
termination), which `bumpyline.analysis.measure` analyses into the regime (A, B, C), the steady
mean velocity and its fluctuation (Dippel, Batrouni & Wolf, PRE 1996, sec. III).  The `Run`
it returns holds both.
"""

from __future__ import annotations

import math
import sys
import time
from typing import NamedTuple

import numpy as np

from . import _kernel as K
from .analysis import IMPACT_DTYPE, SECTION_DTYPE, WINDOW_DTYPE, Record, Run, measure
from .codec import stored_record
from .line import build_line, launch_position
from .scenario import ParameterError, Scenario

__all__ = ["Run", "Record", "simulate", "build_line", "IMPACT_DTYPE", "WINDOW_DTYPE",
           "SECTION_DTYPE", "MODEL_VERSION", "SimulationError", "provenance", "flight_bound",
           "runaway_length", "section_rows"]

#: Bumped whenever a change alters the numbers a run produces (the sweep store keys on it).
MODEL_VERSION = "6"

#: The window table is kept below this many rows (at least 2): when full, neighbouring windows
#: merge in pairs and the window length doubles, so memory stays bounded however long the run
#: (2**16 rows: 4.7 MB; at the paper's default point they hold 315 s of simulated time, more
#: than the default max_time, before a merge).
MAX_WINDOWS = 1 << 16
#: Rows of the impact and section tables at the start; each doubles whenever it is full.
INITIAL_IMPACT_ROWS = 256
#: Kernel steps per call (sets how often the progress bar updates: ~10 ms of work).
CHUNK_STEPS = 1 << 18


class SimulationError(ParameterError):
    """A run that cannot go on, caused by its inputs (the ball passed through the line, the
    state became non-finite, a table cannot grow); the message is one line naming the cause."""


#: The engine's column of the window table after the kernel's K.NW: the duration-weighted
#: mean of the squared v_x of the `window`-step windows a row is made of (WINDOW_DTYPE's vx2),
#: filled by the engine before windows merge, so that the spread of v_x stays exact.
W_VX2 = K.NW

_TABLES = {K.GROW_IMPACTS: "impact", K.GROW_WINDOWS: "window", K.GROW_SECTION: "section"}

_TERMINATION = {
    K.DONE_LINE: "line_balls",
    K.DONE_TIME: "max_time",
    K.AT_REST: "rest",
    K.RUNAWAY: "runaway",
    K.LINE_END: "line_end",
}


def flight_bound(speed: float, *, g: float, sin_theta: float, drop: float) -> float:
    """The longest flight (m, along the line) of a ball that leaves contact at a speed of at
    most `speed` (m/s) and lands at most `drop` (m) below its lift-off height.

    In the frame of the line the ball in flight is a projectile with the acceleration
    (g sin theta, -g cos theta).  It lands at the latest when its centre has dropped by
    `drop`, after T = (v + sqrt(v^2 + 2 g cos theta drop)) / (g cos theta) (the upward lift-off
    at the full speed v is the longest case), and covers at most v T + g sin theta T^2 / 2
    along the line in that time.  inf without gravity normal to the line.
    """
    gc = g * math.sqrt(max(1.0 - sin_theta * sin_theta, 0.0))
    if gc <= 0.0:
        return math.inf
    v = abs(speed)
    t = (v + math.sqrt(v * v + 2.0 * gc * max(drop, 0.0))) / gc
    return v * t + 0.5 * g * sin_theta * t * t


def runaway_length(scenario: Scenario, line_x: np.ndarray | None = None) -> float:
    """The flight length (m) at which a run stops as a runaway (docs/model.md, "The runaway
    stop"): the larger of `runaway_flight` pitches and the longest flight (`flight_bound`) of a
    ball whose speed never exceeded `runaway_speedup` times its launch speed
    (`Scenario.launch_speed`).

    A ball's centre is at most R + r above the line's axis when a contact ends (on top of a
    line ball) and at least y_floor, the height in the widest valley, when one begins, so a
    flight drops by at most R + r - y_floor.  Hence a flight longer than this length needs a
    lift-off speed above runaway_speedup x the launch speed: a ball braking from its launch
    speed never makes one.
    """
    s = scenario
    if line_x is None:
        line_x, _ = build_line(s)
    reach = s.R + s.r
    half_max = 0.5 * float(np.max(np.diff(line_x)))
    drop = reach - math.sqrt(max(reach ** 2 - half_max ** 2, 0.0))
    fast = flight_bound(s.runaway_speedup * s.launch_speed, g=s.g, sin_theta=s.sin_theta,
                        drop=drop)
    return max(s.runaway_flight * s.pitch, fast)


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
    prm[K.P_RUNAWAY] = runaway_length(s, line_x)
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
    # second derivatives: the accelerations at launch, gravity only just in contact; a launch
    # pressing into line ball 0 (lift0 < 0: a section state) adds the contact's force, so that
    # Gear starts on the flow (a wrong first acceleration costs a velocity error ~ dt * force / M)
    fx, fy, tq = _launch_force(s, line_x, i0, x, y) if s.lift0 < 0 else (0.0, 0.0, 0.0)
    st[K.S_X + 2] = 0.5 * dt * dt * (prm[K.P_GX] + fx / s.mass)
    st[K.S_Y + 2] = 0.5 * dt * dt * (prm[K.P_GY] + fy / s.mass)
    st[K.S_P + 2] = 0.5 * dt * dt * tq / s.moment_of_inertia
    st[K.S_LIFTOFF_X] = x
    ist[K.I_KLO] = i0
    ist[K.I_KSEC] = int(np.searchsorted(line_x, x, side="right")) - 1
    return prm, st, ist


def _launch_force(s: Scenario, line_x: np.ndarray, i0: int, x: float, y: float
                  ) -> tuple[float, float, float]:
    """The contact force (N) and torque (N m) on the ball at launch, from the line balls it
    overlaps, at the launch velocities: paper eqs. (4) and (5) as the kernel writes them
    (normal spring-dashpot, not clipped; tangential force -min(gamma_s |v_s|, mu |F_n|)
    against the slip velocity v_s = v.s + omega R, s = (n_y, -n_x))."""
    reach = s.R + s.r
    fx = fy = tq = 0.0
    for k in range(max(i0 - 4, 0), min(i0 + 5, len(line_x))):
        dx = x - line_x[k]
        d = math.hypot(dx, y)
        if d >= reach:
            continue
        nx, ny = dx / d, y / d
        vn = s.vx0 * nx + s.vy0 * ny
        vs = s.vx0 * ny - s.vy0 * nx + s.omega0 * s.R
        fn = s.k_n * (reach - d) - s.gamma_n * vn
        ft = min(s.gamma_s * abs(vs), s.mu * abs(fn))
        ft = -ft if vs > 0.0 else (0.0 if vs == 0.0 else ft)
        fx, fy, tq = fx + fn * nx + ft * ny, fy + fn * ny - ft * nx, tq + s.R * ft
    return fx, fy, tq


def section_rows(scenario: Scenario) -> tuple[np.ndarray, int, str]:
    """The section of a run without its analysis: the kernel's rows (columns `_kernel.SC_*`,
    line balls indexed on the generated line), the index of line ball 0 on that line, and how
    the run ended.  The fast path of the section map (`bumpyline.dynamics`): no windows,
    impacts or measurement are built."""
    raw = _integrate(scenario, False, record_impacts=False, record_section=True)
    return raw.sec, raw.i0, raw.termination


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
    win = np.empty((MAX_WINDOWS, K.NW + 1))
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
        `Scenario.section` asks for it too (and keeps it in a sweep's store).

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

    A scenario with ``geometry="plane"`` runs the 3D kernel (`bumpyline.plane.simulate_plane`,
    docs/plane.md) in the same order, and its Run has the same parts and measurements, with
    the plane's own (v̄_y, D_x, D_y, ...) beside them; the section is the line's only.
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"The 'scenario' parameter of simulate must be a Scenario. Got "
                             f"{scenario!r} instead.")
    record_section = record_section or scenario.section
    if scenario.geometry == "plane":
        if record_section:
            raise ParameterError("The 'record_section' parameter of simulate must be False for "
                                 "geometry='plane' (the section is the line's). Got True instead.")
        from .plane import simulate_plane

        record = simulate_plane(scenario, progress=progress, provenance=provenance(),
                                record_impacts=record_impacts, error=SimulationError)
        stored = stored_record(record)
        return Run(record=record, analysis=measure(stored), stored=stored)
    raw = _integrate(scenario, progress, record_impacts=record_impacts,
                     record_section=record_section)
    return _measure(scenario, raw.line_x, raw.i0, raw.prm, raw.st, raw.ist,
                    raw.imp if record_impacts else None, raw.win, raw.termination,
                    raw.wall_time, raw.merges,
                    _section_table(raw.sec, raw.i0) if record_section else None)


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
    squared = 0  # leading rows of the window table whose W_VX2 is filled
    bar = None
    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=s.line_balls, unit="ball", desc="line balls", delay=1.0,
                   file=sys.stderr, leave=False)
    # load the compiled kernel (from numba's cache: ~0.3 s) before the clock starts
    if sys.stderr.isatty() and _will_compile(advance):
        print("bumpyline: compiling the kernel (once: it is cached for later runs)",
              file=sys.stderr, flush=True)
    loading = time.perf_counter()
    advance(st, ist, prm, line_x, active_row, imp, win, sec, 0)
    start = time.perf_counter()
    last_request = None
    t_chunk = math.nan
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
                    n = int(ist[K.I_NWIN])
                    _square_new(win, squared, n)
                    ist[K.I_NWIN] = squared = _merge_pairs_in_place(win, n)
                    prm[K.P_WTIME] *= 2.0
                    merges += 1
                continue
            if status != K.RUNNING:
                if status not in _TERMINATION:
                    raise _failure(status, s, line_x, i0, prm, st, ist)
                termination = _TERMINATION[status]
                break
            if st[K.S_T] == t_chunk:
                # CHUNK_STEPS steps or flights without the clock moving: no step can do that
                # (a Gear step takes dt, a flight its own time), so the kernel is stuck, and
                # a run that would never end is stopped with the state it reached
                raise SimulationError(
                    f"The run made no progress: {CHUNK_STEPS} steps or flights left the time "
                    f"at t = {st[K.S_T]:.9g} s (x = {st[K.S_X]:.6g} m, v_x = "
                    f"{st[K.S_X + 1] / prm[K.P_DT]:.6g} m/s); a kernel defect, please report "
                    "this scenario.")
            t_chunk = float(st[K.S_T])
            if bar is not None:
                passed = int(np.searchsorted(line_x, st[K.S_X], side="right")) - 1 - i0
                bar.n = max(0, min(passed, s.line_balls))
                bar.refresh()
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    n_imp = int(ist[K.I_NIMP]) if record_impacts else 0
    _square_new(win, squared, int(ist[K.I_NWIN]))
    return _Raw(line_x, i0, prm, st, ist, imp[:n_imp], win[: ist[K.I_NWIN]],
                sec[: ist[K.I_NSEC]], termination, wall, merges, start - loading)


def _will_compile(dispatcher) -> bool:
    """True when calling a numba dispatcher will compile it: nothing is loaded in this process
    and numba's cache holds no compiled version of the current source (best effort: False
    when numba's cache cannot be inspected)."""
    if dispatcher.signatures:
        return False
    try:
        return not dispatcher._cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's private cache layout: never fail a run on it
        return False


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


def _square_new(win: np.ndarray, squared: int, n: int) -> None:
    """Fill W_VX2 of the rows squared..n-1, windows the kernel wrote and no merge has touched."""
    if win.shape[1] > W_VX2:
        win[squared:n, W_VX2] = win[squared:n, K.W_VX] ** 2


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
    for c in (K.W_VX, K.W_VY, K.W_OMEGA, K.W_CONTACT, W_VX2)[: a.shape[1] - K.NW + 4]:
        out[:, c] = (a[:, c] * da + b[:, c] * db) / dur
    return out


_PROVENANCE: dict | None = None


def provenance() -> dict:
    """What computes this process's runs: bumpyline, model, numba, numpy and Python versions,
    the CPU (model name from /proc/cpuinfo where there is one) and the platform.  Recorded
    with every run, outside the store key."""
    global _PROVENANCE
    if _PROVENANCE is None:
        import platform

        import numba

        from ._version import __version__

        cpu = platform.processor() or platform.machine()
        try:
            with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
                for line in fh:
                    if line.startswith("model name"):
                        cpu = line.split(":", 1)[1].strip()
                        break
        except OSError:
            pass
        _PROVENANCE = {"bumpyline_version": __version__, "model_version": MODEL_VERSION,
                       "numba_version": numba.__version__, "numpy_version": np.__version__,
                       "python_version": platform.python_version(), "cpu": cpu,
                       "platform": platform.platform()}
    return dict(_PROVENANCE)


def _measure(s, line_x, i0, prm, st, ist, imp, win, termination, wall, merges,
             section=None) -> Run:
    """The kernel's arrays at the end of a run as a Record, and its Run (`imp` None: impacts
    were not recorded)."""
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
    # the second moment of the windowed v_x, kept exact when windows merge (here or in a store)
    windows["vx2"] = win[:n_win, W_VX2] if win.shape[1] > W_VX2 else windows["vx"] ** 2

    dt = prm[K.P_DT]
    x, y, angle = st[K.S_X], st[K.S_Y], st[K.S_P]
    vx, vy, w = st[K.S_X + 1] / dt, st[K.S_Y + 1] / dt, st[K.S_P + 1] / dt
    t = st[K.S_T]
    x_start = line_x[i0]
    windows["x"] -= x_start
    x_launch, y_launch = launch_position(s, line_x, i0)
    passed = int(np.searchsorted(line_x, x, side="right")) - 1 - i0
    passed = max(passed, 0)

    m, j = s.mass, s.moment_of_inertia
    gx, gy = prm[K.P_GX], prm[K.P_GY]
    energy = {
        # a launch pressing into line ball 0 (Scenario.lift0 < 0) starts with elastic energy
        "initial": 0.5 * m * (s.vx0**2 + s.vy0**2) + 0.5 * j * s.omega0**2
        + (K.elastic_energy(x_launch, y_launch, s.R, s.r, s.k_n, line_x, i0)
           if s.lift0 < 0 else 0.0),
        "kinetic_translational": 0.5 * m * (vx * vx + vy * vy),
        "kinetic_rotational": 0.5 * j * w * w,
        "potential": -m * (gx * (x - x_launch) + gy * (y - y_launch)),
        "elastic": K.elastic_energy(x, y, s.R, s.r, s.k_n, line_x, int(ist[K.I_KLO])),
        "dissipated_normal": st[K.S_DISS_N],
        "dissipated_tangential": st[K.S_DISS_T],
    }
    record = Record(
        scenario=s, termination=termination, windows=windows, impacts=impacts,
        final={"x": float(x - x_start), "y": float(y), "angle": float(angle),
               "vx": float(vx), "vy": float(vy), "omega": float(w)},
        energy={k: float(v) for k, v in energy.items()},
        steps=int(ist[K.I_STEP]), flights=int(ist[K.I_NFLIGHT]), simulated_time=float(t),
        wall_time=float(wall), line_balls_passed=passed,
        max_flight=float(st[K.S_MAX_FLIGHT]), window_merges=int(merges),
        contact_time=float(st[K.S_CONTACT_TIME]), impacts_recorded=imp is not None,
        provenance=provenance(),
        tables={} if section is None else {"section": section},
        _line_x=line_x - x_start)
    stored = stored_record(record)
    return Run(record=record, analysis=measure(stored), stored=stored)
