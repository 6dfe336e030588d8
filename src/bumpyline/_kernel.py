"""The line's compiled stepping kernel (2D): the loops that compose the shared physics.

Contract: `advance(st, ist, prm, line_x, active_row, imp, win, sec, max_steps)` advances the
state held in the arrays `st` (floats) and `ist` (ints) in place by at most `max_steps`
timesteps of the model of Dippel, Batrouni & Wolf (PRE 1996, sec. II), recording impacts into
`imp` and windowed averages into `win`, and returns a status code; `advance_section` also
records the section (the crossings above the line-ball tops) into `sec`.  It takes arrays
and scalars only, draws no random numbers and imports only the other kernel modules
(`bumpyline._kernel_physics`: the contact law, the contact events, the records and the
flights, written once for the line and the plane; `bumpyline._kernel_entry`: the entry point
that compiles only the loop a run needs); the index constants below are its whole interface.  Python code (`bumpyline.engine`) packs a
Scenario into these arrays, calls `advance` in chunks (for the progress bar and to grow full
buffers), and unpacks.

Passing through the line: a soft contact (small k_n, or a fast normal impact) can overlap so
deeply that the ball sinks between two line balls and falls through the line.  An overlap
xi = R + r - d beyond P_XI_STOP stops the run with THROUGH_LINE.  It is checked only while the
centre is below P_Y_DEEP = R + r - P_XI_STOP, the only place such an overlap is possible, so
that the check costs nothing otherwise.  The engine sets P_XI_STOP = OVERLAP_STOP *
min(r, R + r - p_max / 2), OVERLAP_STOP = 0.5: half the line-ball radius r, or half the depth
R + r - p_max / 2 at which the centre would reach the line through the widest gap (pitch
p_max), if that is smaller (a ball little larger than the gap).  Measured (the largest overlap
of any contact, Gear and hybrid alike): 0.005 r at the paper's default point, at most 0.015 r
over the fixed reference scenarios of tests/test_kernel.py, 0.08 r in regime C at 4-5 m/s,
0.26 r for a launch straight down at 10 m/s (which bounces back); a ball that falls through
(k_n = 20 N/m, or launched down at 300 m/s) reaches 3.2 r.  The limit leaves a margin of 30
over region B and of 6 over the bouncing regime, and stops a contact whose overlap is a
sizeable part of the line ball, where the linear spring-dashpot law means nothing.

Frame: x along the line (downhill), y normal to it; line balls of radius r centred at
(line_x[k], 0).  Angles and angular velocities are right-handed about z: rolling downhill
without slip means omega * R = -v_t.

Integrators, one stepping loop each (`_run_gear`, `_run_verlet`, `_run_hybrid`), compiled from
one source, `_md_loop`, with the scheme a compile-time constant (so no loop tests the scheme):
  SCHEME_GEAR   fifth-order Gear predictor-corrector for second-order equations (Allen &
                Tildesley, App. E), corrector coefficients 3/16, 251/360, 1, 11/18, 1/6, 1/60
                (the set for velocity-dependent forces); forces from the predicted positions
                and velocities.  The state holds the scaled derivatives
                q_k = dt^k / k! d^k q / dt^k, k = 0..5, of x, y and the rotation angle.
  SCHEME_VERLET velocity Verlet.  The velocity-dependent forces take the full-step velocity
                estimated as v(t + dt/2) + a(t) dt/2, which keeps the scheme second-order (LAMMPS
                uses the bare half-step velocity, which is first-order with damping).  The state
                uses the same slots: q_0 = q, q_1 = dt dq/dt, q_2 = dt^2/2 d2q/dt2.
  SCHEME_HYBRID exact free flights, Gear inside contacts.  While the ball touches no line
                ball its motion is a parabola with constant omega: `flight_contact_time` finds
                the exact time of the next contact (the first entering root of the quartic
                |p(t) - c_k|^2 - (R + r)^2), the state jumps there (`_flight`), the impact is
                recorded with its exact time and velocities, and Gear restarts with the
                derivatives of the contact's own solution (`_flight_onset`).  The step in which
                the last contact ends is cut at the exact separation (`_separate`).  Windows
                are time-weighted, so a flight adds its exact integrals (the displacement).
  SCHEME_EVENT  event-driven: the hybrid's loop, whose flight (`_flight_event`) ends at a
                contact onset with one line ball approached faster than P_EVENT_V in an
                instantaneous collision (`_collide`: `collision_impulse`, e_n and Walton's
                tangential rule) and flies on; a slower onset starts the hybrid's soft
                contact (docs/event.md).

Short contacts (Gear and the hybrid; docs/model.md, "Short contacts"): a step of a ball
faster than SHORT_SPEED whose straight motion crosses a line ball's contact circle along a
chord shorter than SHORT_STEPS steps is taken in sub-steps (`_short_count`, `_substeps`, with
Gear's scaled derivatives rescaled by `_rescaled`), and so are the following steps of that
contact; the hybrid cuts the sub-step in which its last contact ends at the separation
(`_separate` takes the polynomial's step).  This also finds a contact that begins and ends
between two steps.  No reference trajectory has a ball that fast, so they are unchanged.

The section (optional, for return maps): a row each time the ball's centre passes above the
top of a line ball, x = line_x[k], in either direction: the time, k, v_x, v_y, omega, the
height y - (R + r) of the centre above its height when touching the top (negative when it
presses into the top), the line balls in contact, and the direction.  In a flight (hybrid)
the crossing is exact, a root of the parabola x(t).  In an MD step it is interpolated on the
polynomial of the step's end state (`section_steps`): Gear's corrected fifth-order Taylor
polynomial (its positions and velocities there are accurate to the scheme's order), Verlet's
second-order one (position, velocity, acceleration); the hybrid's step cut at a separation
uses its starting polynomial.  `advance_section` runs loops compiled with the recording,
`advance` loops without it, so that it costs nothing when off.

The pieces.  The physics comes from `bumpyline._kernel_physics` (its docstring lists them):
on every step, inlined and on scalars only (an array handed to an inlined function costs
atomic reference counts on each call), `gear_predict` / `gear_correct`, `verlet_drift` /
`verlet_kick`, `pair_force_2d` (one contact's force, eqs. 4-5: `normal_force` and
`friction_along`), `onset_time` / `end_time`, `dissipate`, `window_due`; once per impact or
window, `write_row` (through `record_impact`), `window_write`, `fly` (a flight's windows),
`first_reach`, `flight_span`, `flight_quartic` and `first_entering_root` (through
`flight_contact_time`), `separation`, `onset_series` / `restart_force` / `restart_torque`.
What is the line's own is here: where the line balls are (`line_x`, `klo`: the window of
line balls within reach, whatever the line's length), the state's layout (`_load` /
`_store`), `_window_add`, `_room`, `_stop_check`, `_deepest_overlap` (passing through the
line), the flight's parts (`_flight`, `_first_contact`, `_flight_onset`), `_separate`, the
section, and the loop `_md_loop`, compiled once per integrator and section switch
(`_compiled_loop` makes the `_run_*`; the hybrid's `_flight` and `_separate` likewise come in
a variant with the section recording and one without, `_flight_variant`,
`_separate_variant`); `advance` and `advance_section` compile only the loop a run uses, so
that a run without section recording compiles none of the section's pieces.
"""

import math
from types import FunctionType

import numpy as np
from numba import njit

from ._kernel_entry import Entry
from ._kernel_physics import (
    FAR_MARGIN,
    SHARED_SLOTS,
    collision_impulse,
    dissipate,
    end_time,
    first_entering_root,
    first_reach,
    flight_quartic,
    flight_span,
    fly,
    gear_correct,
    gear_predict,
    least_offset,
    onset_series,
    onset_time,
    pair_force_2d,
    restart_force,
    restart_torque,
    separation,
    sweep_range,
    taylor,
    verlet_drift,
    verlet_kick,
    window_due,
    window_write,
    write_row,
)

# ----------------------------------------------------------------------------- float state
S_X = 0  # 6 scaled derivatives of x: st[S_X + k]
S_Y = 6
S_P = 12  # rotation angle
S_T = 18  # time, s
S_WSUM_VX = 19  # window accumulators: integral of v_x dt, ...
S_WSUM_VY = 20
S_WSUM_W = 21
S_WTIME = 22  # time accumulated in the current window, s
S_WCONTACT = 23  # time in contact accumulated in the current window, s
S_DISS_N = 24  # energy dissipated by the normal dashpot, J
S_DISS_T = 25  # energy dissipated by the tangential force, J
S_LAST_END = 26  # time the last contact ended (ball became airborne), s
S_LIFTOFF_X = 27  # x at that moment, m
S_LAST_FAST = 28  # last time |v| or |omega R| exceeded rest_speed, s
S_CONTACT_TIME = 29  # total time with at least one contact, s
S_MAX_FLIGHT = 30  # longest flight so far, m
S_PN_PREV = 31  # normal dissipation power at the last step, W (trapezoidal rule)
S_PT_PREV = 32  # tangential dissipation power at the last step, W
S_STOP_OVERLAP = 33  # the overlap that stopped the run (THROUGH_LINE), m; 0 otherwise
NS = 34

# ----------------------------------------------------------------------------- int state
I_STEP = 0  # timesteps done
I_NEED = 1  # rows a GROW_* request needs free (set with the request)
I_NACTIVE = 2  # line balls in contact now
I_KLO = 3  # first line ball that may touch the ball
I_NIMP = 4  # impacts recorded
I_NWIN = 5  # windows recorded
I_STATUS = 6  # last status
I_NFLIGHT = 7  # free flights done in closed form (hybrid)
I_NSEC = 8  # section points recorded
I_KSEC = 9  # the line balls around the ball: line_x[I_KSEC] <= x < line_x[I_KSEC + 1]
I_NSUB = 10  # timesteps taken in sub-steps (short contacts, `_substeps`)
I_SUBM = 11  # sub-steps of the last timestep if it was cut and ended in contact, else 0
I_SHORT = 12  # 1 once the run needs the loops with the short-contact sub-steps (`Advance`)
NIS = 13

# ----------------------------------------------------------------------------- parameters
# slots 0-12 are the layout both kernels share (`_kernel_physics.SHARED_SLOTS`), named in the
# line's frame
P_R = 0  # radius of the moving ball, m
P_RL = 1  # radius of the line balls, m
P_INV_M, P_INV_J, P_KN, P_GN, P_GS, P_MU = 2, 3, 4, 5, 6, 7  # 1/M, 1/J, k_n, gamma_n, gamma_s, mu
P_GX = 8  # g sin(theta), m/s^2
P_GY = 9  # -g cos(theta), m/s^2
P_DT = 10  # timestep, s
P_REST_V2 = 11  # rest_speed^2, m^2/s^2
P_REST_T = 12  # rest_time, s
assert (P_R, P_RL, P_INV_M, P_INV_J, P_KN, P_GN, P_GS, P_MU, P_GX, P_GY, P_DT, P_REST_V2,
        P_REST_T) == SHARED_SLOTS
P_RUNAWAY = 13  # longest flight allowed, m
P_TMAX = 14  # max_time, s
P_XSTOP = 15  # the run ends when x reaches this, m
P_WTIME = 16  # window length, s
P_SCHEME = 17  # integrator (a SCHEME_* value, stored as float)
P_PITCH_MIN = 18  # smallest distance between neighbouring line-ball centres, m
P_Y_FLOOR = 19  # lowest height of the centre touching no line ball (deepest valley), m
P_Y_LO = 20  # y_floor less 5 % of R + r: no ball in any physical contact is lower, m
P_HALF_WIDTH = 21  # sqrt((R + r)^2 - y_lo^2): |dx| of any contact of a ball above y_lo, m
P_SLOTS = 22  # most line balls within reach at once: the size of the per-step event buffers
P_RECORD = 23  # what to record: RECORD_IMPACTS | RECORD_SECTION (stored as float)
P_XI_STOP = 24  # an overlap beyond this stops the run (THROUGH_LINE), m
P_Y_DEEP = 25  # R + r - P_XI_STOP: only a ball lower than this can overlap beyond it, m
P_EVENT_V = 26  # event: an approach faster than this is an instantaneous collision, m/s
P_BETA0 = 27  # event: tangential restitution of a sticking collision
P_EN = 28  # event: normal restitution e_n
P_SHORT_Q2 = 29  # (SHORT_SPEED dt)^2: a step with q_1(x)^2 + q_1(y)^2 above it checks for short contacts, m^2
P_SHORT_T = 30  # SHORT_STEPS dt: a contact shorter than this is sub-stepped, s
P_SHORT_RES = 31  # SHORT_RESOLVE dt: the sub-steps resolve a contact of duration T in this / T, s
P_SHORT_MAX = 32  # SHORT_MAX: the most sub-steps a timestep is cut into
NP = 33

RECORD_IMPACTS = 1  # write the impact table (else impacts are counted only)
RECORD_SECTION = 2  # write the section table (crossings above the line balls)

SCHEME_GEAR = 0
SCHEME_VERLET = 1
SCHEME_HYBRID = 2
SCHEME_EVENT = 3

# ----------------------------------------------------------------------------- impact table
C_T = 0  # time the overlap became positive (interpolated between steps), s
C_K = 1  # line-ball index (0 = the ball the run starts on)
C_GAMMA = 2  # impact angle, rad (negative on the uphill side of the line ball)
C_VN = 3  # v . n just before impact, m/s (n from line-ball centre to ball centre; < 0 approaching)
C_VT = 4  # v . s, s = (n_y, -n_x), m/s
C_OMEGA = 5  # angular velocity, rad/s
C_FLIGHT = 6  # time since the ball last left all contacts (0 if another contact was on), s
C_DURATION = 7  # duration of the contact, s (zero crossings interpolated; NaN while it lasts)
NI = 8

# ----------------------------------------------------------------------------- window table
W_T = 0  # time at the end of the window, s
W_DUR = 1  # window duration, s
W_X = 2  # position at the end, m
W_Y = 3
W_PHI = 4  # rotation angle at the end, rad
W_VX = 5  # time averages over the window, m/s, m/s, rad/s
W_VY = 6
W_OMEGA = 7
W_CONTACT = 8  # fraction of the window with at least one contact
NW = 9

# ----------------------------------------------------------------------------- section table
# One row each time the ball's centre passes above the top of a line ball (x = line_x[k]).
SC_T = 0  # time of the crossing, s
SC_K = 1  # the line ball's index
SC_VX = 2  # velocities at the crossing, m/s, m/s, rad/s
SC_VY = 3
SC_OMEGA = 4
SC_H = 5  # y - (R + r): height of the centre above its height touching the top, m
SC_CONTACTS = 6  # line balls in contact during the step of the crossing (0 in flight)
SC_DIR = 7  # +1 crossing downhill (x increasing), -1 uphill
NSC = 8

# ----------------------------------------------------------------------------- status codes
RUNNING = 0  # max_steps done
DONE_LINE = 1  # passed the requested number of line balls
DONE_TIME = 2  # reached max_time
AT_REST = 3  # regime A: came to rest
RUNAWAY = 4  # regime C: a flight longer than the runaway length
LINE_END = 5  # left the generated line (rolled back past its start)
GROW_IMPACTS = 6  # impact buffer full: grow it and call again
GROW_WINDOWS = 7  # window buffer full: grow it (or merge it) and call again
GROW_SECTION = 11  # section buffer full: grow it and call again
THROUGH_LINE = 8  # an overlap beyond P_XI_STOP: the ball is passing through the line
NONFINITE = 9  # NaN or inf in the time, the positions or the velocities
BUFFER_FULL = 10  # more simultaneous contact events than P_SLOTS (cannot happen; an error)
#: Internal (never returned by `advance`): the ball is fast enough for the short-contact check,
#: which the loop that returns it does not have (`Advance` goes on with the loop that has it).
NEED_SHORT = 12
#: Internal to the hybrid's step (never returned by `advance`): the contacts that ended in a
#: step never overlapped in it, so there is no separation to cut the step at (`_separate`).
NO_CUT = -1

#: An overlap beyond this fraction of the line-ball radius r stops the run (THROUGH_LINE; see
#: the module docstring, "Passing through the line").
OVERLAP_STOP = 0.5

#: Short contacts (docs/model.md, "Short contacts"): a Gear or hybrid step of a ball faster
#: than SHORT_SPEED (m/s) in which a line ball is touched for less than SHORT_STEPS timesteps
#: (T, the chord of the straight motion at the step's start through the contact circle, at
#: the ball's speed) is taken in m = ceil(SHORT_RESOLVE dt / T) sub-steps (2 to SHORT_MAX),
#: and so is every following step of that contact (a contact gets at least ~30 steps).  The
#: check sees a contact that begins and ends between two steps.  A fast ball's contacts are
#: short (centripetal v^2/(R + r) >> g: it cannot roll), and every one of them needed ~30
#: steps for 1 % in v at 20-40 m/s (measured); no ball of the reference trajectories
#: (tests/test_kernel.py) is ever that fast.  The engine writes them into P_SHORT_* (an
#: infinite P_SHORT_Q2 turns the rule off).
SHORT_SPEED = 5.0
SHORT_STEPS = 30.0
SHORT_RESOLVE = 30.0
SHORT_MAX = 64

# ============================================================================ state in and out
@njit(cache=True)
def _load(st, ist):
    """The state as scalars and tuples: X, Y, P (the Gear 6-tuples of x, y and phi), t,
    W = (the window integrals of v_x, v_y, omega, w_time, w_contact), E = (diss_n, diss_t,
    pn_prev, pt_prev), last_end, liftoff_x, last_fast, contact_time, max_flight, and the
    counters step, n_active, klo, n_imp, n_win (the slots of the same names)."""
    return ((st[0], st[1], st[2], st[3], st[4], st[5]),
            (st[6], st[7], st[8], st[9], st[10], st[11]),
            (st[12], st[13], st[14], st[15], st[16], st[17]),
            st[S_T], (st[S_WSUM_VX], st[S_WSUM_VY], st[S_WSUM_W], st[S_WTIME], st[S_WCONTACT]),
            (st[S_DISS_N], st[S_DISS_T], st[S_PN_PREV], st[S_PT_PREV]),
            st[S_LAST_END], st[S_LIFTOFF_X], st[S_LAST_FAST], st[S_CONTACT_TIME],
            st[S_MAX_FLIGHT], ist[I_STEP], ist[I_NACTIVE], ist[I_KLO], ist[I_NIMP], ist[I_NWIN])


@njit(cache=True)
def _store(st, ist, X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight,
           step, n_active, klo, n_imp, n_win):
    """Write back what `_load` read."""
    for k in range(6):
        st[S_X + k] = X[k]
        st[S_Y + k] = Y[k]
        st[S_P + k] = P[k]
    st[S_T] = t
    st[S_WSUM_VX], st[S_WSUM_VY], st[S_WSUM_W], st[S_WTIME], st[S_WCONTACT] = W
    st[S_DISS_N], st[S_DISS_T], st[S_PN_PREV], st[S_PT_PREV] = E
    st[S_LAST_END] = last_end
    st[S_LIFTOFF_X] = liftoff_x
    st[S_LAST_FAST] = last_fast
    st[S_CONTACT_TIME] = contact_time
    st[S_MAX_FLIGHT] = max_flight
    ist[I_STEP] = step
    ist[I_NACTIVE] = n_active
    ist[I_KLO] = klo
    ist[I_NIMP] = n_imp
    ist[I_NWIN] = n_win


@njit(cache=True, inline="always")
def _contact_params(prm):
    """(R, R + r, (R + r)^2, k_n, gamma_n, gamma_s, mu, half_width, y_lo) from `prm`."""
    reach = prm[P_R] + prm[P_RL]
    return (prm[P_R], reach, reach * reach, prm[P_KN], prm[P_GN], prm[P_GS], prm[P_MU],
            prm[P_HALF_WIDTH], prm[P_Y_LO])


@njit(cache=True, inline="always")
def _motion_params(prm):
    """(1/M, 1/J, g_x, g_y, dt, dt^2/2, 1/dt) from `prm`."""
    dt = prm[P_DT]
    return prm[P_INV_M], prm[P_INV_J], prm[P_GX], prm[P_GY], dt, 0.5 * dt * dt, 1.0 / dt


@njit(cache=True, inline="always")
def _stop_params(prm):
    """(rest_speed^2, rest_time, runaway length, max_time, x_stop, window length) from `prm`."""
    return (prm[P_REST_V2], prm[P_REST_T], prm[P_RUNAWAY], prm[P_TMAX], prm[P_XSTOP],
            prm[P_WTIME])


# ============================================================================ contacts
@njit(cache=True)
def _track_klo(line_x, klo, x_low):
    """The first line ball with centre beyond x_low (klo moves from its last value)."""
    n_line = line_x.shape[0]
    while klo > 0 and line_x[klo - 1] > x_low:
        klo -= 1
    while klo < n_line - 1 and line_x[klo] <= x_low:
        klo += 1
    return klo


@njit(cache=True)
def _deepest_overlap(line_x, k_end, x0, y0, reach):
    """The largest overlap of the ball with the line balls up to k_end within reach, m."""
    xi = 0.0
    k = k_end
    while k >= 0 and line_x[k] > x0 - reach:
        d = math.sqrt((x0 - line_x[k]) ** 2 + y0 * y0)
        if reach - d > xi:
            xi = reach - d
        k -= 1
    return xi


# ============================================================================ windows, stops
@njit(cache=True, inline="always")
def _window_add(W, contact_time, vx, vy, w, dt, in_contact):
    """One MD step of length dt added to the window accumulators W = (integrals of v_x, v_y,
    omega, duration, time in contact) and to the total contact time."""
    w_vx, w_vy, w_w, w_time, w_contact = W
    w_vx += vx * dt
    w_vy += vy * dt
    w_w += w * dt
    w_time += dt
    if in_contact:
        w_contact += dt
        contact_time += dt
    return (w_vx, w_vy, w_w, w_time, w_contact), contact_time


@njit(cache=True, inline="always")
def _finite(t, x, y, p, vx, vy, w):
    """True when none of the time, positions and velocities is NaN or infinite."""
    return (math.isfinite(t) and math.isfinite(x) and math.isfinite(y) and math.isfinite(p)
            and math.isfinite(vx) and math.isfinite(vy) and math.isfinite(w))


@njit(cache=True, inline="always")
def _stop_check(t, x0, vx, vy, w, R, n_active, liftoff_x, last_fast, stops):
    """The stop rules after an MD step: (status, last_fast).  stops = _stop_params(prm)."""
    rest_v2, rest_t, runaway, tmax, xstop, _ = stops
    if vx * vx + vy * vy > rest_v2 or w * w * R * R > rest_v2:
        last_fast = t
    if t - last_fast > rest_t:
        return AT_REST, last_fast
    if n_active == 0 and abs(x0 - liftoff_x) > runaway:
        return RUNAWAY, last_fast
    if x0 >= xstop:
        return DONE_LINE, last_fast
    if t >= tmax:
        return DONE_TIME, last_fast
    return RUNNING, last_fast


# ============================================================================ exact flights
@njit(cache=True)
def flight_contact_time(dx, y, vx, vy, gx, gy, reach, tmax):
    """Exact time in [0, tmax] at which a ball in free flight starts to overlap a line ball.

    The ball's centre relative to the line ball is (dx, y) + (vx, vy) t + (gx, gy) t^2 / 2.
    Its squared distance minus reach^2 is a quartic D(t) (`flight_quartic`, from the 2D dot
    products); the contact starts at its first entering root (`first_entering_root`).
    Returns inf when there is no contact before tmax, and 0 when the ball is already
    overlapping and moving in.
    """
    a = 0.5 * gx
    b = 0.5 * gy
    c4, c3, c2, c1, c0 = flight_quartic(a * a + b * b, a * vx + b * vy, vx * vx + vy * vy,
                                        a * dx + b * y, dx * vx + y * vy, dx * dx + y * y, reach)
    return first_entering_root(c4, c3, c2, c1, c0, tmax)


@njit(cache=True)
def record_impact(imp, row, t, k, nx, ny, vn, vt, w, flight):
    """Write one impact row: time, line ball, angle gamma = atan2(n_x, n_y), v.n, v.s, omega,
    the flight before it, and NaN for the duration (set when the contact ends)."""
    write_row(imp, row, (t, float(k), math.atan2(nx, ny), vn, vt, w, flight, np.nan))


@njit(cache=True)
def _first_contact(line_x, k, x_end, x0, y0, vx, vy, gx, gy, reach, tseg, hit_k, hit_t):
    """The earliest contact of a flight segment among the line balls from k to below x_end.

    Returns (thit, khit, n_hits, full): its time (inf if none within tseg), its line ball (-1
    if none), how many line balls (in hit_k, hit_t, in line order) are hit at that instant
    (within 1e-12 thit + 1e-15: a symmetric drop into a valley touches two at once), and
    whether hit_k was too small to hold them.
    """
    n_line = line_x.shape[0]
    thit = np.inf
    khit = -1
    n_hits = 0
    full = False
    # a line ball the segment's box keeps beyond reach is skipped (`sweep_range`); every
    # horizon below is shorter than T
    T = tseg * (1.0 + 1e-6) + 1e-12
    exl, exh = sweep_range(vx, gx, T)
    ylo, _ = sweep_range(vy, gy, T)
    ymin = y0 + ylo  # the lowest height above the line, if positive
    scale = (abs(vx) + abs(vy)) * T + 0.5 * (abs(gx) + abs(gy)) * T * T + abs(y0) + reach
    reach2 = reach * reach
    while k < n_line and line_x[k] < x_end:
        dx0 = x0 - line_x[k]
        if ymin > 0.0:
            hx = least_offset(dx0, exl, exh)
            far = abs(dx0) + scale
            if hx * hx + ymin * ymin - reach2 > FAR_MARGIN * far * far:
                k += 1
                continue
        # a later contact than the best one so far is of no interest: shrink the horizon
        horizon = thit * (1.0 + 1e-9) + 1e-15 if thit < tseg else tseg
        th = flight_contact_time(dx0, y0, vx, vy, gx, gy, reach, horizon)
        if th < thit:
            thit = th
            khit = k
            j = 0  # keep only the hits at the new earliest instant
            for i in range(n_hits):
                if hit_t[i] <= thit + (1e-12 * thit + 1e-15):
                    hit_k[j] = hit_k[i]
                    hit_t[j] = hit_t[i]
                    j += 1
            n_hits = j
        if th < np.inf and th <= thit + (1e-12 * thit + 1e-15):
            if n_hits < hit_k.shape[0]:
                hit_k[n_hits] = k
                hit_t[n_hits] = th
                n_hits += 1
            else:
                full = True
        k += 1
    return thit, khit, n_hits, full


@njit(cache=True)
def _flight_onset(st, ist, prm, line_x, active_row, imp, hit_k, hit_t, n_hits, thit, vx, vy, w):
    """Start the contacts a flight ends on: record the impacts, and restart Gear.

    The impact is recorded at its exact time with the velocities at that instant; a contact
    with another line ball starting at the same instant (a symmetric drop into a valley) is
    registered with it.  Gear restarts with the derivatives of the contacts' own solution at
    xi = 0+, not the flight's: along each n, M xi'' = -k xi - gamma_n xi' - M g.n, with a
    capped friction -mu sign(v_s) f along s, f = k xi + gamma_n xi'; contacts superpose.
    (The flight's q_2 = g dt^2/2, q_3..5 = 0 leave an error of 6e-3 in the restitution at
    dt = t_c/50; this start makes it ~2e-7.)  (vx, vy, w): the velocities at the impact.
    """
    R = prm[P_R]
    inv_m, inv_j, gx, gy, dt, half_dt2, inv_dt = _motion_params(prm)
    kn, gn, gs, mu = prm[P_KN], prm[P_GN], prm[P_GS], prm[P_MU]
    x0, y0, t = st[S_X], st[S_Y], st[S_T]
    record = (int(prm[P_RECORD]) & RECORD_IMPACTS) != 0
    n_imp = ist[I_NIMP]
    same = 1e-12 * thit + 1e-15
    fx0 = fy0 = tq0 = 0.0
    fx1 = fy1 = tq1 = 0.0
    fx2 = fy2 = tq2 = 0.0
    fx3 = fy3 = tq3 = 0.0
    pn_prev = 0.0
    pt_prev = 0.0
    for i in range(n_hits):
        kk = hit_k[i]
        if hit_t[i] > thit + same:
            continue
        dx = x0 - line_x[kk]
        d = math.sqrt(dx * dx + y0 * y0)
        nx = dx / d
        ny = y0 / d
        vn = vx * nx + vy * ny
        vt = vx * ny - vy * nx
        vs = vt + w * R
        if record:
            record_impact(imp, n_imp, t, kk, nx, ny, vn, vt, w, t - st[S_LAST_END])
        active_row[kk] = n_imp
        n_imp += 1
        ist[I_NACTIVE] += 1
        f0, f1, f2, f3 = onset_series(vn, gx * nx + gy * ny, kn, gn, inv_m)
        cap = mu * abs(f0)
        if gs * abs(vs) < cap:
            # viscous at onset: only its value enters (its rate couples to v_s)
            ft0 = -gs * vs
            mus = 0.0
        else:
            sig = 1.0 if vs > 0.0 else (-1.0 if vs < 0.0 else 0.0)
            ft0 = -mu * sig * abs(f0)
            mus = -mu * sig
        pn_prev += gn * vn * vn  # dissipation powers at the instant of impact
        pt_prev += -ft0 * vs
        # force per unit f along n + mus s, s = (ny, -nx)
        ex = nx + mus * ny
        ey = ny - mus * nx
        fx0 += f0 * nx + ft0 * ny
        fy0 += f0 * ny - ft0 * nx
        tq0 += R * ft0
        fx1 += f1 * ex
        fy1 += f1 * ey
        tq1 += R * mus * f1
        fx2 += f2 * ex
        fy2 += f2 * ey
        tq2 += R * mus * f2
        fx3 += f3 * ex
        fy3 += f3 * ey
        tq3 += R * mus * f3
    ist[I_NIMP] = n_imp
    st[S_PN_PREV] = pn_prev
    st[S_PT_PREV] = pt_prev
    flight = abs(x0 - st[S_LIFTOFF_X])
    if flight > st[S_MAX_FLIGHT]:
        st[S_MAX_FLIGHT] = flight
    st[S_X + 2], st[S_X + 3], st[S_X + 4], st[S_X + 5] = restart_force(gx, fx0, fx1, fx2, fx3,
                                                                       inv_m, dt)
    st[S_Y + 2], st[S_Y + 3], st[S_Y + 4], st[S_Y + 5] = restart_force(gy, fy0, fy1, fy2, fy3,
                                                                       inv_m, dt)
    st[S_P + 2], st[S_P + 3], st[S_P + 4], st[S_P + 5] = restart_torque(tq0, tq1, tq2, tq3,
                                                                        inv_j, dt)


@njit(cache=True)
def _collide(st, ist, prm, line_x, imp, k, vx, vy, w):
    """The event-driven integrator's collision at a flight's contact onset with line ball k:
    if the approach speed -v.n exceeds P_EVENT_V, the velocities (vx, vy, w) at the onset
    leave by `collision_impulse` (e_n, beta0, mu), the impact is recorded with a duration of
    0, the energy lost goes to the books (normal: M (1 - e_n^2) v_n^2 / 2; tangential:
    m_t (v_s^2 - v_s'^2) / 2), and the state in st is set to fly on from there; returns True.
    A slower approach returns False, untouched (the soft contact starts)."""
    R = prm[P_R]
    inv_m, inv_j, dt = prm[P_INV_M], prm[P_INV_J], prm[P_DT]
    x0, y0, t = st[S_X], st[S_Y], st[S_T]
    dx = x0 - line_x[k]
    d = math.sqrt(dx * dx + y0 * y0)
    nx = dx / d
    ny = y0 / d
    vn = vx * nx + vy * ny
    if -vn <= prm[P_EVENT_V]:
        return False
    vt = vx * ny - vy * nx
    vs = vt + w * R
    e_n = prm[P_EN]
    jn, c, _ = collision_impulse(vn, vs * vs, e_n, prm[P_BETA0], prm[P_MU], inv_m, inv_j, R)
    jt = c * vs  # along s = (ny, -nx), at the contact point: angular impulse R jt
    vx2 = vx + (jn * nx + jt * ny) * inv_m
    vy2 = vy + (jn * ny - jt * nx) * inv_m
    w2 = w + R * jt * inv_j
    f = 1.0 + c * (inv_m + R * R * inv_j)  # v_s' = f v_s, |f| <= 1
    st[S_DISS_N] += 0.5 * (1.0 - e_n * e_n) * vn * vn / inv_m
    st[S_DISS_T] += 0.5 * (1.0 - f * f) * vs * vs / (inv_m + R * R * inv_j)
    row = ist[I_NIMP]
    if (int(prm[P_RECORD]) & RECORD_IMPACTS) != 0:
        record_impact(imp, row, t, k, nx, ny, vn, vt, w, t - st[S_LAST_END])
        imp[row, C_DURATION] = 0.0
    ist[I_NIMP] = row + 1
    flight = abs(x0 - st[S_LIFTOFF_X])
    if flight > st[S_MAX_FLIGHT]:
        st[S_MAX_FLIGHT] = flight
    st[S_LAST_END] = t
    st[S_LIFTOFF_X] = x0
    st[S_X + 1], st[S_Y + 1], st[S_P + 1] = vx2 * dt, vy2 * dt, w2 * dt
    if vx2 * vx2 + vy2 * vy2 > prm[P_REST_V2] or w2 * w2 * R * R > prm[P_REST_V2]:
        st[S_LAST_FAST] = t
    return True


def _flight_variant(section, name, event=False):
    """`_flight` with the section recording compiled in (`section`, a closure constant) or out,
    so that a run that does not record it compiles none of it; with `event`, the event-driven
    integrator's flight, which resolves a fast contact onset as an instantaneous collision
    (`_collide`) and flies on."""

    def kernel(st, ist, prm, line_x, active_row, imp, win, sec, hit_k, hit_t):
        """One exact free flight (parabola, constant omega) from the state in st to the next event.

        The event is the first contact, the end of the segment (`flight_span`), or x_stop.
        Windows that close on the way are closed exactly along the parabola, and the crossings
        above line-ball tops are recorded exactly (if asked).  Returns a status; GROW_WINDOWS and
        GROW_SECTION leave the state unchanged.
        """
        R = prm[P_R]
        reach = R + prm[P_RL]
        half_width = prm[P_HALF_WIDTH]
        inv_m, inv_j, gx, gy, dt, half_dt2, inv_dt = _motion_params(prm)
        rest_v2, rest_t, runaway, tmax, xstop, wtime = _stop_params(prm)
        x0, y0, p0, t = st[S_X], st[S_Y], st[S_P], st[S_T]
        vx = st[S_X + 1] * inv_dt
        vy = st[S_Y + 1] * inv_dt
        w = st[S_P + 1] * inv_dt
        v2_start = vx * vx + vy * vy
        tseg, xmin, xmax = flight_span(x0, y0, abs(vx), vx, vy, gx, gy, tmax - t, prm[P_PITCH_MIN],
                                       prm[P_Y_FLOOR])
        if xmin - reach < line_x[0] or xmax + reach > line_x[line_x.shape[0] - 1]:
            return LINE_END
        # the flight ends before the ball sinks below y_floor, so |dx| < half_width
        klo = _track_klo(line_x, ist[I_KLO], xmin - half_width)
        ist[I_KLO] = klo
        thit, khit, n_hits, full = _first_contact(line_x, klo, xmax + half_width, x0, y0, vx, vy,
                                                  gx, gy, reach, tseg, hit_k, hit_t)
        if full:
            return BUFFER_FULL
        tau = thit if khit >= 0 else tseg
        stop_line = False
        if x0 < xstop <= xmax:
            ts = first_reach(x0 - xstop, vx, gx)
            if ts <= tau:
                tau = ts
                khit = -1
                stop_line = True
        if not (0.0 <= tau < np.inf and _finite(t, x0, y0, p0, vx, vy, w)):
            return NONFINITE
        # windows that this flight closes must fit in the table
        need = int((st[S_WTIME] + tau) / wtime) + 1
        if ist[I_NWIN] + need > win.shape[0]:
            ist[I_NEED] = need
            return GROW_WINDOWS
        if section:  # at most two crossings above each line ball in [xmin, xmax]
            need = 2 * (_track_klo(line_x, klo, xmax) - klo) + 4
            if ist[I_NSEC] + need > sec.shape[0]:
                ist[I_NEED] = need
                return GROW_SECTION
            if section_flight(sec, ist, line_x, x0, y0, vx, vy, w, gx, gy, t, tau, reach) != RUNNING:
                return BUFFER_FULL
        # along the parabola, closing every window on the way with its exact integrals
        n_win, w_time, w_contact, t, q, rate, sums = fly(
            (x0, y0, p0), (vx, vy, w), (gx, gy, 0.0), 2,
            (st[S_WSUM_VX], st[S_WSUM_VY], st[S_WSUM_W]), win, ist[I_NWIN], st[S_WTIME],
            st[S_WCONTACT], t, tau, wtime, dt)
        st[S_WSUM_VX], st[S_WSUM_VY], st[S_WSUM_W] = sums
        if n_win < 0:
            return NONFINITE
        ist[I_NWIN] = n_win
        st[S_WTIME] = w_time
        st[S_WCONTACT] = w_contact
        x0, y0, p0, vx, vy = q[0], q[1], q[2], rate[0], rate[1]
        ist[I_NFLIGHT] += 1
        st[S_X], st[S_Y], st[S_P], st[S_T] = x0, y0, p0, t
        st[S_PN_PREV] = 0.0
        st[S_PT_PREV] = 0.0
        st[S_X + 1] = vx * dt
        st[S_Y + 1] = vy * dt
        st[S_X + 2] = half_dt2 * gx
        st[S_Y + 2] = half_dt2 * gy
        st[S_P + 2] = 0.0
        for j in range(3, 6):
            st[S_X + j] = 0.0
            st[S_Y + j] = 0.0
            st[S_P + j] = 0.0
        # |v|^2 is convex in t: its largest value in the flight is at an end
        if max(v2_start, vx * vx + vy * vy) > rest_v2 or w * w * R * R > rest_v2:
            st[S_LAST_FAST] = t
        if khit >= 0:
            resolved = False
            if event:  # an instantaneous collision if fast, with one line ball
                if n_hits == 1:
                    resolved = _collide(st, ist, prm, line_x, imp, khit, vx, vy, w)
            if not resolved:
                _flight_onset(st, ist, prm, line_x, active_row, imp, hit_k, hit_t, n_hits, thit,
                              vx, vy, w)
        elif abs(x0 - st[S_LIFTOFF_X]) > runaway:
            st[S_MAX_FLIGHT] = abs(x0 - st[S_LIFTOFF_X])
            return RUNAWAY
        if stop_line or x0 >= xstop:
            return DONE_LINE
        if t >= tmax:
            return DONE_TIME
        return RUNNING

    kernel.__name__ = kernel.__qualname__ = name
    return njit(cache=True)(kernel)


def _separate_variant(section, name):
    """`_separate` with the section recording compiled in (`section`) or out (as
    `_flight_variant`)."""

    def kernel(st, ist, prm, line_x, imp, sec, sx, sy, sp, t_start, ended, ended_row, n_ended,
               step):
        """The last contact ended inside this step: stop the step at the exact separation.

        Rather than correct the step with a force that switched off half-way (the corrector passes
        on only part of such a jump, an error of ~1 % in e_n at dt = t_c/50), the step is cut at
        the separation on its Gear polynomial (sx, sy, sp: the step's starting polynomials, scaled
        for a step of `step` s: dt, or a short contact's sub-step) and the state set there, ready
        to fly.  The contacts' durations end at their exact instants.
        """
        R = prm[P_R]
        reach = R + prm[P_RL]
        gn, gs, mu = prm[P_GN], prm[P_GS], prm[P_MU]
        dt = step
        inv_dt = 1.0 / dt
        record = (int(prm[P_RECORD]) & RECORD_IMPACTS) != 0
        u_sep = 0.0
        u_first = 0.0  # the first ended contact's separation, not computed twice
        for i in range(n_ended):
            u = separation((sx, sy), (line_x[ended[i]], 0.0), reach, 0.0)
            if i == 0:
                u_first = u
            if u > u_sep:
                u_sep = u
        if u_sep <= 0.0:
            # No ended contact overlapped at the step's start: a grazing touch, which a flight
            # can find at its own start (a ball skimming the tops, touching a line ball
            # tangentially).  Cutting here would set the state back to the step's start, and the
            # flight would find the same touch again, forever; the caller takes the step whole
            # instead (it had no contact force).  The contacts' durations stand as the step set
            # them.
            return NO_CUT
        for i in range(n_ended):
            if record:
                row = ended_row[i]
                u = u_first if i == 0 else separation((sx, sy), (line_x[ended[i]], 0.0), reach,
                                                      0.0)
                imp[row, C_DURATION] = t_start + u * dt - imp[row, C_T]
        xa, xd = taylor(sx, u_sep)
        ya, yd = taylor(sy, u_sep)
        pa, pd = taylor(sp, u_sep)
        vx = xd * inv_dt
        vy = yd * inv_dt
        w = pd * inv_dt
        # dissipation power at separation (xi = 0: F_n = -gamma_n v_n, capped friction)
        psn = 0.0
        pst = 0.0
        if n_ended > 0:
            kk = ended[n_ended - 1]
            dx = xa - line_x[kk]
            d = math.sqrt(dx * dx + ya * ya)
            nx = dx / d
            ny = ya / d
            vn = vx * nx + vy * ny
            vs = vx * ny - vy * nx + w * R
            psn = gn * vn * vn
            pst = min(gs * abs(vs), mu * gn * abs(vn)) * abs(vs)
        h = u_sep * dt
        st[S_DISS_N] += 0.5 * (st[S_PN_PREV] + psn) * h
        st[S_DISS_T] += 0.5 * (st[S_PT_PREV] + pst) * h
        st[S_PN_PREV] = 0.0
        st[S_PT_PREV] = 0.0
        st[S_WSUM_VX] += xa - sx[0]
        st[S_WSUM_VY] += ya - sy[0]
        st[S_WSUM_W] += w * h
        st[S_WTIME] += h
        st[S_WCONTACT] += h
        st[S_CONTACT_TIME] += h
        st[S_X], st[S_Y], st[S_P] = xa, ya, pa
        state_dt = prm[P_DT]
        st[S_X + 1], st[S_Y + 1], st[S_P + 1] = vx * state_dt, vy * state_dt, w * state_dt
        t = t_start + h
        st[S_T] = t
        st[S_LAST_END] = t
        st[S_LIFTOFF_X] = xa
        if section:  # crossings in the cut step, on its polynomial
            return section_steps(sec, ist, line_x, sx, sy, sp, 0.0, u_sep, t, dt, reach, n_ended)
        return RUNNING

    kernel.__name__ = kernel.__qualname__ = name
    return njit(cache=True)(kernel)


# ============================================================================ the section
@njit(cache=True)
def _record_crossing(sec, ist, t, k, vx, vy, w, h, contacts, direction):
    """Write one section row (SC_* columns); BUFFER_FULL if the table has no room."""
    n = ist[I_NSEC]
    if n >= sec.shape[0]:
        return BUFFER_FULL
    sec[n, SC_T] = t
    sec[n, SC_K] = k
    sec[n, SC_VX] = vx
    sec[n, SC_VY] = vy
    sec[n, SC_OMEGA] = w
    sec[n, SC_H] = h
    sec[n, SC_CONTACTS] = contacts
    sec[n, SC_DIR] = direction
    ist[I_NSEC] = n + 1
    return RUNNING


@njit(cache=True)
def _level_crossing(q, level, lo, hi):
    """u in [lo, hi] where the polynomial sum_k q[k] u^k (q a 6-tuple) equals `level`.

    Safeguarded Newton from the linear interpolation, the bracket [lo, hi] kept; if the ends
    do not bracket the level (the polynomial's ends and the steps' states differ by rounding
    and the scheme's error), the nearer end.
    """
    f_lo = taylor(q, lo)[0] - level
    f_hi = taylor(q, hi)[0] - level
    if f_lo == 0.0:
        return lo
    if (f_lo > 0.0) == (f_hi > 0.0):
        return lo if abs(f_lo) < abs(f_hi) else hi
    a, b = lo, hi
    u = lo + (hi - lo) * f_lo / (f_lo - f_hi)
    for _ in range(60):
        f, df = taylor(q, u)
        f -= level
        if f == 0.0:
            return u
        if (f > 0.0) == (f_lo > 0.0):
            a = u
        else:
            b = u
        if b - a <= 1e-15 * (1.0 + abs(u)):
            break
        un = u - f / df if df != 0.0 else 0.5 * (a + b)
        u = un if a < un < b else 0.5 * (a + b)
    return u


@njit(cache=True)
def section_steps(sec, ist, line_x, X, Y, P, u_lo, u_hi, t_hi, dt, top, contacts):
    """Record the crossings above line-ball tops during an MD step, interpolated on a Gear
    polynomial: X, Y, P (6-tuples) describe the motion for u in [u_lo, u_hi] (in steps), t_hi
    is the time at u_hi, where the ball is at x = X(u_hi).  Gear and the hybrid pass the
    corrected state and u in [-1, 0] (the fifth-order polynomial of the step's end); Verlet its
    position, velocity and acceleration (second order); the hybrid's cut step its starting
    polynomial on [0, u_sep].  Returns a status (BUFFER_FULL if the table overflows)."""
    x_end = taylor(X, u_hi)[0]
    k = ist[I_KSEC]
    u0 = u_lo
    while True:
        if x_end >= line_x[k + 1]:
            k_cross, direction = k + 1, 1.0
        elif x_end < line_x[k]:
            k_cross, direction = k, -1.0
        else:
            break
        u = _level_crossing(X, line_x[k_cross], u0, u_hi)
        _, xd = taylor(X, u)
        yv, yd = taylor(Y, u)
        _, pd = taylor(P, u)
        if _record_crossing(sec, ist, t_hi + (u - u_hi) * dt, k_cross, xd / dt, yd / dt, pd / dt,
                            yv - top, contacts, direction) != RUNNING:
            return BUFFER_FULL
        k = k + 1 if direction > 0.0 else k - 1
        ist[I_KSEC] = k
        u0 = u
    return RUNNING


@njit(cache=True)
def _quadratic_level(x0, vx, gx, level, rising, after, before):
    """The time s in (after, before] at which x0 + vx s + gx s^2 / 2 reaches `level` moving up
    (rising) or down in x; inf if none."""
    c = x0 - level
    if gx == 0.0:
        if vx == 0.0 or (vx > 0.0) != rising:
            return np.inf
        s = -c / vx
        return s if after < s <= before else np.inf
    disc = vx * vx - 2.0 * gx * c
    if disc < 0.0:
        return np.inf
    sq = math.sqrt(disc)
    q = -0.5 * (vx + sq) if vx >= 0.0 else -0.5 * (vx - sq)
    r1 = q / (0.5 * gx)
    r2 = c / q if q != 0.0 else r1
    best = np.inf
    for s in (r1, r2):
        if after < s <= before and s < best and ((vx + gx * s) > 0.0) == rising:
            best = s
    return best


@njit(cache=True)
def section_flight(sec, ist, line_x, x0, y0, vx, vy, w, gx, gy, t0, tau, top):
    """Record the crossings above line-ball tops during a flight, exactly: the centre moves as
    (x0, y0) + (vx, vy) s + (gx, gy) s^2 / 2 with constant omega w for s in (0, tau], from t0.
    Returns a status (BUFFER_FULL if the table overflows)."""
    k = ist[I_KSEC]
    after = 0.0
    while True:
        s_up = _quadratic_level(x0, vx, gx, line_x[k + 1], True, after, tau)
        s_down = _quadratic_level(x0, vx, gx, line_x[k], False, after, tau)
        if s_up == np.inf and s_down == np.inf:
            break
        up = s_up <= s_down
        s = s_up if up else s_down
        if _record_crossing(sec, ist, t0 + s, k + 1 if up else k, vx + gx * s, vy + gy * s, w,
                            y0 + (vy + 0.5 * gy * s) * s - top, 0, 1.0 if up else -1.0) \
                != RUNNING:
            return BUFFER_FULL
        k = k + 1 if up else k - 1
        ist[I_KSEC] = k
        after = s
    return RUNNING


_flight = _flight_variant(False, "_flight")
_flight_section = _flight_variant(True, "_flight_section")
_flight_event = _flight_variant(False, "_flight_event", True)
_flight_event_section = _flight_variant(True, "_flight_event_section", True)
_separate = _separate_variant(False, "_separate")
_separate_section = _separate_variant(True, "_separate_section")


def _short_step_variant(section, name):
    """`_short_step` with the section recording compiled in (`section`) or out (as
    `_flight_variant`)."""
    separate = _separate_section if section else _separate

    def kernel(st, ist, prm, line_x, active_row, imp, win, sec, ended, ended_row, m, hybrid):
        """One timestep of the state in st taken in m sub-steps (a short contact:
        `_short_count`, `_substeps`), then what the loop does after a step: the hybrid's cut
        at the separation if its last contact ended, the check for passing through the line,
        the section, the window, the stop rules.  Not inlined into the loop, which it would
        double in size (and in compile time), for steps that only a fast ball takes.  Returns
        a status; GROW_IMPACTS (room for m sub-steps of impacts) leaves the state unchanged."""
        R, reach, reach2, kn, gn, gs, mu, half_width, y_lo = _contact_params(prm)
        dt = prm[P_DT]
        inv_dt = 1.0 / dt
        stops = _stop_params(prm)
        wtime = stops[5]
        rec_imp = (int(prm[P_RECORD]) & RECORD_IMPACTS) != 0
        (X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight, step,
         n_active, klo, n_imp, n_win) = _load(st, ist)
        need = m * int(prm[P_SLOTS])
        if rec_imp and n_imp + need > imp.shape[0]:
            ist[I_NEED] = need
            return GROW_IMPACTS
        n_line = line_x.shape[0]
        if X[0] - 2.0 * reach < line_x[0] or X[0] + 2.0 * reach > line_x[n_line - 1]:
            return LINE_END
        klo = _track_klo(line_x, klo, X[0] - (half_width if Y[0] >= y_lo else reach))
        (X, Y, P, t, E, W, contact_time, n_active, n_imp, last_end, liftoff_x, max_flight,
         status, n_ended, cut, start) = _substeps(
            m, X, Y, P, t, E, W, contact_time, n_active, n_imp, last_end, liftoff_x, max_flight,
            klo, line_x, active_row, imp, ended, ended_row, prm, rec_imp, hybrid)
        step += 1
        ist[I_NSUB] += 1
        ist[I_SUBM] = m if n_active > 0 else 0
        _store(st, ist, X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time,
               max_flight, step, n_active, klo, n_imp, n_win)
        if status != RUNNING:
            return status
        if cut:  # the hybrid's last contact ended in a sub-step: cut it there, and fly
            return separate(st, ist, prm, line_x, imp, sec, start[0], start[1], start[2],
                            start[3], ended, ended_row, n_ended, dt / m)
        x0, y0, p0 = X[0], Y[0], P[0]
        vx, vy, w = X[1] * inv_dt, Y[1] * inv_dt, P[1] * inv_dt
        if y0 < prm[P_Y_DEEP]:  # passing through the line, as after a step
            xi = _deepest_overlap(line_x, _track_klo(line_x, klo, x0 + reach), x0, y0, reach)
            if xi > prm[P_XI_STOP]:
                st[S_STOP_OVERLAP] = xi
                return THROUGH_LINE
        if section and not line_x[ist[I_KSEC]] <= x0 < line_x[ist[I_KSEC] + 1]:
            if section_steps(sec, ist, line_x, X, Y, P, -1.0, 0.0, t, dt, reach,
                             n_active) != RUNNING:
                return BUFFER_FULL
        if window_due(W[3], wtime, dt):  # the sub-steps added their window time
            window_write(win, n_win, t, W[3], (x0, y0, p0), (W[0], W[1], W[2]), W[4])
            st[S_WSUM_VX] = st[S_WSUM_VY] = st[S_WSUM_W] = st[S_WTIME] = st[S_WCONTACT] = 0.0
            ist[I_NWIN] = n_win + 1
        status, last_fast = _stop_check(t, x0, vx, vy, w, R, n_active, liftoff_x, last_fast,
                                        stops)
        st[S_LAST_FAST] = last_fast
        if status == RUNAWAY:
            st[S_MAX_FLIGHT] = abs(x0 - liftoff_x)
        return status

    kernel.__name__ = kernel.__qualname__ = name
    return njit(cache=True)(kernel)


_short_step = _short_step_variant(False, "_short_step")
_short_step_section = _short_step_variant(True, "_short_step_section")


# ============================================================================ short contacts
@njit(cache=True, inline="always")
def _rescaled(q, s):
    """A Gear 6-tuple for a step s times as long: q_k scales as s^k (the same polynomial in
    time)."""
    s2 = s * s
    s3 = s2 * s
    return (q[0], q[1] * s, q[2] * s2, q[3] * s3, q[4] * s3 * s, q[5] * s3 * s2)


@njit(cache=True)
def _short_count(prm, line_x, klo, x, y, vx, vy, reach):
    """How many sub-steps the step from (x, y) with velocity (vx, vy) needs: 1 unless the
    straight motion x + v s, 0 <= s <= dt, passes through a line ball's contact circle along a
    chord shorter than P_SHORT_T (the contact's duration, exact for a grazing pass at high
    speed, where gravity and the contact force hardly bend the path within it; the force
    only shortens it), then ceil(P_SHORT_RES / T) capped at P_SHORT_MAX (and at least 2).
    A contact in progress is judged by the chord through the ball's position now."""
    dt = prm[P_DT]
    v2 = vx * vx + vy * vy
    ell = math.sqrt(v2) * dt  # the step's length, m
    reach2 = reach * reach
    n_line = line_x.shape[0]
    k = klo - 1 if klo > 0 else 0
    t_min = prm[P_SHORT_T]
    while k < n_line and line_x[k] < x + reach + ell:
        dx = x - line_x[k]
        if dx < reach + ell:
            dv = dx * vx + y * vy
            disc = dv * dv - v2 * (dx * dx + y * y - reach2)
            if disc > 0.0:
                sq = math.sqrt(disc)
                if -dv + sq > 0.0 and -dv - sq < v2 * dt:  # the chord meets [0, dt]
                    chord = 2.0 * sq / v2
                    if chord < t_min:
                        t_min = chord
        k += 1
    if t_min >= prm[P_SHORT_T]:
        return 1
    m_max = int(prm[P_SHORT_MAX])
    if t_min * m_max <= prm[P_SHORT_RES]:
        return m_max
    return max(2, int(math.ceil(prm[P_SHORT_RES] / t_min)))


@njit(cache=True, inline="always")
def _predicted(X, Y, P, inv_dt):
    """Gear's prediction of a step of the 6-tuples X, Y, P (q_k = dt^k / k! d^k q / dt^k, for
    a step dt = 1 / inv_dt), and the velocities (vx, vy, w) that the forces take, the
    predicted q_1 / dt.  Returns (X, Y, P, vx, vy, w)."""
    X, Y, P = gear_predict(X), gear_predict(Y), gear_predict(P)
    return X, Y, P, X[1] * inv_dt, Y[1] * inv_dt, P[1] * inv_dt


@njit(cache=True, inline="always")
def _drifted(X, Y, P, inv_dt):
    """Verlet's half kick and drift of a step (`verlet_drift`), and the velocities the forces
    take: the full-step velocity estimated with the old acceleration, which keeps the
    velocity-dependent forces second-order (the bare half-step velocity is first-order)."""
    X, Y, P = verlet_drift(X), verlet_drift(Y), verlet_drift(P)
    return X, Y, P, (X[1] + X[2]) * inv_dt, (Y[1] + Y[2]) * inv_dt, (P[1] + P[2]) * inv_dt


@njit(cache=True, inline="always")
def _accelerations(fx, fy, tq, half_dt2, inv_m, inv_j, gx, gy):
    """dt^2/2 times the accelerations of the force (fx, fy) and torque tq found at a step's
    predicted state, with gravity (gx, gy): what Gear's corrector and Verlet's second half
    kick take (half_dt2 = dt^2 / 2; inv_m = 1/m, inv_j = 1/J)."""
    return half_dt2 * (fx * inv_m + gx), half_dt2 * (fy * inv_m + gy), half_dt2 * (tq * inv_j)


@njit(cache=True, inline="always")
def _corrected(X, Y, P, q):
    """Gear's correction of X, Y, P with q = dt^2/2 times the accelerations
    (`_accelerations`)."""
    return gear_correct(X, q[0]), gear_correct(Y, q[1]), gear_correct(P, q[2])


@njit(cache=True, inline="always")
def _scan_forces(k, k_end, x0, y0, vx, vy, w, line_x, active_row, pair):
    """The line balls k..k_end at a step's (or a sub-step's) predicted state, the ball's
    centre at (x0, y0), velocities (vx, vy, w): the forces, torque and dissipation powers of
    those that overlap it (`pair_force_2d`), summed, and how many contacts began (no open
    impact row in active_row) or ended (an open row, no overlap) since the last step.

    Returns ((fx, fy, tq, pn, pt), n_events).  It reads the arrays and writes nothing: the
    events' bookkeeping is `_scan_events`'s, called only when there are events.  pair: (R,
    reach, reach2, kn, gn, gs, mu), the contact parameters (`_contact_params`)."""
    R, reach, reach2, kn, gn, gs, mu = pair
    fx = fy = tq = pn = pt = 0.0
    n_events = 0
    while k <= k_end:
        dx = x0 - line_x[k]
        d2 = dx * dx + y0 * y0
        if d2 < reach2:
            fxk, fyk, tqk, pnk, ptk, _, _, _, _, _ = pair_force_2d(dx, y0, d2, vx, vy, w, R,
                                                                   reach, kn, gn, gs, mu)
            fx += fxk
            fy += fyk
            tq += tqk
            pn += pnk
            pt += ptk
            if active_row[k] < 0:
                n_events += 1
        elif active_row[k] >= 0:
            n_events += 1
        k += 1
    return (fx, fy, tq, pn, pt), n_events


@njit(cache=True, inline="always")
def _scan_events(k, k_end, x0, y0, vx, vy, w, t, dt, line_x, active_row, imp, ended, ended_row,
                 n_imp, n_active, last_end, liftoff_x, max_flight, rec_imp, hybrid, pair):
    """The contact events of the line balls k..k_end in the step (or sub-step) dt that ends
    at t, at the predicted state `_scan_forces` saw, in the order of the line: a contact
    that began is an impact (its normal and velocities `pair_force_2d`'s again, the same
    bits), recorded at `onset_time` (`record_impact`, with its flight time if it ends a
    flight) and opened in active_row; one that ended is closed at `end_time`
    (`_contact_ends`), and the last one to end sets the flight's start (last_end,
    liftoff_x).

    Returns (n_imp, n_active, last_end, liftoff_x, max_flight, n_ended, full): n_ended
    contacts ended (in `ended`, `ended_row` for the hybrid's cut); full when those buffers
    had no room (BUFFER_FULL).  pair: (R, reach, reach2, kn, gn, gs, mu), the contact
    parameters (`_contact_params`)."""
    R, reach, reach2, kn, gn, gs, mu = pair
    was_airborne = n_active == 0
    n_ended = np.int64(0)
    full = False
    while k <= k_end:
        dx = x0 - line_x[k]
        d2 = dx * dx + y0 * y0
        if d2 < reach2 and active_row[k] < 0:  # the contact began since the last step
            _, _, _, _, _, nx, ny, vn, vt, xi = pair_force_2d(dx, y0, d2, vx, vy, w, R, reach,
                                                              kn, gn, gs, mu)
            t_on = onset_time(t, dt, xi, vn)
            if rec_imp:
                record_impact(imp, n_imp, t_on, k, nx, ny, vn, vt, w,
                              t_on - last_end if was_airborne else 0.0)
            if was_airborne and abs(x0 - liftoff_x) > max_flight:
                max_flight = abs(x0 - liftoff_x)
            active_row[k] = n_imp
            n_imp += 1
            n_active += 1
        elif d2 >= reach2 and active_row[k] >= 0:  # the contact ended since the last step
            t_off = end_time(t, dt, d2, vx * dx + vy * y0, reach)
            n_ended, full_k = _contact_ends(imp, active_row, ended, ended_row, n_ended, k, t_off,
                                            rec_imp, hybrid)
            full = full or full_k
            n_active -= 1
            if n_active == 0:
                last_end = t_off
                liftoff_x = x0
        k += 1
    return n_imp, n_active, last_end, liftoff_x, max_flight, n_ended, full


@njit(cache=True)
def _substeps(m, X, Y, P, t, E, W, contact_time, n_active, n_imp, last_end, liftoff_x,
              max_flight, klo, line_x, active_row, imp, ended, ended_row, prm, rec_imp, hybrid):
    """One timestep taken as m Gear sub-steps of h = dt/m (a short contact, `_short_count`):
    Gear's state rescaled to h and back (q_k by (1/m)^k, then m^k), each sub-step predicted,
    its contact forces, impacts, contact ends, dissipation and window time as the loop's
    step, with h for dt.  The hybrid stops at the sub-step in which its last contact ends
    (with an overlap at the sub-step's start), for the loop to cut it at the separation.

    Returns (X, Y, P, t, E, W, contact_time, n_active, n_imp, last_end, liftoff_x,
    max_flight, status, n_ended, cut, (Xs, Ys, Ps, ts)): the state after the step (or, when
    `cut`, after the sub-step in which the last contact ended, whose start is Xs, Ys, Ps at
    ts, in sub-steps), and the n_ended contacts that ended in it (`ended`, `ended_row`)."""
    R, reach, reach2, kn, gn, gs, mu, half_width, y_lo = _contact_params(prm)
    pair = (R, reach, reach2, kn, gn, gs, mu)
    inv_m, inv_j, gx, gy, dt, _, _ = _motion_params(prm)
    n_line = line_x.shape[0]
    h = dt / m
    inv_h = 1.0 / h
    half_h2 = 0.5 * h * h
    s = 1.0 / m
    X, Y, P = _rescaled(X, s), _rescaled(Y, s), _rescaled(P, s)
    status = RUNNING
    n_ended = np.int64(0)
    cut = False
    Xs, Ys, Ps, ts = X, Y, P, t
    for _ in range(m):
        Xs, Ys, Ps, ts = X, Y, P, t
        X, Y, P, vx, vy, w = _predicted(X, Y, P, inv_h)
        x0, y0 = X[0], Y[0]
        t += h
        k = klo - 1 if klo > 0 else 0
        k_end = k - 1  # the last line ball within reach
        while k_end < n_line - 1 and line_x[k_end + 1] < x0 + reach:
            k_end += 1
        (fx, fy, tq, pn, pt), n_events = _scan_forces(k, k_end, x0, y0, vx, vy, w, line_x,
                                                      active_row, pair)
        n_ended = np.int64(0)
        if n_events > 0:
            n_imp, n_active, last_end, liftoff_x, max_flight, n_ended, full = _scan_events(
                k, k_end, x0, y0, vx, vy, w, t, h, line_x, active_row, imp, ended, ended_row,
                n_imp, n_active, last_end, liftoff_x, max_flight, rec_imp, hybrid, pair)
            if full:
                status = BUFFER_FULL
        if status != RUNNING:
            break
        if hybrid and n_active == 0 and n_ended > 0:
            for i in range(n_ended):
                if separation((Xs, Ys), (line_x[ended[i]], 0.0), reach, 0.0) > 0.0:
                    cut = True
            if cut:
                break
        E = dissipate(E, pn, pt, h)
        X, Y, P = _corrected(X, Y, P, _accelerations(fx, fy, tq, half_h2, inv_m, inv_j, gx, gy))
        W, contact_time = _window_add(W, contact_time, X[1] * inv_h, Y[1] * inv_h,
                                      P[1] * inv_h, h, n_active > 0)
    if not cut:
        X, Y, P = _rescaled(X, float(m)), _rescaled(Y, float(m)), _rescaled(P, float(m))
        if n_active == 0:
            # airborne: the exact flight's derivatives (Gear's q_3..q_5 of the sub-steps' contact,
            # scaled by m^k, would ring through the flight)
            half_dt2 = 0.5 * dt * dt
            X = (X[0], X[1], half_dt2 * gx, 0.0, 0.0, 0.0)
            Y = (Y[0], Y[1], half_dt2 * gy, 0.0, 0.0, 0.0)
            P = (P[0], P[1], 0.0, 0.0, 0.0, 0.0)
    return (X, Y, P, t, E, W, contact_time, n_active, n_imp, last_end, liftoff_x, max_flight,
            status, n_ended, cut, (Xs, Ys, Ps, ts))


# ============================================================================ the stepping loop
#: Each compiled copy of `_md_loop` has its own `scheme`, `section`, `event` and `short`
#: (`_compiled_loop`); these are unused.
scheme = section = short = None
event = False


def _md_loop(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """At most max_steps steps of `scheme`, recording the section if `section`, then the
    status checked (`_checked`): not compiled itself, each `_run_*` is a copy of it with both
    compile-time constants (`_compiled_loop`), so that each variant runs its own loop.  A
    hybrid flight counts as one step."""
    hybrid = scheme == SCHEME_HYBRID
    R, reach, reach2, kn, gn, gs, mu, half_width, y_lo = _contact_params(prm)
    pair = (R, reach, reach2, kn, gn, gs, mu)
    inv_m, inv_j, gx, gy, dt, half_dt2, inv_dt = _motion_params(prm)
    stops = _stop_params(prm)
    wtime = stops[5]
    n_line, x_first, x_last = line_x.shape[0], line_x[0], line_x[line_x.shape[0] - 1]
    (imp_room, slots), cap_win = _imp_room(prm, imp), win.shape[0]
    rec_imp = (int(prm[P_RECORD]) & RECORD_IMPACTS) != 0
    xi_stop, y_deep = prm[P_XI_STOP], prm[P_Y_DEEP]
    short_q2 = prm[P_SHORT_Q2]
    ended, ended_row, hit_k, hit_t = _event_buffers(prm)
    status = RUNNING
    (X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight, step, n_active,
     klo, n_imp, n_win) = _load(st, ist)
    for _ in range(max_steps):
        status, need = _room(n_imp, n_win, imp_room, cap_win, slots)
        if section and ist[I_NSEC] + 4 > sec.shape[0]:  # crossings: one a step, but 4 fit
            status, need = GROW_SECTION, 4
        if status != RUNNING:
            ist[I_NEED] = need
            break
        if hybrid and n_active == 0:  # an exact flight to the next event, on the arrays
            _store(st, ist, X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time,
                   max_flight, step, n_active, klo, n_imp, n_win)
            args = (st, ist, prm, line_x, active_row, imp, win, sec, hit_k, hit_t)
            if event:  # the event-driven integrator's flight (instantaneous collisions)
                status = _flight_event_section(*args) if section else _flight_event(*args)
            else:
                status = _flight_section(*args) if section else _flight(*args)
            (X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight, step,
             n_active, klo, n_imp, n_win) = _load(st, ist)
            if status != RUNNING:
                break
            continue
        X0, Y0, P0, t0 = X, Y, P, t  # the step's start (the hybrid's exact separation)
        if scheme != SCHEME_VERLET and not event and X[1] * X[1] + Y[1] * Y[1] > short_q2:
            if not short:  # this loop has no sub-steps: the one that has them takes over
                status = NEED_SHORT
                break
            m = _short_count(prm, line_x, klo, X[0], Y[0], X[1] * inv_dt, Y[1] * inv_dt, reach)
            if n_active > 0 and ist[I_SUBM] > m:  # a sub-stepped contact goes on in sub-steps
                m = ist[I_SUBM]
            if m > 1:  # a short contact in this step: sub-steps (docs/model.md, "Short contacts")
                _store(st, ist, X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time,
                       max_flight, step, n_active, klo, n_imp, n_win)
                args = (st, ist, prm, line_x, active_row, imp, win, sec, ended, ended_row, m,
                        hybrid)
                status = _short_step_section(*args) if section else _short_step(*args)
                (X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight,
                 step, n_active, klo, n_imp, n_win) = _load(st, ist)
                if status != RUNNING:
                    break
                continue
        if scheme == SCHEME_VERLET:  # ---- predict (Gear) or drift (Verlet)
            X, Y, P, vx, vy, w = _drifted(X, Y, P, inv_dt)
        else:
            X, Y, P, vx, vy, w = _predicted(X, Y, P, inv_dt)
        x0, y0 = X[0], Y[0]
        t += dt
        step += 1
        # ---- forces of the line balls within reach (the cost does not depend on n_line)
        if x0 - reach < x_first or x0 + reach > x_last:
            status = LINE_END
            break
        hw = half_width if y0 >= y_lo else reach
        while klo > 0 and line_x[klo - 1] > x0 - hw:
            klo -= 1
        while klo < n_line - 1 and line_x[klo] <= x0 - hw:
            klo += 1
        # one line ball on each side of the window may still be flagged in contact from the
        # last step, and is checked so that its contact ends
        k = klo - 1 if klo > 0 else 0
        k_end = klo
        while k_end < n_line - 1 and line_x[k_end] < x0 + hw:
            k_end += 1
        (fx, fy, tq, pn, pt), n_events = _scan_forces(k, k_end, x0, y0, vx, vy, w, line_x,
                                                      active_row, pair)
        n_ended = np.int64(0)  # not a literal: one signature of _scan_events
        if n_events > 0:  # impacts and contacts' ends (`_scan_events`)
            n_imp, n_active, last_end, liftoff_x, max_flight, n_ended, full = _scan_events(
                k, k_end, x0, y0, vx, vy, w, t, dt, line_x, active_row, imp, ended, ended_row,
                n_imp, n_active, last_end, liftoff_x, max_flight, rec_imp, hybrid, pair)
            if full:
                status = BUFFER_FULL
        if y0 < y_deep:  # low enough for an overlap beyond xi_stop, which no physical contact has
            xi = _deepest_overlap(line_x, k_end, x0, y0, reach)
            if xi > xi_stop:  # the ball is passing through the line
                st[S_STOP_OVERLAP] = xi
                status = THROUGH_LINE
                break
        if hybrid and status != RUNNING:  # BUFFER_FULL
            break
        if hybrid and n_active == 0:  # the last contact ended in this step: cut it there
            _store(st, ist, X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time,
                   max_flight, step, n_active, klo, n_imp, n_win)
            args = (st, ist, prm, line_x, imp, sec, X0, Y0, P0, t0, ended, ended_row, n_ended, dt)
            status = _separate_section(*args) if section else _separate(*args)
            (X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight, step,
             n_active, klo, n_imp, n_win) = _load(st, ist)
            if status == NO_CUT:  # a grazing touch: the step, free of contact forces, stands
                status = RUNNING
            elif status != RUNNING:
                break
            else:
                continue
        E = dissipate(E, pn, pt, dt)
        q = _accelerations(fx, fy, tq, half_dt2, inv_m, inv_j, gx, gy)
        if scheme == SCHEME_VERLET:  # ---- correct (Gear) or second half kick (Verlet)
            X, Y, P = verlet_kick(X, q[0]), verlet_kick(Y, q[1]), verlet_kick(P, q[2])
        else:
            X, Y, P = _corrected(X, Y, P, q)
        x0, y0, p0 = X[0], Y[0], P[0]
        vx, vy, w = X[1] * inv_dt, Y[1] * inv_dt, P[1] * inv_dt
        if section and not line_x[ist[I_KSEC]] <= x0 < line_x[ist[I_KSEC] + 1]:
            if section_steps(sec, ist, line_x, X, Y, P, -1.0, 0.0, t, dt, reach,
                             n_active) != RUNNING:
                status = BUFFER_FULL
                break
        # ---- observe
        W, contact_time = _window_add(W, contact_time, vx, vy, w, dt, n_active > 0)
        if window_due(W[3], wtime, dt):
            window_write(win, n_win, t, W[3], (x0, y0, p0), (W[0], W[1], W[2]), W[4])
            n_win += 1
            W = (0.0, 0.0, 0.0, 0.0, 0.0)
        status, last_fast = _stop_check(t, x0, vx, vy, w, R, n_active, liftoff_x, last_fast,
                                        stops)
        if status != RUNNING:
            if status == RUNAWAY:
                max_flight = abs(x0 - liftoff_x)
            break
    _store(st, ist, X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight,
           step, n_active, klo, n_imp, n_win)
    return _checked(st, ist, status)


@njit(cache=True, inline="always")
def _contact_ends(imp, active_row, ended, ended_row, n_ended, k, t_off, rec_imp, hybrid):
    """Line ball k's contact ended at t_off: its duration, closed in active_row, and (hybrid)
    noted as the n_ended-th contact that ended in the step.  Returns (n_ended, full): full
    when the event buffers have no room (BUFFER_FULL)."""
    row = active_row[k]
    if rec_imp:
        imp[row, C_DURATION] = t_off - imp[row, C_T]
    active_row[k] = -1
    if not hybrid:
        return n_ended, False
    if n_ended >= ended.shape[0]:
        return n_ended, True
    ended[n_ended] = k
    ended_row[n_ended] = row
    return n_ended + 1, False


@njit(cache=True, inline="always")
def _room(n_imp, n_win, imp_room, cap_win, slots):
    """(GROW_IMPACTS or GROW_WINDOWS or RUNNING, rows needed) before a step or a flight:
    `slots` impact rows and one window row must be free."""
    if n_imp > imp_room:
        return GROW_IMPACTS, slots
    if n_win >= cap_win:
        return GROW_WINDOWS, 1
    return RUNNING, 0


@njit(cache=True)
def _imp_room(prm, imp):
    """(the last impact count at which `slots` more rows still fit, slots)."""
    slots = int(prm[P_SLOTS])  # the most line balls within reach at once
    if int(prm[P_RECORD]) & RECORD_IMPACTS:
        return imp.shape[0] - slots, slots
    return np.iinfo(np.int64).max, slots


@njit(cache=True)
def _event_buffers(prm):
    """The per-step event buffers: line balls (and their impact rows) whose contact ended in
    a step, and line balls a flight reaches at once (and when); P_SLOTS long."""
    slots = int(prm[P_SLOTS])
    return (np.empty(slots, dtype=np.int64), np.empty(slots, dtype=np.int64),
            np.empty(slots, dtype=np.int64), np.empty(slots))


@njit(cache=True)
def _checked(st, ist, status):
    """The status, NONFINITE if the state is not finite; stored in ist[I_STATUS].

    The loops test no finiteness on every step (that cost ~8 % of a Gear step): a flight
    refuses a non-finite state before it starts, a NaN time cannot loop for more than
    `max_steps` steps, and each call ends here, whatever stop rule the state triggered or
    failed to trigger."""
    if not _finite(st[S_T], st[S_X], st[S_Y], st[S_P], st[S_X + 1], st[S_Y + 1], st[S_P + 1]):
        status = NONFINITE
    ist[I_STATUS] = status
    return status


def _compiled_loop(scheme, section, name, event=False, short=False):
    """`_md_loop` of `scheme` (recording the section if `section`), compiled as a function of
    its own, `name`, with both among its globals (numba takes a global for a compile-time
    constant and drops the branches it rules out), so that each variant runs its own loop and
    is compiled (and cached) only when a run needs it.  A copy of the loop rather than the
    loop inlined into a wrapper: numba's inlining copies the loop's IR twice, which took about
    a third of the hybrid loop's compile.  `event`: the event-driven integrator, the hybrid
    loop (scheme SCHEME_HYBRID) with the event flight (`_flight_event`).  `short`: with the
    short-contact sub-steps (`Advance`; never for Verlet and the event integrator)."""
    run = FunctionType(_md_loop.__code__, {**globals(), "scheme": scheme, "section": section,
                                           "event": event, "short": short}, name)
    run.__qualname__ = name
    run.__doc__ = _md_loop.__doc__
    return njit(cache=True)(run)


#: SCHEME_GEAR: predict, forces at the predicted state, correct, observe; every step.
#: SCHEME_VERLET: half kick and drift, forces, half kick, observe; every step.
#: SCHEME_HYBRID: exact flights between contacts (`_flight`), Gear steps inside them, each
#: contact's end found exactly on the step's polynomial (`_separate`).
_run_gear = _compiled_loop(SCHEME_GEAR, False, "_run_gear")
_run_verlet = _compiled_loop(SCHEME_VERLET, False, "_run_verlet")
_run_hybrid = _compiled_loop(SCHEME_HYBRID, False, "_run_hybrid")
_run_gear_section = _compiled_loop(SCHEME_GEAR, True, "_run_gear_section")
_run_verlet_section = _compiled_loop(SCHEME_VERLET, True, "_run_verlet_section")
_run_hybrid_section = _compiled_loop(SCHEME_HYBRID, True, "_run_hybrid_section")
#: SCHEME_EVENT: the hybrid's loop whose flights end at a fast contact onset in an
#: instantaneous collision and fly on (`_collide`); slow onsets start a soft contact.
_run_event = _compiled_loop(SCHEME_HYBRID, False, "_run_event", True)
_run_event_section = _compiled_loop(SCHEME_HYBRID, True, "_run_event_section", True)


# ============================================================================ entry points
def _scheme(prm):
    return int(prm[P_SCHEME])


class Advance:
    """Call the loops of `plain` (`_kernel_entry.Entry`: without the short-contact sub-steps)
    until one returns NEED_SHORT (a ball fast enough for the check), then, for the rest of the
    run (ist[I_SHORT]), those of `short`, which have them: a run that never goes that fast
    never compiles them (they add about half to a loop's cold compile).  `signatures` and
    `_cache` answer for `plain` (`bumpyline._driver.will_compile`)."""

    def __init__(self, plain, short):
        self.plain = plain
        self.short = short
        self.__doc__ = plain.__doc__

    def __call__(self, st, ist, prm, *args):
        if ist[I_SHORT] == 0:
            status = self.plain(st, ist, prm, *args)
            if status != NEED_SHORT:
                return status
            ist[I_SHORT] = 1
        return self.short(st, ist, prm, *args)

    @property
    def signatures(self):
        return self.plain.signatures

    @property
    def _cache(self):
        return self.plain._cache


def _entry(section):
    """The entry points (`Advance`) of the loops with or without the section recording."""
    what = " (section recording)" if section else ""
    loops = {}
    for short in (False, True):
        loops[short] = {}
        for scheme, name in ((SCHEME_GEAR, "gear"), (SCHEME_VERLET, "verlet"),
                             (SCHEME_HYBRID, "hybrid")):
            full = name + what + (", short contacts" if short else "")
            ident = f"_run_{name}{'_section' if section else ''}{'_short' if short else ''}"
            loop = (_LOOPS[ident] if ident in _LOOPS
                    else _compiled_loop(scheme, section, ident, short=short))
            loops[short][scheme] = (loop, full)
        # the event integrator never sub-steps (its fast onsets are collisions): one loop
        loops[short][SCHEME_EVENT] = (_run_event_section if section else _run_event,
                                      "event" + what)
    return Advance(Entry("the 2D kernel", loops[False], _scheme),
                   Entry("the 2D kernel", loops[True], _scheme))


_LOOPS = {f.__name__: f for f in (_run_gear, _run_verlet, _run_hybrid, _run_gear_section,
                                  _run_verlet_section, _run_hybrid_section)}


#: advance(st, ist, prm, line_x, active_row, imp, win, sec, max_steps): advance the state by
#: at most `max_steps` steps of the integrator prm[P_SCHEME] (a hybrid flight counts as one)
#: and return a status code (see the module; NONFINITE for a state that is not finite,
#: `_checked`).  `sec` (the section table) is not written: `advance_section` records the
#: section.  Only the integrator's own loop is compiled (`_kernel_entry.Entry`), and its
#: variant with the short-contact sub-steps only when the ball is fast enough (`Advance`).
advance = _entry(False)

#: `advance`, recording the section into `sec` (prm[P_RECORD] must hold RECORD_SECTION): loops
#: of their own, so that `advance` carries no cost of the section recording, compiled only
#: when a run records the section.
advance_section = _entry(True)


@njit(cache=True)
def elastic_energy(x, y, R, r_line, kn, line_x, klo):
    """Energy stored in the contact springs, sum over contacts of k_n xi^2 / 2, J."""
    reach = R + r_line
    e = 0.0
    k = klo - 1 if klo > 0 else 0
    while k < line_x.shape[0] and line_x[k] < x + reach:
        dx = x - line_x[k]
        d = math.sqrt(dx * dx + y * y)
        if d < reach:
            e += 0.5 * kn * (reach - d) ** 2
        k += 1
    return e


#: The loops' compiled callees by name, for `bumpyline._kernel_warm`, which compiles them
#: apart (in helper processes, at the same time) before a loop's first compile.
PIECES = {"imp_room": _imp_room, "event_buffers": _event_buffers, "load": _load,
          "store": _store, "deepest_overlap": _deepest_overlap, "checked": _checked,
          "short_count": _short_count, "track_klo": _track_klo,
          "flight_onset": _flight_onset, "first_contact": _first_contact, "collide": _collide,
          "substeps": _substeps, "flight": _flight, "flight_section": _flight_section,
          "flight_event": _flight_event, "flight_event_section": _flight_event_section,
          "separate": _separate, "separate_section": _separate_section,
          "short_step": _short_step, "short_step_section": _short_step_section}
