"""`simulate(scenario) -> Run`: one run of a ball on a bumpy inclined line, or on a plane.

The engine packs a validated `Scenario` into arrays, drives the compiled kernel
(`bumpyline._kernel.advance`, or on the plane `bumpyline._kernel3d.advance`, with the arrays
`bumpyline.plane.pack` makes) through the run driver both geometries share
(`bumpyline._driver.drive`), and turns what the kernel recorded into a
`bumpyline.analysis.Record` (windowed time series, impact table, final state, energy counters,
termination).  `bumpyline.analysis.measure` analyses the record as a store keeps it
(`bumpyline.codec.stored_record`: rounded, not encoded) into the regime (A, B, C), the steady
mean velocity and its fluctuation (Dippel, Batrouni & Wolf, PRE 1996, sec. III).  The `Run`
it returns holds both.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from . import _kernel as K
from ._driver import CHUNK_STEPS, KernelSpec, SimulationError, drive, merge_pairs, pack_shared, will_compile  # noqa: F401
from .analysis import IMPACT_DTYPE, SECTION_DTYPE, WINDOW_DTYPE, Record, Run, measure
from .codec import stored_record
from .line import build_line, launch_position
from .scenario import ParameterError, Scenario

__all__ = ["Run", "Record", "simulate", "build_line", "IMPACT_DTYPE", "WINDOW_DTYPE",
           "SECTION_DTYPE", "MODEL_VERSION", "SimulationError", "provenance", "flight_bound",
           "runaway_length", "section_rows", "plane_record"]

#: Bumped whenever a change alters the numbers a run produces (the sweep store keys on it).
MODEL_VERSION = "7"

#: The window table is kept below this many rows (at least 2): when full, neighbouring windows
#: merge in pairs and the window length doubles, so memory stays bounded however long the run
#: (2**16 rows: 4.7 MB; at the paper's default point they hold 315 s of simulated time, more
#: than the default max_time, before a merge).
MAX_WINDOWS = 1 << 16
#: Rows of the section table at the start, and the fewest of the impact table; each doubles
#: whenever it is full.
INITIAL_IMPACT_ROWS = 256
#: The impact table starts with room for this many impacts a line ball (a run at the paper's
#: point makes about 6, so that it seldom grows: each growth is a return from the kernel), up
#: to MAX_INITIAL_IMPACT_ROWS rows (memory a run never writes is never touched).
IMPACTS_PER_LINE_BALL = 8
MAX_INITIAL_IMPACT_ROWS = 1 << 14

#: What the run driver (`bumpyline._driver`) reads of the line's kernel.
LINE_KERNEL = KernelSpec(
    running=K.RUNNING,
    grow={K.GROW_IMPACTS: "impact", K.GROW_WINDOWS: "window", K.GROW_SECTION: "section"},
    terminations={K.DONE_LINE: "line_balls", K.DONE_TIME: "max_time", K.AT_REST: "rest",
                  K.RUNAWAY: "runaway", K.LINE_END: "line_end"},
    counts={"impact": K.I_NIMP, "window": K.I_NWIN, "section": K.I_NSEC},
    i_step=K.I_STEP, i_need=K.I_NEED, s_t=K.S_T, s_x=K.S_X, p_dt=K.P_DT, p_wtime=K.P_WTIME,
    w_dur=K.W_DUR, w_vx=K.W_VX, w_means=(K.W_VX, K.W_VY, K.W_OMEGA, K.W_CONTACT), nw=K.NW)

#: The engine's column of the window table after the kernel's K.NW: the duration-weighted
#: mean of the squared v_x of the `window`-step windows a row is made of (WINDOW_DTYPE's vx2),
#: filled by the driver before windows merge, so that the spread of v_x stays exact.
W_VX2 = LINE_KERNEL.w_vx2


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


def runaway_length(scenario: Scenario, line_x: np.ndarray | None = None, *,
                   max_gap: float | None = None) -> float:
    """The flight length (m) at which a run stops as a runaway (docs/model.md, "The runaway
    stop"): the larger of `runaway_flight` pitches and the longest flight (`flight_bound`) of a
    ball whose speed never exceeded `runaway_speedup` times its launch speed
    (`Scenario.launch_speed`).

    A ball's centre is at most R + r above the line's axis when a contact ends (on top of a
    line ball) and at least y_floor, the height in the widest valley, when one begins, so a
    flight drops by at most R + r - y_floor.  Hence a flight longer than this length needs a
    lift-off speed above runaway_speedup x the launch speed: a ball braking from its launch
    speed never makes one.  `max_gap`: the largest distance between neighbouring centres of
    `line_x` (m), when known.
    """
    s = scenario
    if max_gap is None:
        if line_x is None:
            line_x, _ = build_line(s)
        max_gap = float(np.max(np.diff(line_x)))
    reach = s.R + s.r
    half_max = 0.5 * max_gap
    drop = reach - math.sqrt(max(reach ** 2 - half_max ** 2, 0.0))
    fast = flight_bound(s.runaway_speedup * s.launch_speed, g=s.g, sin_theta=s.sin_theta,
                        drop=drop)
    return max(s.runaway_flight * s.pitch, fast)


def _pack(scenario: Scenario, line_x: np.ndarray, i0: int, record_impacts: bool = True,
          record_section: bool = False):
    """The kernel's parameter array and its state at t = 0 (prm, st, ist)."""
    s = scenario
    prm = np.zeros(K.NP)
    dt = pack_shared(prm, K, s)
    pitch_min, pitch_max = _pitch_range(line_x)
    prm[K.P_RUNAWAY] = runaway_length(s, line_x, max_gap=pitch_max)
    prm[K.P_XSTOP] = line_x[i0 + s.line_balls]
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
    prm[K.P_SHORT_Q2] = (K.SHORT_SPEED * prm[K.P_DT]) ** 2
    prm[K.P_SHORT_T] = K.SHORT_STEPS * prm[K.P_DT]
    prm[K.P_SHORT_RES] = K.SHORT_RESOLVE * prm[K.P_DT]
    prm[K.P_SHORT_MAX] = K.SHORT_MAX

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


def section_rows(scenario: Scenario) -> tuple[np.ndarray, str]:
    """The section of a run without its analysis: a SECTION_DTYPE table (line balls counted
    from ball 0, as in `Run.section`) and how the run ended.  The fast path of the section map
    (`bumpyline.dynamics`): no windows, impacts or measurement are built."""
    raw = _integrate(scenario, False, record_impacts=False, record_section=True)
    return _section_table(raw.sec, raw.i0), raw.termination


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


def initial_impact_rows(scenario: Scenario) -> int:
    """Rows of a line run's impact table at the start: IMPACTS_PER_LINE_BALL a line ball, at
    least INITIAL_IMPACT_ROWS and at most MAX_INITIAL_IMPACT_ROWS."""
    rows = IMPACTS_PER_LINE_BALL * scenario.line_balls
    return max(INITIAL_IMPACT_ROWS, min(rows, MAX_INITIAL_IMPACT_ROWS))


def initial_state(scenario: Scenario, record_impacts: bool = True,
                  record_section: bool = False) -> KernelState:
    """The kernel's arrays at t = 0 (see KernelState).  A table that is not recorded has a
    single row that is never written (impacts are still counted)."""
    line_x, i0 = build_line(scenario)
    prm, st, ist = _pack(scenario, line_x, i0, record_impacts, record_section)
    # int32 (4 bytes a line ball): an impact table of 2**31 rows would need 137 GB
    active_row = np.full(line_x.shape[0], -1, dtype=np.int32)
    imp = np.empty((initial_impact_rows(scenario) if record_impacts else 1, K.NI))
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

    A scenario with ``geometry="plane"`` runs the 3D kernel (`plane_record`, docs/plane.md)
    through the same driver (`bumpyline._driver.drive`) in the same order, and its Run has the same parts and measurements, with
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
        record = plane_record(scenario, progress=progress, record_impacts=record_impacts)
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
    out = _structured(sec, SECTION_DTYPE)
    out["line_ball"] -= i0
    return out


@functools.lru_cache(maxsize=16)
def _layout(dtype: np.dtype) -> tuple:
    """(the indices of a structured dtype's float64 fields, whether its fields are 8-byte
    words one after the other), once a dtype."""
    names = dtype.names
    floats = tuple(i for i, c in enumerate(names) if dtype.fields[c][0] == np.float64)
    packed = dtype.itemsize == 8 * len(names) and all(
        dtype.fields[c][0].itemsize == 8 and dtype.fields[c][1] == 8 * i
        for i, c in enumerate(names))
    return floats, packed


def _structured(table: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """A kernel's float table (rows, at least one column per field) as an array of `dtype`,
    whose fields are its first columns in order (integer fields cast from the floats).  The
    columns are copied in one operation where `dtype` is a row of 8-byte fields."""
    n, names = len(table), dtype.names
    out = np.empty(n, dtype=dtype)
    floats, packed = _layout(dtype)
    if packed and n:
        # every column in one copy (an integer field's word is then written over by its
        # cast: a copy of the float columns alone would go through a temporary)
        out.view(np.float64).reshape(n, len(names))[:] = table[:, : len(names)]
        for i, c in enumerate(names):
            if i not in floats:
                out[c] = table[:, i]
        return out
    for i, c in enumerate(names):
        out[c] = table[:, i]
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
    """Drive the kernel from t = 0 to a stop condition (`bumpyline._driver.drive`)."""
    s = scenario
    line_x, i0, prm, st, ist, active_row, imp, win, sec = initial_state(s, record_impacts,
                                                                       record_section)
    advance = K.advance_section if record_section else K.advance

    def call(t, steps):
        return advance(st, ist, prm, line_x, active_row, t["impact"], t["window"],
                       t["section"], steps)

    def passed():
        return int(np.searchsorted(line_x, st[K.S_X], side="right")) - 1 - i0

    out = drive(LINE_KERNEL, call, st, ist, prm, {"impact": imp, "window": win, "section": sec},
                max_windows=MAX_WINDOWS,
                failure=lambda status: _failure(status, s, line_x, i0, prm, st, ist),
                hints={"impact": "run with record_impacts=False",
                       "section": "run with record_section=False"},
                progress=progress, total=s.line_balls, unit="ball", desc="line balls",
                position=passed, dispatcher=advance)
    t = out.tables
    return _Raw(line_x, i0, prm, st, ist, t["impact"] if record_impacts else imp[:0],
                t["window"], t["section"], out.termination, out.wall_time, out.merges,
                out.load_time)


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


def _merge_pairs(w: np.ndarray) -> np.ndarray:
    """The kernel's window rows `w` merged in pairs (`bumpyline._driver.merge_pairs`: an odd
    last window joins the pair before it, so that no window's time is lost), as a copy."""
    out = w.copy()
    means = LINE_KERNEL.merged_means if w.shape[1] > W_VX2 else LINE_KERNEL.w_means
    return out[: merge_pairs(out, len(out), K.W_DUR, means)]


# ---------------------------------------------------------------------- the plane's run
#: The plane's window table grows up to this many rows, then merges in pairs.
PLANE_MAX_WINDOWS = 1 << 20

_PLANE_ERRORS = {
    "THROUGH_PLANE": "the ball passed through the plane (its centre sank below z_guard)",
    "NON_FINITE": "the state became NaN or infinite",
    "NEIGHBOURS_FULL": "more plane spheres within reach than the neighbour list holds",
}
_PLANE_KERNEL: list = []


def _plane_kernel():
    """(the 3D kernel module, what the driver reads of it), imported on the first plane run
    (a line run never loads the 3D kernel)."""
    if not _PLANE_KERNEL:
        from . import _kernel3d as k3

        spec = KernelSpec(
            running=k3.RUNNING,
            grow={k3.GROW_IMPACTS: "impact", k3.GROW_WINDOWS: "window"},
            terminations={k3.DONE_DISTANCE: "line_balls", k3.DONE_TIME: "max_time",
                          k3.AT_REST: "rest", k3.RUNAWAY: "runaway"},
            counts={"impact": k3.I_NIMP, "window": k3.I_NWIN}, i_step=k3.I_STEP, i_need=None,
            s_t=k3.S_T, s_x=k3.S_X, p_dt=k3.P_DT, p_wtime=k3.P_WTIME, w_dur=k3.W_DUR,
            w_vx=k3.W_VX, w_means=tuple(range(k3.W_VX, k3.NW)), nw=k3.NW)
        _PLANE_KERNEL.extend((k3, spec))
    return _PLANE_KERNEL


def plane_record(s: Scenario, progress: bool | None = None, tile=None, *,
                 record_impacts: bool = True) -> Record:
    """Run one plane scenario to its end and return its record (`simulate` measures it into
    a `Run`).

    In pseudocode::

        build the tile (lattice, or disordered from `seed`); the ball just touches sphere 0
        repeat, in chunks of CHUNK_STEPS, until a stop condition (`bumpyline._driver.drive`):
            for each step (Gear) / each flight or contact step (hybrid):
                predict; rebuild the neighbour list after a sideways move of a skin
                for each sphere of the list: overlap -> forces, impacts, contact ends
                correct; accumulate the window; close it every `window` steps
                stop at rest, at a runaway (a flight longer than runaway_flight spacings
                or higher than runaway_hop R), at x = line_balls 2r(1 + eps), at max_time
            grow a full table; merge windows in pairs past PLANE_MAX_WINDOWS
        the energy books; the record

    Without `record_impacts` the kernel keeps no impact table (impacts are still counted; the
    trajectory is the same, bit for bit), so a run's memory does not grow with its length,
    and the record's impact table is empty.  `tile` (default `bumpyline.plane.build_tile(s)`)
    is the plane.  Raises ParameterError for a plane with a hole the ball falls through, and
    SimulationError for a run that passes through the plane, becomes non-finite or finds more
    plane spheres within reach than its neighbour list holds.  Ctrl-C propagates.
    """
    from .plane import build_tile, pack

    if s.geometry != "plane":
        raise ParameterError("plane_record needs a Scenario with geometry='plane'. Got "
                             f"geometry={s.geometry!r} instead.")
    k3, spec = _plane_kernel()
    if tile is None:
        tile = build_tile(s)
    prm, st, ist, nb_i, nb_f = pack(s, tile, record_impacts)
    sx = np.ascontiguousarray(tile.centres[:, 0])
    sy = np.ascontiguousarray(tile.centres[:, 1])
    cell_start = tile.cell_start
    # without recording the kernel never writes the impact table: one row, however long the run
    imp = np.empty((max(256, 16 * min(s.line_balls, 1 << 16)) if record_impacts else 1, k3.NI))
    # as on the line, MAX_WINDOWS rows at once (untouched memory is not resident), so that the
    # table seldom grows: each growth is a return from the kernel
    win = np.empty((min(MAX_WINDOWS, PLANE_MAX_WINDOWS), spec.nw + 1))

    def call(t, steps):
        return k3.advance(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, t["impact"],
                          t["window"], steps)

    def failure(status):
        names = {getattr(k3, n): text for n, text in _PLANE_ERRORS.items()}
        what = names.get(status, f"the kernel stopped with status {status}")
        return SimulationError(f"The 3D run stopped at t = {st[k3.S_T]:.6g} s, x = "
                               f"{st[k3.S_X]:.6g} m: {what}.")

    out = drive(spec, call, st, ist, prm, {"impact": imp, "window": win},
                max_windows=PLANE_MAX_WINDOWS, failure=failure,
                hints={"impact": "run with record_impacts=False"}, progress=progress,
                total=s.line_balls, unit="spacing", desc="spacings",
                position=lambda: st[k3.S_X] / s.pitch, dispatcher=k3.advance)
    return _plane_record(s, tile, prm, st, ist, out, record_impacts)


def _squares(a) -> float:
    """a[0]^2 + a[1]^2 + a[2]^2 as a chain of fused multiply-adds, each exactly rounded:
    fma(a2, a2, fma(a1, a1, a0 a0)).  The same bits on every machine, where numpy's ``a @ a``
    takes whichever dot-product kernel the BLAS picks for the CPU (the 3D reference,
    tests/data/plane_reference.npz, was made with an FMA kernel; others differ in the last
    bit)."""
    x, y, z = (float(c) for c in a)
    acc = x * x
    for c in (y, z):
        if not (math.isfinite(c) and math.isfinite(acc)):
            acc = c * c + acc
            continue
        # c c + acc exactly, as integers over a common power of two, then one correctly
        # rounded division (Fraction's float(), without its normalisation)
        nc, dc = c.as_integer_ratio()
        na, da = acc.as_integer_ratio()
        try:
            acc = (nc * nc * da + na * dc * dc) / (dc * dc * da)
        except OverflowError:
            acc = math.inf
    return acc


def _plane_record(s, tile, prm, st, ist, out, record_impacts=True) -> Record:
    """The 3D kernel's arrays at the end of a run as a Record."""
    from .analysis import PLANE_IMPACT_DTYPE, PLANE_WINDOW_DTYPE
    from .plane import elastic_energy, launch_position

    k3, spec = _plane_kernel()
    imp = out.tables["impact"] if record_impacts else out.tables["impact"][:0]
    win = out.tables["window"]
    impacts = _structured(imp, PLANE_IMPACT_DTYPE)
    windows = _structured(win, PLANE_WINDOW_DTYPE)  # vx2: the driver's column spec.w_vx2
    dt = prm[k3.P_DT]
    x, y, z = st[k3.S_X], st[k3.S_Y], st[k3.S_Z]
    v = np.array([st[k3.S_X + 1], st[k3.S_Y + 1], st[k3.S_Z + 1]]) / dt
    w = np.array([st[k3.S_PX + 1], st[k3.S_PY + 1], st[k3.S_PZ + 1]]) / dt
    m, j = s.mass, s.moment_of_inertia
    plane = s.plane
    x0, y0, z0 = launch_position(s)
    energy = {
        "initial": 0.5 * m * (s.vx0**2 + s.vy0**2 + plane.vz0**2)
        + 0.5 * j * s.omega0_squared,
        "kinetic_translational": 0.5 * m * _squares(v),
        "kinetic_rotational": 0.5 * j * _squares(w),
        "potential": -m * (prm[k3.P_GX] * (x - x0) + prm[k3.P_GZ] * (z - z0)),
        "elastic": elastic_energy(s, tile, x, y, z),
        "dissipated_normal": st[k3.S_DISS_N],
        "dissipated_tangential": st[k3.S_DISS_T],
    }
    max_hop = float(st[k3.S_MAX_APEX] - (s.R + s.r))
    extra = {"max_hop": max_hop, "neighbour_builds": int(ist[k3.I_NB_BUILDS]),
             "coverage": tile.coverage}
    if tile.packing is not None:  # the disordered plane made
        extra.update(packing=tile.packing, psi6=tile.psi6)
    if out.termination == "runaway":
        extra["runaway"] = "hop" if max_hop > plane.runaway_hop * s.R else "flight"
    final = {"x": x, "y": y, "z": z, "phi_x": st[k3.S_PX], "phi_y": st[k3.S_PY],
             "phi_z": st[k3.S_PZ], "vx": v[0], "vy": v[1], "vz": v[2], "omega_x": w[0],
             "omega_y": w[1], "omega_z": w[2]}
    return Record(
        scenario=s, termination=out.termination, windows=windows, impacts=impacts,
        final={k: float(c) for k, c in final.items()},
        energy={k: float(c) for k, c in energy.items()},
        steps=int(ist[k3.I_STEP]), flights=int(ist[k3.I_NFLIGHT]),
        simulated_time=float(st[k3.S_T]), wall_time=float(out.wall_time),
        line_balls_passed=max(0, int(math.floor(x / s.pitch))),
        max_flight=float(st[k3.S_MAX_FLIGHT]), window_merges=int(out.merges),
        contact_time=float(st[k3.S_CONTACT_TIME]), impacts_recorded=bool(record_impacts),
        provenance=provenance(), extra=extra)


_will_compile = will_compile  # the engine's name of it (tests/test_kernel.py)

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
    impacts = _structured(imp if imp is not None else np.empty((0, K.NI)), IMPACT_DTYPE)
    impacts["line_ball"] -= i0
    # the second moment of the windowed v_x (column W_VX2), kept exact when windows merge
    # (here or in a store)
    x_start = line_x[i0]
    # the windows' x from line ball 0, in the same pass as their copy
    windows = np.empty(len(win), dtype=WINDOW_DTYPE)
    if len(win):
        from ._kernel_tables import shifted_copy

        shifted_copy(win, windows.view(np.float64).reshape(len(win), len(WINDOW_DTYPE.names)),
                     WINDOW_DTYPE.names.index("x"), x_start)

    dt = prm[K.P_DT]
    x, y, angle = st[K.S_X], st[K.S_Y], st[K.S_P]
    vx, vy, w = st[K.S_X + 1] / dt, st[K.S_Y + 1] / dt, st[K.S_P + 1] / dt
    t = st[K.S_T]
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


# ============================================================================ validated range
#: The top speed (m/s) up to which a soft-sphere run (Gear, the hybrid) on the line is validated:
#: at the default dt both were measured within 1 % of their dt -> 0 limit in v and in the
#: impacts per line ball, with their energy books closed to 1e-3, from 20 to 100 m/s (the short
#: contacts sub-stepped: docs/model.md, "Short contacts"; benchmarks/results/short_contacts.txt);
#: but beyond ~40 m/s the bouncing ball's v is not converged in the contact stiffness (k_n x 10
#: changes it: benchmarks/results/dynamics_study_bouncing.txt), the event-driven integrator's
#: regime.
VALIDATED_SPEED_LINE = 40.0
#: The plane's kernel does not sub-step its short contacts: its validated range is the speed
#: below which the line needed no sub-steps (`bumpyline._kernel.SHORT_SPEED`); measured on the
#: line, not on the plane.
VALIDATED_SPEED_PLANE = K.SHORT_SPEED
#: A dt/2 shadow run (`shadow_check`) flags a run whose v or impacts per line ball over the
#: sample differ from the shadow's by more than this fraction: for an error first order in dt
#: that is ~1 % from the dt -> 0 limit (the criterion of docs/model.md, "Short contacts").
SHADOW_TOL = 0.005
#: Line balls of the shadow check's sample (from the launch).
SHADOW_LINE_BALLS = 200


def top_speed(record: Record) -> float:
    """The largest speed of a record, m/s: of the launch, the windows' mean velocities and the
    final state (a window's mean hides a faster instant within it: a lower bound)."""
    s = record.scenario
    w = record.windows
    speeds = [math.hypot(s.vx0, s.vy0, s.vz0 or 0.0),
              math.hypot(record.final["vx"], record.final["vy"], record.final.get("vz", 0.0))]
    if len(w):
        v2 = w["vx"] ** 2 + w["vy"] ** 2 + (w["vz"] ** 2 if "vz" in w.dtype.names else 0.0)
        speeds.append(float(np.sqrt(v2.max())))
    return float(max(speeds))


def validated_range(record: Record) -> dict:
    """Whether a run stayed in the speed range its integrator was validated for (JSON-ready):
    ``top_speed`` (m/s, `top_speed`), ``limit`` (m/s: VALIDATED_SPEED_LINE, or on the plane
    VALIDATED_SPEED_PLANE, and for Verlet, which does not sub-step either), ``inside`` and,
    outside, a ``warning`` that points to the
    event-driven integrator (``--integrator event``, docs/event.md)."""
    plane = record.scenario.geometry == "plane"
    verlet = record.scenario.integrator == "verlet"  # no sub-steps either
    limit = VALIDATED_SPEED_PLANE if plane or verlet else VALIDATED_SPEED_LINE
    top = top_speed(record)
    out = {"top_speed": top, "limit": limit, "inside": bool(top <= limit)}
    if not out["inside"]:
        what = ("the plane's kernel does not sub-step short contacts" if plane else
                "Verlet does not sub-step short contacts" if verlet else
                "converged in dt further, but the bouncing ball's v depends on k_n there")
        out["warning"] = (f"the ball reached {top:.3g} m/s, beyond the {limit:g} m/s up to which "
                          f"the soft-sphere {record.scenario.integrator} run is validated ({what}; "
                          "docs/model.md, \"Short contacts\"): use the event-driven integrator "
                          "(--integrator event, docs/event.md)")
    return out


def shadow_check(scenario: Scenario, line_balls: int = SHADOW_LINE_BALLS) -> dict:
    """A dt/2 shadow of a sample of a line run: the first `line_balls` line balls (at most the
    run's) at the scenario's dt and at dt/2, compared in the mean speed x/t and the impacts
    per line ball (JSON-ready).  Unlike the energy books, it sees the contacts a step misses
    (grazing contacts between two steps) and short contacts resolved too coarsely.

    Returns ``line_balls``, ``dt`` (s), ``v`` and ``v_half`` (m/s), ``impacts_per_line_ball``
    and ``impacts_per_line_ball_half``, ``dv`` and ``dimpacts`` (relative differences),
    ``tolerance`` (SHADOW_TOL) and ``ok``; and a ``warning`` when not ok.
    """
    import dataclasses

    if scenario.geometry != "line":
        raise ParameterError("The 'scenario' parameter of shadow_check must have "
                             f"geometry='line'. Got {scenario.geometry!r} instead.")
    n = min(int(line_balls), scenario.line_balls)
    base = dataclasses.replace(scenario, line_balls=n, section=False)
    dt = base.timestep
    out = {"line_balls": n, "dt": dt, "tolerance": SHADOW_TOL}
    for key, s in (("", base), ("_half", dataclasses.replace(base, dt=0.5 * dt))):
        rec = simulate(s, progress=False).record
        out["v" + key] = rec.final["x"] / rec.simulated_time
        out["impacts_per_line_ball" + key] = len(rec.impacts) / max(rec.line_balls_passed, 1)
    out["dv"] = out["v"] / out["v_half"] - 1.0
    ipl_half = out["impacts_per_line_ball_half"]
    out["dimpacts"] = (out["impacts_per_line_ball"] / ipl_half - 1.0) if ipl_half > 0 else 0.0
    out["ok"] = bool(abs(out["dv"]) <= SHADOW_TOL and abs(out["dimpacts"]) <= SHADOW_TOL)
    if not out["ok"]:
        out["warning"] = (f"a dt/2 shadow of the first {n} line balls differs by "
                          f"{out['dv']:+.2%} in v and {out['dimpacts']:+.2%} in the impacts "
                          f"per line ball (tolerance {SHADOW_TOL:.1%}): dt is too coarse for "
                          "these contacts; set a smaller --dt or use the event-driven "
                          "integrator (--integrator event, docs/event.md)")
    return out
