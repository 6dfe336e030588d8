"""The compiled stepping kernel: every numba function of bumpyline lives here.

Contract: `advance(st, ist, prm, line_x, active_row, imp, win, max_steps)` advances the state
held in the arrays `st` (floats) and `ist` (ints) in place by at most `max_steps` timesteps of
the model of Dippel, Batrouni & Wolf (PRE 1996, sec. II), recording impacts into `imp` and
windowed averages into `win`, and returns a status code.  It takes arrays and scalars only,
draws no random numbers and imports nothing from the rest of the package; the index constants
below are its whole interface.  Python code (`bumpyline._engine`) packs a Scenario into these
arrays, calls `advance` in chunks (for the progress bar and to grow full buffers), and unpacks.

Frame: x along the line (downhill), y normal to it; line balls of radius r centred at
(line_x[k], 0).  Angles and angular velocities are right-handed about z: rolling downhill
without slip means omega * R = -v_t.

Integrators, one loop (the scheme is a loop-invariant, perfectly predicted branch):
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
                |p(t) - c_k|^2 - (R + r)^2), the state jumps there, the impact is recorded
                with its exact time and velocities, and Gear restarts with the flight's
                derivatives (q_2 from gravity, q_3..q_5 = 0).  Windows are time-weighted, so a
                flight adds its exact integrals (the displacement) to them.
"""

import math

import numpy as np
from numba import njit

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
NS = 34

# ----------------------------------------------------------------------------- int state
I_STEP = 0  # timesteps done
# int slot 1 is unused
I_NACTIVE = 2  # line balls in contact now
I_KLO = 3  # first line ball that may touch the ball
I_NIMP = 4  # impacts recorded
I_NWIN = 5  # windows recorded
I_STATUS = 6  # last status
I_NFLIGHT = 7  # free flights done in closed form (hybrid)
NIS = 8

# ----------------------------------------------------------------------------- parameters
P_R = 0  # radius of the moving ball, m
P_RL = 1  # radius of the line balls, m
P_INV_M = 2  # 1/M, 1/kg
P_INV_J = 3  # 1/J, 1/(kg m^2)
P_KN = 4  # k_n, N/m
P_GN = 5  # gamma_n, kg/s
P_GS = 6  # gamma_s, kg/s
P_MU = 7  # mu
P_GX = 8  # g sin(theta), m/s^2
P_GY = 9  # -g cos(theta), m/s^2
P_DT = 10  # timestep, s
P_REST_V2 = 11  # rest_speed^2, m^2/s^2
P_REST_T = 12  # rest_time, s
P_RUNAWAY = 13  # longest flight allowed, m
P_TMAX = 14  # max_time, s
P_XSTOP = 15  # the run ends when x reaches this, m
P_WTIME = 16  # window length, s
P_SCHEME = 17  # integrator (a SCHEME_* value, stored as float)
P_PITCH_MIN = 18  # smallest distance between neighbouring line-ball centres, m
P_Y_FLOOR = 19  # lowest height of the centre touching no line ball (deepest valley), m
P_Y_LO = 20  # y_floor less 5 % of R + r: no ball in any physical contact is lower, m
P_HALF_WIDTH = 21  # sqrt((R + r)^2 - y_lo^2): |dx| of any contact of a ball above y_lo, m
NP = 24

SCHEME_GEAR = 0
SCHEME_VERLET = 1
SCHEME_HYBRID = 2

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

# ----------------------------------------------------------------------------- status codes
RUNNING = 0  # max_steps done
DONE_LINE = 1  # passed the requested number of line balls
DONE_TIME = 2  # reached max_time
AT_REST = 3  # regime A: came to rest
RUNAWAY = 4  # regime C: a flight longer than the runaway length
LINE_END = 5  # left the generated line (rolled back past its start)
GROW_IMPACTS = 6  # impact buffer full: grow it and call again
GROW_WINDOWS = 7  # window buffer full: grow it and call again

# Gear corrector coefficients for second-order equations with velocity-dependent forces.
GC0 = 3.0 / 16.0
GC1 = 251.0 / 360.0
GC3 = 11.0 / 18.0
GC4 = 1.0 / 6.0
GC5 = 1.0 / 60.0
# Higher Gear derivatives decay geometrically in free flight; below this they are flushed to 0
# so that they never become subnormal floats (which cost ~100x per operation on x86).
TINY = 1e-200


@njit(cache=True, inline="always")
def _flush(v):
    return v if abs(v) > TINY else 0.0


@njit(cache=True, inline="always")
def _poly4(c4, c3, c2, c1, c0, t):
    return (((c4 * t + c3) * t + c2) * t + c1) * t + c0


@njit(cache=True, inline="always")
def _poly3(c3, c2, c1, c0, t):
    return ((c3 * t + c2) * t + c1) * t + c0


@njit(cache=True)
def _monotone_root(f4, f3, f2, f1, f0, lo, hi, flo):
    """Root of the polynomial f (degree <= 4, coefficients f4..f0) monotone on [lo, hi].

    f(lo) = flo and f(hi) have opposite signs (or f(hi) == 0).  Safeguarded Newton (rtsafe):
    a Newton step is taken when it stays inside the shrinking bracket, bisection otherwise.
    Returns the end of the final bracket on the side of f(hi)'s sign, so that
    sign(f(result)) = sign(f(hi)): for a contact, a point at which the overlap has begun.
    """
    a, b = lo, hi
    pos_lo = flo > 0.0
    t = lo
    ft = flo
    for _ in range(80):
        df = _poly3(4.0 * f4, 3.0 * f3, 2.0 * f2, f1, t)
        if df != 0.0:
            dn = ft / df
            if abs(dn) <= 1e-15 * abs(t) + 1e-300 and a <= t - dn <= b:
                # converged (Newton approaches from one side, so the far end of the bracket
                # need not move): return a point on the side of f(hi)
                if (ft > 0.0) == pos_lo:
                    t2 = t + 4.0 * abs(dn) + 4e-16 * abs(t) + 1e-300
                    return t2 if t2 < b else b
                return t
            tn = t - dn
        else:
            tn = 0.5 * (a + b)
        if not (a < tn < b):
            tn = 0.5 * (a + b)
        t = tn
        ft = _poly4(f4, f3, f2, f1, f0, t)
        if ft == 0.0:
            return t
        if (ft > 0.0) == pos_lo:
            a = t
        else:
            b = t
        if b - a <= 2e-16 * b + 1e-300:
            break
    return b


@njit(cache=True)
def flight_contact_time(dx, y, vx, vy, gx, gy, reach, tmax):
    """Exact time in [0, tmax] at which a ball in free flight starts to overlap a line ball.

    The ball's centre relative to the line ball is (dx, y) + (vx, vy) t + (gx, gy) t^2 / 2.
    Its squared distance minus reach^2 is a quartic D(t).  The contact starts at the first
    t where D decreases to zero.  D is split into monotone pieces at the roots of D'
    (themselves isolated between the roots of the quadratic D''), so no root is missed,
    however grazing the trajectory; each piece with an entering sign change is solved by
    safeguarded Newton.  Returns inf when there is no contact before tmax, and 0 when the
    ball is already overlapping and moving in (D(0) <= 0, D'(0) < 0).
    """
    a = 0.5 * gx
    b = 0.5 * gy
    c4 = a * a + b * b
    c3 = 2.0 * (a * vx + b * vy)
    c2 = vx * vx + vy * vy + 2.0 * (a * dx + b * y)
    c1 = 2.0 * (dx * vx + y * vy)
    d = math.sqrt(dx * dx + y * y)
    c0 = (d - reach) * (d + reach)
    # roots of D'' = 12 c4 t^2 + 6 c3 t + 2 c2 in (0, tmax): D' is monotone between them
    r1 = np.inf
    r2 = np.inf
    qa, qb, qc = 12.0 * c4, 6.0 * c3, 2.0 * c2
    if qa != 0.0:
        disc = qb * qb - 4.0 * qa * qc
        if disc > 0.0:
            sq = math.sqrt(disc)
            q = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)
            r1 = q / qa
            r2 = qc / q if q != 0.0 else r1
            if r1 > r2:
                r1, r2 = r2, r1
    elif qb != 0.0:
        r1 = -qc / qb
    if not 0.0 < r1 < tmax:
        r1 = np.inf
    if not 0.0 < r2 < tmax or r2 == r1:
        r2 = np.inf
    if r1 == np.inf and r2 < np.inf:
        r1, r2 = r2, np.inf
    # critical points of D: roots of D' = 4 c4 t^3 + 3 c3 t^2 + 2 c2 t + c1, at most one in
    # each of the pieces [0, r1], [r1, r2], [r2, tmax]
    e3, e2, e1, e0 = 4.0 * c4, 3.0 * c3, 2.0 * c2, c1
    k1 = np.inf
    k2 = np.inf
    k3 = np.inf
    lo = 0.0
    flo = e0
    nk = 0
    for piece in range(3):
        if piece == 0:
            hi = r1 if r1 < tmax else tmax
        elif piece == 1:
            if r1 >= tmax:
                break
            hi = r2 if r2 < tmax else tmax
        else:
            if r2 >= tmax:
                break
            hi = tmax
        fhi = _poly3(e3, e2, e1, e0, hi)
        if (flo < 0.0 < fhi) or (flo > 0.0 > fhi):
            root = _monotone_root(0.0, e3, e2, e1, e0, lo, hi, flo)
            if nk == 0:
                k1 = root
            elif nk == 1:
                k2 = root
            else:
                k3 = root
            nk += 1
        lo = hi
        flo = fhi
    # D is monotone on each piece between its critical points: the first piece where it goes
    # down through zero holds the contact
    lo = 0.0
    dlo = c0
    for piece in range(nk + 1):
        if piece == 0:
            hi = k1 if nk > 0 else tmax
        elif piece == 1:
            hi = k2 if nk > 1 else tmax
        elif piece == 2:
            hi = k3 if nk > 2 else tmax
        else:
            hi = tmax
        dhi = _poly4(c4, c3, c2, c1, c0, hi)
        if dlo <= 0.0:
            if piece == 0 and c1 >= 0.0 and dhi >= dlo:
                pass  # overlapping from a contact that is ending: moving out, not in
            elif dhi <= dlo:
                return lo
        elif dhi <= 0.0:
            return _monotone_root(c4, c3, c2, c1, c0, lo, hi, dlo)
        lo = hi
        dlo = dhi
    return np.inf


@njit(cache=True, inline="always")
def _taylor(q0, q1, q2, q3, q4, q5, u):
    """Value and derivative (per unit u) of the Gear polynomial sum_k q_k u^k."""
    val = q0 + u * (q1 + u * (q2 + u * (q3 + u * (q4 + u * q5))))
    der = q1 + u * (2.0 * q2 + u * (3.0 * q3 + u * (4.0 * q4 + u * 5.0 * q5)))
    return val, der


@njit(cache=True)
def _separation(x0, x1, x2, x3, x4, x5, y0, y1, y2, y3, y4, y5, xc, reach):
    """Fraction u of the step at which the Gear polynomial of the step leaves the line ball at xc.

    The step started in contact (overlap at u = 0) and ended out of it (u = 1).  Safeguarded
    Newton on the squared distance along the polynomial the predictor extrapolates, started
    from the linear interpolation; returns a point at which the overlap has ended.
    """
    r2 = reach * reach
    xv, _ = _taylor(x0, x1, x2, x3, x4, x5, 0.0)
    yv, _ = _taylor(y0, y1, y2, y3, y4, y5, 0.0)
    d_lo = (xv - xc) ** 2 + yv * yv - r2
    if d_lo >= 0.0:
        return 0.0
    xv, _ = _taylor(x0, x1, x2, x3, x4, x5, 1.0)
    yv, _ = _taylor(y0, y1, y2, y3, y4, y5, 1.0)
    d_hi = (xv - xc) ** 2 + yv * yv - r2
    if d_hi <= 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    u = d_lo / (d_lo - d_hi)
    for _ in range(60):
        xv, xd = _taylor(x0, x1, x2, x3, x4, x5, u)
        yv, yd = _taylor(y0, y1, y2, y3, y4, y5, u)
        dv = (xv - xc) ** 2 + yv * yv - r2
        if dv < 0.0:
            lo = u
        else:
            hi = u
        if hi - lo <= 1e-15:
            break
        dd = 2.0 * ((xv - xc) * xd + yv * yd)
        if dd != 0.0:
            du = dv / dd
            if abs(du) <= 1e-15:
                # converged; Newton approaches from one side, so lo or hi may not have moved
                if dv < 0.0:
                    return min(u + 4.0 * abs(du) + 1e-16, hi)
                return u
            un = u - du
        else:
            un = 0.5 * (lo + hi)
        if not (lo < un < hi):
            un = 0.5 * (lo + hi)
        u = un
    return hi


@njit(cache=True, inline="always")
def _write_window(win, n, t, w_time, x0, y0, p0, w_vx, w_vy, w_w, w_contact):
    win[n, W_T] = t
    win[n, W_DUR] = w_time
    win[n, W_X] = x0
    win[n, W_Y] = y0
    win[n, W_PHI] = p0
    win[n, W_VX] = w_vx / w_time
    win[n, W_VY] = w_vy / w_time
    win[n, W_OMEGA] = w_w / w_time
    win[n, W_CONTACT] = w_contact / w_time


@njit(cache=True)
def advance(st, ist, prm, line_x, active_row, imp, win, max_steps):
    """Advance the state by at most `max_steps` steps; return a status code (see module)."""
    R = prm[P_R]
    reach = R + prm[P_RL]
    reach2 = reach * reach
    inv_m = prm[P_INV_M]
    inv_j = prm[P_INV_J]
    kn = prm[P_KN]
    gn = prm[P_GN]
    gs = prm[P_GS]
    mu = prm[P_MU]
    gx = prm[P_GX]
    gy = prm[P_GY]
    dt = prm[P_DT]
    rest_v2 = prm[P_REST_V2]
    rest_t = prm[P_REST_T]
    runaway = prm[P_RUNAWAY]
    tmax = prm[P_TMAX]
    xstop = prm[P_XSTOP]
    wtime = prm[P_WTIME]
    scheme = int(prm[P_SCHEME])
    gear = scheme != SCHEME_VERLET  # the hybrid integrates contacts with Gear
    hybrid = scheme == SCHEME_HYBRID
    pitch_min = prm[P_PITCH_MIN]
    y_floor = prm[P_Y_FLOOR]
    y_lo = prm[P_Y_LO]
    # A ball above y_lo touches only line balls with |dx| < half_width (~ half the largest
    # pitch, against R + r): a narrower contact search.  Below y_lo the search uses R + r.
    half_width = prm[P_HALF_WIDTH]
    half_dt2 = 0.5 * dt * dt
    inv_dt = 1.0 / dt
    n_line = line_x.shape[0]
    cap_imp = imp.shape[0]
    cap_win = win.shape[0]

    x0, x1, x2, x3, x4, x5 = st[0], st[1], st[2], st[3], st[4], st[5]
    y0, y1, y2, y3, y4, y5 = st[6], st[7], st[8], st[9], st[10], st[11]
    p0, p1, p2, p3, p4, p5 = st[12], st[13], st[14], st[15], st[16], st[17]
    t = st[S_T]
    w_vx = st[S_WSUM_VX]
    w_vy = st[S_WSUM_VY]
    w_w = st[S_WSUM_W]
    w_time = st[S_WTIME]
    w_contact = st[S_WCONTACT]
    diss_n = st[S_DISS_N]
    diss_t = st[S_DISS_T]
    last_end = st[S_LAST_END]
    liftoff_x = st[S_LIFTOFF_X]
    last_fast = st[S_LAST_FAST]
    contact_time = st[S_CONTACT_TIME]
    max_flight = st[S_MAX_FLIGHT]
    pn_prev = st[S_PN_PREV]
    pt_prev = st[S_PT_PREV]
    ended = np.empty(8, dtype=np.int64)  # line balls whose contact ended in this step
    ended_row = np.empty(8, dtype=np.int64)  # and their rows in the impact table
    hit_k = np.empty(8, dtype=np.int64)  # line balls a flight reaches, and when
    hit_t = np.empty(8)
    step = ist[I_STEP]
    n_active = ist[I_NACTIVE]
    klo = ist[I_KLO]
    n_imp = ist[I_NIMP]
    n_win = ist[I_NWIN]
    n_flight = ist[I_NFLIGHT]

    status = RUNNING
    for _ in range(max_steps):
        # A step records at most one impact per line ball within reach (at most 3 for any
        # phi > 0, since the gap is >= 0), and at most one window.
        if n_imp + 4 > cap_imp:
            status = GROW_IMPACTS
            break
        if n_win + 1 > cap_win:
            status = GROW_WINDOWS
            break

        if hybrid and n_active == 0:
            # ---- exact free flight (parabola, constant omega) to the next event
            vx = x1 * inv_dt
            vy = y1 * inv_dt
            w = p1 * inv_dt
            v2_start = vx * vx + vy * vy
            # the segment ends at max_time or after an x-travel of one (smallest) pitch, so
            # that few line balls are candidates; windows that close on the way are closed
            # exactly along the parabola, without cutting the flight
            tseg = tmax - t
            agx = abs(gx)
            avx = abs(vx)
            if agx > 0.0:
                tx = (math.sqrt(avx * avx + 2.0 * agx * pitch_min) - avx) / agx
            elif avx > 0.0:
                tx = pitch_min / avx
            else:
                tx = np.inf
            if tx < tseg:
                tseg = tx
            # a ball touching nothing cannot sink below the bottom of the deepest valley: the
            # flight ends before y(t) = y_floor
            if gy < 0.0 and y0 > y_floor:
                c = y0 - y_floor
                tf = (vy + math.sqrt(vy * vy + 2.0 * (-gy) * c)) / (-gy)
                if tf < tseg:
                    tseg = tf * (1.0 + 1e-9) + 1e-12
            xe = x0 + (vx + 0.5 * gx * tseg) * tseg
            xmin = min(x0, xe)
            xmax = max(x0, xe)
            if gx != 0.0:
                tv = -vx / gx
                if 0.0 < tv < tseg:
                    xv = x0 + (vx + 0.5 * gx * tv) * tv
                    xmin = min(xmin, xv)
                    xmax = max(xmax, xv)
            if xmin - reach < line_x[0] or xmax + reach > line_x[n_line - 1]:
                status = LINE_END
                break
            # the flight ends before the ball sinks below y_floor, so |dx| < half_width
            while klo > 0 and line_x[klo - 1] > xmin - half_width:
                klo -= 1
            while klo < n_line - 1 and line_x[klo] <= xmin - half_width:
                klo += 1
            thit = np.inf
            khit = -1
            n_hits = 0
            k = klo
            while k < n_line and line_x[k] < xmax + half_width:
                # a later contact than the best one so far is of no interest: shrink the horizon
                horizon = thit * (1.0 + 1e-9) + 1e-15 if thit < tseg else tseg
                th = flight_contact_time(x0 - line_x[k], y0, vx, vy, gx, gy, reach, horizon)
                if th < np.inf and n_hits < 8:
                    hit_k[n_hits] = k
                    hit_t[n_hits] = th
                    n_hits += 1
                if th < thit:
                    thit = th
                    khit = k
                k += 1
            tau = thit if khit >= 0 else tseg
            stop_line = False
            if x0 < xstop <= xmax:
                # the first time x reaches xstop: (gx/2) t^2 + vx t + (x0 - xstop) = 0
                c = x0 - xstop
                if gx != 0.0:
                    disc = vx * vx - 2.0 * gx * c
                    sq = math.sqrt(max(disc, 0.0))
                    q = -0.5 * (vx + sq) if vx >= 0.0 else -0.5 * (vx - sq)
                    ra = q / (0.5 * gx) if q != 0.0 else np.inf
                    rb = c / q if q != 0.0 else np.inf
                    ts = np.inf
                    if ra > 0.0:
                        ts = ra
                    if 0.0 < rb < ts:
                        ts = rb
                else:
                    ts = -c / vx
                if ts <= tau:
                    tau = ts
                    khit = -1
                    stop_line = True
            # windows that this flight closes must fit in the table
            if n_win + int((w_time + tau) / wtime) + 1 > cap_win:
                status = GROW_WINDOWS
                break
            # jump, closing every window on the way: exact integrals of the parabola
            rest = tau
            while True:
                piece = wtime - w_time
                last = piece >= rest
                if last:
                    piece = rest
                nx0 = x0 + (vx + 0.5 * gx * piece) * piece
                ny0 = y0 + (vy + 0.5 * gy * piece) * piece
                w_vx += nx0 - x0
                w_vy += ny0 - y0
                w_w += w * piece
                w_time += piece
                x0 = nx0
                y0 = ny0
                p0 += w * piece
                vx += gx * piece
                vy += gy * piece
                t += piece
                rest -= piece
                if w_time >= wtime - 0.5 * dt:
                    _write_window(win, n_win, t, w_time, x0, y0, p0, w_vx, w_vy, w_w,
                                  w_contact)
                    n_win += 1
                    w_vx = 0.0
                    w_vy = 0.0
                    w_w = 0.0
                    w_time = 0.0
                    w_contact = 0.0
                if last:
                    break
            n_flight += 1
            pn_prev = 0.0
            pt_prev = 0.0
            x1 = vx * dt
            y1 = vy * dt
            x2 = half_dt2 * gx
            y2 = half_dt2 * gy
            p2 = 0.0
            x3 = x4 = x5 = 0.0
            y3 = y4 = y5 = 0.0
            p3 = p4 = p5 = 0.0
            # |v|^2 is convex in t: its largest value in the flight is at an end
            if max(v2_start, vx * vx + vy * vy) > rest_v2 or w * w * R * R > rest_v2:
                last_fast = t
            if khit >= 0:
                # The impact, at its exact time and with the velocities at that instant; a
                # contact with another line ball starting at the same instant (a symmetric
                # drop into a valley) is registered with it.  Gear restarts with the
                # derivatives of the contacts' own solution at xi = 0+, not the flight's:
                # along each n, M xi'' = -k xi - gamma_n xi' - M g.n, with a capped friction
                # -mu sign(v_s) f along s, f = k xi + gamma_n xi'; contacts superpose.
                # (The flight's q_2 = g dt^2/2, q_3..5 = 0 leave an error of 6e-3 in the
                # restitution at dt = t_c/50; this start makes it ~2e-7.)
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
                    row = n_imp
                    n_imp += 1
                    imp[row, C_T] = t
                    imp[row, C_K] = kk
                    imp[row, C_GAMMA] = math.atan2(nx, ny)
                    imp[row, C_VN] = vn
                    imp[row, C_VT] = vt
                    imp[row, C_OMEGA] = w
                    imp[row, C_FLIGHT] = t - last_end
                    imp[row, C_DURATION] = np.nan
                    active_row[kk] = row
                    n_active += 1
                    xi1 = -vn
                    xi2 = -(gx * nx + gy * ny) - gn * xi1 * inv_m
                    xi3 = -(kn * xi1 + gn * xi2) * inv_m
                    xi4 = -(kn * xi2 + gn * xi3) * inv_m
                    f0 = gn * xi1
                    f1 = kn * xi1 + gn * xi2
                    f2 = kn * xi2 + gn * xi3
                    f3 = kn * xi3 + gn * xi4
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
                flight = abs(x0 - liftoff_x)
                if flight > max_flight:
                    max_flight = flight
                dt3 = dt * dt * dt / 6.0
                dt4 = dt3 * dt / 4.0
                dt5 = dt4 * dt / 5.0
                x2 = half_dt2 * (gx + fx0 * inv_m)
                y2 = half_dt2 * (gy + fy0 * inv_m)
                p2 = half_dt2 * tq0 * inv_j
                x3 = dt3 * fx1 * inv_m
                y3 = dt3 * fy1 * inv_m
                p3 = dt3 * tq1 * inv_j
                x4 = dt4 * fx2 * inv_m
                y4 = dt4 * fy2 * inv_m
                p4 = dt4 * tq2 * inv_j
                x5 = dt5 * fx3 * inv_m
                y5 = dt5 * fy3 * inv_m
                p5 = dt5 * tq3 * inv_j
            elif abs(x0 - liftoff_x) > runaway:
                max_flight = abs(x0 - liftoff_x)
                status = RUNAWAY
                break
            if stop_line or x0 >= xstop:
                status = DONE_LINE
                break
            if t >= tmax:
                status = DONE_TIME
                break
            continue

        if hybrid:  # the step's starting polynomial, to find an exact separation
            sx0, sx1, sx2, sx3, sx4, sx5 = x0, x1, x2, x3, x4, x5
            sy0, sy1, sy2, sy3, sy4, sy5 = y0, y1, y2, y3, y4, y5
            sp0, sp1, sp2, sp3, sp4, sp5 = p0, p1, p2, p3, p4, p5
            t_start = t
        # ---- predict (Gear) or drift (Verlet)
        if gear:
            x0 += x1 + x2 + x3 + x4 + x5
            x1 += 2.0 * x2 + 3.0 * x3 + 4.0 * x4 + 5.0 * x5
            x2 += 3.0 * x3 + 6.0 * x4 + 10.0 * x5
            x3 += 4.0 * x4 + 10.0 * x5
            x4 += 5.0 * x5
            y0 += y1 + y2 + y3 + y4 + y5
            y1 += 2.0 * y2 + 3.0 * y3 + 4.0 * y4 + 5.0 * y5
            y2 += 3.0 * y3 + 6.0 * y4 + 10.0 * y5
            y3 += 4.0 * y4 + 10.0 * y5
            y4 += 5.0 * y5
            p0 += p1 + p2 + p3 + p4 + p5
            p1 += 2.0 * p2 + 3.0 * p3 + 4.0 * p4 + 5.0 * p5
            p2 += 3.0 * p3 + 6.0 * p4 + 10.0 * p5
            p3 += 4.0 * p4 + 10.0 * p5
            p4 += 5.0 * p5
        else:
            # half kick with the old acceleration (q2 = dt^2/2 a, so dt * (dt/2) a = q2),
            # then a full drift with the half-step velocity
            x1 += x2
            y1 += y2
            p1 += p2
            x0 += x1
            y0 += y1
            p0 += p1
        t += dt
        step += 1
        if gear:
            vx = x1 * inv_dt
            vy = y1 * inv_dt
            w = p1 * inv_dt
        else:
            # full-step velocity estimated with the old acceleration: the velocity-dependent
            # forces then stay second-order (the bare half-step velocity makes them first-order)
            vx = (x1 + x2) * inv_dt
            vy = (y1 + y2) * inv_dt
            w = (p1 + p2) * inv_dt

        # ---- contacts with the line balls within reach (the cost does not depend on n_line)
        if x0 - reach < line_x[0] or x0 + reach > line_x[n_line - 1]:
            status = LINE_END
            break
        hw = half_width if y0 >= y_lo else reach
        while klo > 0 and line_x[klo - 1] > x0 - hw:
            klo -= 1
        while klo < n_line - 1 and line_x[klo] <= x0 - hw:
            klo += 1
        fx = 0.0
        fy = 0.0
        tq = 0.0
        pn = 0.0
        pt = 0.0
        n_ended = 0
        was_airborne = n_active == 0
        # one line ball on each side of the window may still be flagged in contact from the
        # last step, and is checked so that its contact ends
        k = klo - 1 if klo > 0 else 0
        k_end = klo
        while k_end < n_line - 1 and line_x[k_end] < x0 + hw:
            k_end += 1
        while k <= k_end:
            dx = x0 - line_x[k]
            d2 = dx * dx + y0 * y0
            if d2 < reach2:
                d = math.sqrt(d2)
                inv_d = 1.0 / d
                nx = dx * inv_d
                ny = y0 * inv_d
                xi = reach - d
                vn = vx * nx + vy * ny  # = -d(xi)/dt
                vt = vx * ny - vy * nx  # v . s, s = (ny, -nx)
                vs = vt + w * R  # slip velocity of the surfaces at the contact point
                fn = kn * xi - gn * vn  # along n, on the ball; not clipped (paper eq. 4)
                ft_max = mu * abs(fn)
                ft = gs * abs(vs)
                if ft > ft_max:
                    ft = ft_max
                if vs > 0.0:
                    ft = -ft
                elif vs == 0.0:
                    ft = 0.0
                # friction along s opposes the slip in both equations: m dv_s/dt and
                # J dw/dt = R ft move v_s = v.s + w R towards zero (paper eq. 5, one sign)
                fx += fn * nx + ft * ny
                fy += fn * ny - ft * nx
                tq += R * ft
                pn += gn * vn * vn
                pt += -ft * vs
                if active_row[k] < 0:
                    # the contact began between the last step and this one: interpolate the
                    # zero crossing of the overlap, xi(t') = xi - vn (t' - t) = 0
                    t_on = t - xi / (-vn) if vn < 0.0 else t
                    if t_on < t - dt:
                        t_on = t - dt
                    row = n_imp
                    n_imp += 1
                    imp[row, C_T] = t_on
                    imp[row, C_K] = k
                    imp[row, C_GAMMA] = math.atan2(nx, ny)
                    imp[row, C_VN] = vn
                    imp[row, C_VT] = vt
                    imp[row, C_OMEGA] = w
                    imp[row, C_FLIGHT] = t_on - last_end if was_airborne else 0.0
                    imp[row, C_DURATION] = np.nan
                    if was_airborne:
                        flight = abs(x0 - liftoff_x)
                        if flight > max_flight:
                            max_flight = flight
                    active_row[k] = row
                    n_active += 1
            elif active_row[k] >= 0:
                # the contact ended since the last step: interpolate the zero crossing
                d = math.sqrt(d2)
                vn = (vx * dx + vy * y0) / d
                t_off = t - (d - reach) / vn if vn > 0.0 else t
                if t_off < t - dt:
                    t_off = t - dt
                row = active_row[k]
                imp[row, C_DURATION] = t_off - imp[row, C_T]
                active_row[k] = -1
                n_active -= 1
                if n_ended < 8:
                    ended[n_ended] = k
                    ended_row[n_ended] = row
                    n_ended += 1
                if n_active == 0:
                    last_end = t_off
                    liftoff_x = x0
            k += 1

        if hybrid and n_active == 0:
            # The last contact ended inside this step.  Rather than correct the step with a
            # force that switched off half-way (the corrector passes on only part of such a
            # jump, an error of ~1 % in e_n at dt = t_c/50), stop the step at the exact
            # separation on the step's Gear polynomial and fly from there.
            u_sep = 0.0
            for i in range(n_ended):
                kk = ended[i]
                u = _separation(sx0, sx1, sx2, sx3, sx4, sx5, sy0, sy1, sy2, sy3, sy4, sy5,
                                line_x[kk], reach)
                # durations of the contacts that ended in this step, at their exact instants
                row = ended_row[i]
                imp[row, C_DURATION] = t_start + u * dt - imp[row, C_T]
                if u > u_sep:
                    u_sep = u
            xa, xd = _taylor(sx0, sx1, sx2, sx3, sx4, sx5, u_sep)
            ya, yd = _taylor(sy0, sy1, sy2, sy3, sy4, sy5, u_sep)
            pa, pd = _taylor(sp0, sp1, sp2, sp3, sp4, sp5, u_sep)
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
            diss_n += 0.5 * (pn_prev + psn) * h
            diss_t += 0.5 * (pt_prev + pst) * h
            pn_prev = 0.0
            pt_prev = 0.0
            w_vx += xa - sx0
            w_vy += ya - sy0
            w_w += w * h
            w_time += h
            w_contact += h
            contact_time += h
            x0, y0, p0 = xa, ya, pa
            x1, y1, p1 = vx * dt, vy * dt, w * dt
            t = t_start + h
            last_end = t
            liftoff_x = x0
            continue

        diss_n += 0.5 * (pn_prev + pn) * dt
        diss_t += 0.5 * (pt_prev + pt) * dt
        pn_prev = pn
        pt_prev = pt

        ax = fx * inv_m + gx
        ay = fy * inv_m + gy
        aw = tq * inv_j

        # ---- correct (Gear) or second half kick (Verlet)
        if gear:
            c = half_dt2 * ax - x2
            x0 += GC0 * c
            x1 += GC1 * c
            x2 += c
            x3 = _flush(x3 + GC3 * c)
            x4 = _flush(x4 + GC4 * c)
            x5 = _flush(x5 + GC5 * c)
            c = half_dt2 * ay - y2
            y0 += GC0 * c
            y1 += GC1 * c
            y2 += c
            y3 = _flush(y3 + GC3 * c)
            y4 = _flush(y4 + GC4 * c)
            y5 = _flush(y5 + GC5 * c)
            c = half_dt2 * aw - p2
            p0 += GC0 * c
            p1 += GC1 * c
            p2 += c
            p3 = _flush(p3 + GC3 * c)
            p4 = _flush(p4 + GC4 * c)
            p5 = _flush(p5 + GC5 * c)
        else:
            x2 = half_dt2 * ax
            y2 = half_dt2 * ay
            p2 = half_dt2 * aw
            x1 += x2
            y1 += y2
            p1 += p2
        vx = x1 * inv_dt
        vy = y1 * inv_dt
        w = p1 * inv_dt

        # ---- observe
        w_vx += vx * dt
        w_vy += vy * dt
        w_w += w * dt
        w_time += dt
        if n_active > 0:
            w_contact += dt
            contact_time += dt
        if w_time >= wtime - 0.5 * dt:
            _write_window(win, n_win, t, w_time, x0, y0, p0, w_vx, w_vy, w_w, w_contact)
            n_win += 1
            w_vx = 0.0
            w_vy = 0.0
            w_w = 0.0
            w_time = 0.0
            w_contact = 0.0
        if vx * vx + vy * vy > rest_v2 or w * w * R * R > rest_v2:
            last_fast = t
        if t - last_fast > rest_t:
            status = AT_REST
            break
        if n_active == 0 and abs(x0 - liftoff_x) > runaway:
            max_flight = abs(x0 - liftoff_x)
            status = RUNAWAY
            break
        if x0 >= xstop:
            status = DONE_LINE
            break
        if t >= tmax:
            status = DONE_TIME
            break

    st[0], st[1], st[2], st[3], st[4], st[5] = x0, x1, x2, x3, x4, x5
    st[6], st[7], st[8], st[9], st[10], st[11] = y0, y1, y2, y3, y4, y5
    st[12], st[13], st[14], st[15], st[16], st[17] = p0, p1, p2, p3, p4, p5
    st[S_T] = t
    st[S_WSUM_VX] = w_vx
    st[S_WSUM_VY] = w_vy
    st[S_WSUM_W] = w_w
    st[S_WTIME] = w_time
    st[S_WCONTACT] = w_contact
    st[S_DISS_N] = diss_n
    st[S_DISS_T] = diss_t
    st[S_LAST_END] = last_end
    st[S_LIFTOFF_X] = liftoff_x
    st[S_LAST_FAST] = last_fast
    st[S_CONTACT_TIME] = contact_time
    st[S_MAX_FLIGHT] = max_flight
    st[S_PN_PREV] = pn_prev
    st[S_PT_PREV] = pt_prev
    ist[I_STEP] = step
    ist[I_NACTIVE] = n_active
    ist[I_KLO] = klo
    ist[I_NIMP] = n_imp
    ist[I_NWIN] = n_win
    ist[I_NFLIGHT] = n_flight
    ist[I_STATUS] = status
    return status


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
