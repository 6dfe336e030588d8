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
NS = 32

# ----------------------------------------------------------------------------- int state
I_STEP = 0  # timesteps done
I_WSTEPS = 1  # steps in the current window
I_NACTIVE = 2  # line balls in contact now
I_KLO = 3  # first line ball that may touch the ball
I_NIMP = 4  # impacts recorded
I_NWIN = 5  # windows recorded
I_STATUS = 6  # last status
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
NP = 20

SCHEME_GEAR = 0
SCHEME_VERLET = 1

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
    gear = int(prm[P_SCHEME]) == SCHEME_GEAR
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
    step = ist[I_STEP]
    w_steps = ist[I_WSTEPS]
    n_active = ist[I_NACTIVE]
    klo = ist[I_KLO]
    n_imp = ist[I_NIMP]
    n_win = ist[I_NWIN]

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
        while klo > 0 and line_x[klo - 1] > x0 - reach:
            klo -= 1
        while klo < n_line - 1 and line_x[klo] <= x0 - reach:
            klo += 1
        if x0 - reach < line_x[0] or x0 + reach > line_x[n_line - 1]:
            status = LINE_END
            break
        fx = 0.0
        fy = 0.0
        tq = 0.0
        was_airborne = n_active == 0
        # one line ball before klo may still be flagged in contact from the last step
        k = klo - 1 if klo > 0 else 0
        while k < n_line and line_x[k] < x0 + reach:
            dx = x0 - line_x[k]
            d2 = dx * dx + y0 * y0
            if d2 < reach2:
                d = math.sqrt(d2)
                nx = dx / d
                ny = y0 / d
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
                diss_n += gn * vn * vn * dt
                diss_t += -ft * vs * dt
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
                if n_active == 0:
                    last_end = t_off
                    liftoff_x = x0
            k += 1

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
        w_steps += 1
        if n_active > 0:
            w_contact += dt
            contact_time += dt
        if w_time >= wtime - 0.5 * dt:
            win[n_win, W_T] = t
            win[n_win, W_DUR] = w_time
            win[n_win, W_X] = x0
            win[n_win, W_Y] = y0
            win[n_win, W_PHI] = p0
            win[n_win, W_VX] = w_vx / w_time
            win[n_win, W_VY] = w_vy / w_time
            win[n_win, W_OMEGA] = w_w / w_time
            win[n_win, W_CONTACT] = w_contact / w_time
            n_win += 1
            w_vx = 0.0
            w_vy = 0.0
            w_w = 0.0
            w_time = 0.0
            w_contact = 0.0
            w_steps = 0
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
    ist[I_STEP] = step
    ist[I_WSTEPS] = w_steps
    ist[I_NACTIVE] = n_active
    ist[I_KLO] = klo
    ist[I_NIMP] = n_imp
    ist[I_NWIN] = n_win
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
