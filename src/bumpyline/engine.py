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

import numpy as np

from . import _kernel as K
from .analysis import IMPACT_DTYPE, WINDOW_DTYPE, Record, Run, measure
from .codec import stored_record
from .line import build_line, launch_position
from .scenario import Scenario

__all__ = ["Run", "Record", "simulate", "build_line", "IMPACT_DTYPE", "WINDOW_DTYPE",
           "MODEL_VERSION", "provenance", "flight_bound", "runaway_length"]

#: Bumped whenever a change alters the numbers a run produces (the sweep store keys on it).
MODEL_VERSION = "6"

#: The window table is kept below this many rows: when full, neighbouring windows merge in
#: pairs and the window length doubles, so memory stays bounded however long the run.
MAX_WINDOWS = 1 << 20
#: Kernel steps per call (sets how often the progress bar updates: ~10 ms of work).
CHUNK_STEPS = 1 << 18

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


def _pack(scenario: Scenario, line_x: np.ndarray, i0: int):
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
    gaps = np.diff(line_x)
    prm[K.P_PITCH_MIN] = float(np.min(gaps))
    half_max = 0.5 * float(np.max(gaps))
    reach = s.R + s.r
    prm[K.P_Y_FLOOR] = math.sqrt(max(reach**2 - half_max**2, 0.0))
    prm[K.P_Y_LO] = prm[K.P_Y_FLOOR] - 0.05 * reach
    prm[K.P_HALF_WIDTH] = math.sqrt(max(reach**2 - prm[K.P_Y_LO] ** 2, 0.0))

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
    return prm, st, ist


def initial_state(scenario: Scenario):
    """The kernel's arrays at t = 0: (line_x, i0, prm, st, ist, active_row, imp, win)."""
    line_x, i0 = build_line(scenario)
    prm, st, ist = _pack(scenario, line_x, i0)
    active_row = np.full(line_x.shape[0], -1, dtype=np.int64)
    imp = np.empty((max(64, 16 * scenario.line_balls), K.NI))
    win = np.empty((min(1024, MAX_WINDOWS), K.NW))
    return line_x, i0, prm, st, ist, active_row, imp, win


def simulate(scenario: Scenario, progress: bool | None = None) -> Run:
    """Run one scenario to its end and return its measurements.

    In pseudocode (HOOMD's Simulation.run states its order the same way)::

        build the line (regular, or disordered from `seed`), place the ball on line ball 0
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
            grow a full impact table; merge windows in pairs if there are too many
        classify the regime and average the windows after the transient

    Parameters
    ----------
    scenario : Scenario
    progress : bool or None
        Show a progress bar on stderr.  None: only when stderr is a terminal and the run
        lasts more than a second.

    Returns
    -------
    Run
        A Ctrl-C during the run returns the Run so far, with termination "interrupted".
    """
    s = scenario
    line_x, i0, prm, st, ist, active_row, imp, win = initial_state(s)
    merges = 0

    bar = None
    if progress is None:
        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=s.line_balls, unit="ball", desc="line balls", delay=1.0,
                   file=sys.stderr, leave=False)
    start = time.perf_counter()
    termination = "interrupted"
    try:
        while True:
            status = K.advance(st, ist, prm, line_x, active_row, imp, win, CHUNK_STEPS)
            if status == K.GROW_IMPACTS:
                imp = np.concatenate((imp, np.empty_like(imp)))
            elif status == K.GROW_WINDOWS:
                n = ist[K.I_NWIN]
                if n >= MAX_WINDOWS:
                    win[: n // 2] = _merge_pairs(win[:n])
                    ist[K.I_NWIN] = n // 2
                    prm[K.P_WTIME] *= 2.0
                    merges += 1
                else:
                    bigger = np.empty((min(2 * win.shape[0], MAX_WINDOWS), K.NW))
                    bigger[:n] = win[:n]
                    win = bigger
            elif status != K.RUNNING:
                termination = _TERMINATION[status]
                break
            if bar is not None:
                passed = int(np.searchsorted(line_x, st[K.S_X], side="right")) - 1 - i0
                bar.n = max(0, min(passed, s.line_balls))
                bar.refresh()
    except KeyboardInterrupt:
        termination = "interrupted"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    return _measure(s, line_x, i0, prm, st, ist, imp, win, termination, wall, merges)


def _merge_pairs(w: np.ndarray) -> np.ndarray:
    """Merge neighbouring windows in pairs (an odd last window is dropped into the previous)."""
    n = (w.shape[0] // 2) * 2
    a, b = w[0:n:2], w[1:n:2]
    out = b.copy()
    da, db = a[:, K.W_DUR], b[:, K.W_DUR]
    dur = da + db
    out[:, K.W_DUR] = dur
    for c in (K.W_VX, K.W_VY, K.W_OMEGA, K.W_CONTACT):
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


def _measure(s, line_x, i0, prm, st, ist, imp, win, termination, wall, merges) -> Run:
    """The kernel's arrays at the end of a run as a Record, and its Run."""
    n_imp, n_win = int(ist[K.I_NIMP]), int(ist[K.I_NWIN])
    impacts = np.empty(n_imp, dtype=IMPACT_DTYPE)
    for name, col in zip(IMPACT_DTYPE.names, range(K.NI)):
        impacts[name] = imp[:n_imp, col]
    impacts["line_ball"] -= i0
    windows = np.empty(n_win, dtype=WINDOW_DTYPE)
    for name, col in zip(WINDOW_DTYPE.names, range(K.NW)):
        windows[name] = win[:n_win, col]
    # the second moment of the windowed v_x, kept exact when the store merges windows
    windows["vx2"] = windows["vx"] ** 2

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
        "initial": 0.5 * m * (s.vx0**2 + s.vy0**2) + 0.5 * j * s.omega0**2,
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
        contact_time=float(st[K.S_CONTACT_TIME]), provenance=provenance(),
        _line_x=line_x - x_start)
    stored = stored_record(record)
    return Run(record=record, analysis=measure(stored), stored=stored)
