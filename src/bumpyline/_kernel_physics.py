"""The physics both kernels are made of: one compiled function per piece, written once.

Contract: pure functions of scalars and tuples (numba `@njit(cache=True)`; those called on
every step also `inline="always"`, so that a kernel's loop compiles into one function with
no calls and no reference counts), shared by the line's kernel (`bumpyline._kernel`, 2D) and
the plane's (`bumpyline._kernel3d`, 3D).  A kernel is a loop that composes these pieces with
its own geometry (where the fixed balls are, how they are found); what the physics of a
contact and of a flight is lives here, and only here.  The module imports nothing from the
package.

The pieces, in the order a step meets them:

- Integrators, per degree of freedom (a 6-tuple of scaled derivatives q_k = dt^k/k! d^k q/dt^k):
  `gear_predict`, `gear_correct` (fifth-order Gear for second-order equations, Allen &
  Tildesley App. E; corrector coefficients GC*), `verlet_drift`, `verlet_kick`, and `taylor`
  (the step's polynomial and its derivative at a fraction u of the step).
- The contact law (paper, eqs. 4 and 5): `normal_force` (the linear spring-dashpot
  k_n xi - gamma_n v_n along n, not clipped, with the Coulomb cap mu |F_n| and the dashpot's
  power), the regularised Coulomb friction F_t = -min(gamma_s |v_s|, mu |F_n|) v_s/|v_s|
  along one tangent (`friction_along`: the line, where the slip is a signed scalar) or along
  a slip vector (`friction_slip`: the plane), and the pair force of one overlapping fixed
  ball, `pair_force_2d` / `pair_force_3d`, composed of those two with each geometry's normal
  and torque.  The two friction forms are the same law; each is the arithmetic its kernel's
  reference trajectories were made with (they differ in rounding, so neither is the other
  with a zero component).
- Contact events: `onset_time` (when a contact found overlapping began: the zero crossing of
  the overlap along v_n, not before the step's start), `end_time` (when a contact found
  ended, ended), `separation` (the exact fraction of a step at which the step's Gear
  polynomial leaves a fixed ball, in any dimension), and `onset_series` / `restart_force` /
  `restart_torque` (the derivatives of a contact's own solution at xi = 0+ with which Gear
  restarts after an exact flight).
- Records: `write_row` (one row of a table from a tuple: the impact rows, the section rows),
  `window_due` and `window_write` (the windowed averages), `dissipate` (the trapezoidal
  energy books).
- Instantaneous collisions (the event-driven integrator): `collision_impulse` (normal
  restitution and Walton's sticking or sliding tangential rule, any dimension).
- Exact flights: `flight_span` (the next segment's length and x-range), `flight_quartic`
  (the squared distance to a fixed ball less (R + r)^2 along a parabola, from its dot
  products) and `first_entering_root` (its first entering root, never missing a grazing
  one); `sweep_range` and `least_offset` (the segment's box, which skips the quartic of a
  fixed ball it keeps beyond reach), `first_reach` and `fly` (along the parabola, closing
  the windows on the way).
"""

import math

import numpy as np
from numba import njit
from numba.cpython.unsafe.tuple import tuple_setitem

# ----------------------------------------------------------------------------- shared layout
# The slots both kernels' parameter arrays (prm) begin with: the ball and the fixed balls, the
# contact law, gravity, the step and the rest rule.  Each kernel names slot 1 and slot 9 in its
# own frame (the line: P_RL, P_GY; the plane: P_RS, P_GZ) and numbers its own slots from 13.
P_R = 0  # radius R of the moving ball, m
P_RFIXED = 1  # radius r of the fixed balls (the line balls, the plane spheres), m
P_INV_M = 2  # 1/M, 1/kg
P_INV_J = 3  # 1/J, 1/(kg m^2)
P_KN = 4  # k_n, N/m
P_GN = 5  # gamma_n, kg/s
P_GS = 6  # gamma_s, kg/s
P_MU = 7  # mu
P_GX = 8  # g sin(theta), m/s^2 (x: down the slope)
P_GNORMAL = 9  # -g cos(theta), m/s^2 (along the normal to the line or the plane)
P_DT = 10  # timestep, s
P_REST_V2 = 11  # rest_speed^2, m^2/s^2
P_REST_T = 12  # rest_time, s
SHARED_SLOTS = (P_R, P_RFIXED, P_INV_M, P_INV_J, P_KN, P_GN, P_GS, P_MU, P_GX, P_GNORMAL, P_DT,
                P_REST_V2, P_REST_T)

# Gear corrector coefficients for second-order equations with velocity-dependent forces.
GC0 = 3.0 / 16.0
GC1 = 251.0 / 360.0
GC3 = 11.0 / 18.0
GC4 = 1.0 / 6.0
GC5 = 1.0 / 60.0
# Higher Gear derivatives decay geometrically in free flight; below this they are flushed to 0
# so that they never become subnormal floats (which cost ~100x per operation on x86).
TINY = 1e-200


# ============================================================================ integrators
@njit(cache=True, inline="always")
def flush(v):
    return v if abs(v) > TINY else 0.0


@njit(cache=True, inline="always")
def gear_predict(q):
    """Gear predictor for one degree of freedom: the scaled Taylor series moved on by one step.

    q = (q_0, ..., q_5), q_k = dt^k / k! d^k q / dt^k; returns the predicted 6-tuple
    (Pascal's triangle).
    """
    q0, q1, q2, q3, q4, q5 = q
    q0 += q1 + q2 + q3 + q4 + q5
    q1 += 2.0 * q2 + 3.0 * q3 + 4.0 * q4 + 5.0 * q5
    q2 += 3.0 * q3 + 6.0 * q4 + 10.0 * q5
    q3 += 4.0 * q4 + 10.0 * q5
    q4 += 5.0 * q5
    return (q0, q1, q2, q3, q4, q5)


@njit(cache=True, inline="always")
def gear_correct(q, q2_force):
    """Gear corrector for one degree of freedom of a second-order equation.

    `q2_force` = dt^2/2 times the acceleration evaluated at the predicted state q; the
    difference from the predicted q_2 corrects every derivative (coefficients GC*).  The
    highest three are flushed to zero below TINY (no subnormal floats in free flight).
    """
    q0, q1, q2, q3, q4, q5 = q
    c = q2_force - q2
    return (q0 + GC0 * c, q1 + GC1 * c, q2 + c, flush(q3 + GC3 * c),
            flush(q4 + GC4 * c), flush(q5 + GC5 * c))


@njit(cache=True, inline="always")
def verlet_drift(q):
    """Velocity Verlet's half kick with the old acceleration, then a full drift.

    Same slots as Gear: q_1 = dt v, q_2 = dt^2/2 a, so dt * (dt/2) a = q_2.  Returns q with
    q_0 moved and q_1 = dt times the half-step velocity.
    """
    q0, q1, q2, q3, q4, q5 = q
    q1 += q2
    q0 += q1
    return (q0, q1, q2, q3, q4, q5)


@njit(cache=True, inline="always")
def verlet_kick(q, q2_force):
    """Velocity Verlet's second half kick with the new acceleration (q2_force = dt^2/2 a)."""
    return (q[0], q[1] + q2_force, q2_force, q[3], q[4], q[5])


@njit(cache=True, inline="always")
def taylor(q, u):
    """Value and derivative (per unit u) of the Gear polynomial sum_k q[k] u^k, q a 6-tuple."""
    val = q[0] + u * (q[1] + u * (q[2] + u * (q[3] + u * (q[4] + u * q[5]))))
    der = q[1] + u * (2.0 * q[2] + u * (3.0 * q[3] + u * (4.0 * q[4] + u * 5.0 * q[5])))
    return val, der


# ============================================================================ the contact law
@njit(cache=True, inline="always")
def normal_force(kn, gn, mu, xi, vn):
    """The normal force of one contact (paper, eq. 4), N: (F_n, mu |F_n|, gamma_n v_n^2).

    F_n = k_n xi - gamma_n v_n acts along n (from the fixed ball's centre to the ball's) and
    is not clipped; mu |F_n| caps the friction; gamma_n v_n^2 is the dashpot's power (W).
    xi: overlap (m); v_n = v . n (m/s, negative approaching, = -d xi/dt).
    """
    fn = kn * xi - gn * vn
    return fn, mu * abs(fn), gn * vn * vn


@njit(cache=True, inline="always")
def friction_along(vs, gs, ft_max):
    """Regularised Coulomb friction along one tangent (paper, eq. 5; the line), N.

    F_t = -sign(v_s) min(gamma_s |v_s|, ft_max), v_s the signed slip velocity (m/s) and
    ft_max = mu |F_n| (`normal_force`); zero without slip.
    """
    ft = gs * abs(vs)
    if ft > ft_max:
        ft = ft_max
    if vs > 0.0:
        ft = -ft
    elif vs == 0.0:
        ft = 0.0
    return ft


@njit(cache=True, inline="always")
def friction_slip(vs2, gs, ft_max):
    """Regularised Coulomb friction along a slip vector (paper, eq. 5; the plane).

    F_t = -min(gamma_s |v_s|, ft_max) v_s / |v_s| = c v_s; returns (c (kg/s), the power
    -F_t . v_s (W)) from vs2 = |v_s|^2 (m^2/s^2).  The viscous branch needs no |v_s|.
    """
    if gs * gs * vs2 <= ft_max * ft_max:
        return -gs, gs * vs2
    vs = math.sqrt(vs2)
    return -ft_max / vs, ft_max * vs


@njit(cache=True, inline="always")
def pair_force_2d(dx, y, d2, vx, vy, w, R, reach, kn, gn, gs, mu):
    """Force and torque of one overlapping line ball on the ball (paper, eqs. 4 and 5).

    (dx, y): ball centre relative to the line ball, d2 = dx^2 + y^2 < reach^2.  Returns the
    force (fx, fy), the torque tq, the dissipation powers of the normal dashpot and the
    tangential force (W), and the contact's n = (nx, ny), v.n, v.s and overlap xi.
    Friction along s = (n_y, -n_x) opposes the slip v_s = v.s + omega R in both m dv_s/dt
    and J d(omega)/dt = R F_t.
    """
    d = math.sqrt(d2)
    inv_d = 1.0 / d
    nx = dx * inv_d
    ny = y * inv_d
    xi = reach - d
    vn = vx * nx + vy * ny  # = -d(xi)/dt
    vt = vx * ny - vy * nx  # v . s, s = (ny, -nx)
    vs = vt + w * R  # slip velocity of the surfaces at the contact point
    fn, ft_max, pn = normal_force(kn, gn, mu, xi, vn)
    ft = friction_along(vs, gs, ft_max)
    return (fn * nx + ft * ny, fn * ny - ft * nx, R * ft, pn, -ft * vs, nx, ny, vn, vt, xi)


@njit(cache=True, inline="always")
def pair_force_3d(dx, dy, dz, d2, vx, vy, vz, wx, wy, wz, R, reach, kn, gn, gs, mu):
    """Force and torque of one overlapping plane sphere on the ball (paper, eqs. 4 and 5, with
    vectors).

    (dx, dy, dz): ball centre relative to the sphere, d2 its square norm < reach^2.  The slip
    of the surfaces at the contact point is v_t + omega x (-R n); the friction acts along it
    and its torque is (-R n) x F_t.  Returns the force, the torque, the two dissipation
    powers (W), n, v.n, the tangential velocity v_t = v - (v.n) n, and the overlap xi.
    """
    d = math.sqrt(d2)
    inv_d = 1.0 / d
    nx = dx * inv_d
    ny = dy * inv_d
    nz = dz * inv_d
    xi = reach - d
    vn = vx * nx + vy * ny + vz * nz  # = -d(xi)/dt
    vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
    slx = vtx - R * (wy * nz - wz * ny)
    sly = vty - R * (wz * nx - wx * nz)
    slz = vtz - R * (wx * ny - wy * nx)
    fn, ft_max, pn = normal_force(kn, gn, mu, xi, vn)
    cf, pt = friction_slip(slx * slx + sly * sly + slz * slz, gs, ft_max)
    ftx, fty, ftz = cf * slx, cf * sly, cf * slz
    return (fn * nx + ftx, fn * ny + fty, fn * nz + ftz, -R * (ny * ftz - nz * fty),
            -R * (nz * ftx - nx * ftz), -R * (nx * fty - ny * ftx), pn, pt, nx, ny, nz, vn,
            vtx, vty, vtz, xi)


# ============================================================================ contact events
@njit(cache=True, inline="always")
def onset_time(t, dt, xi, vn):
    """When a contact found overlapping at t began: the zero crossing of xi - v_n (t' - t),
    not before the step's start."""
    t_on = t - xi / (-vn) if vn < 0.0 else t
    if t_on < t - dt:
        t_on = t - dt
    return t_on


@njit(cache=True, inline="always")
def end_time(t, dt, d2, v_dot_d, reach):
    """When a contact found ended at t ended: the zero crossing of the overlap along v.n.

    d2: the squared distance of the centres now; v_dot_d: the ball's velocity dotted with
    the vector between the centres (m^2/s)."""
    d = math.sqrt(d2)
    vn = v_dot_d / d
    t_off = t - (d - reach) / vn if vn > 0.0 else t
    if t_off < t - dt:
        t_off = t - dt
    return t_off


@njit(cache=True, inline="always")
def bracketed(u, lo, hi):
    """A safeguarded Newton step's next point: u if strictly inside (lo, hi), else the
    bracket's midpoint (bisection)."""
    return u if lo < u < hi else 0.5 * (lo + hi)


@njit(cache=True)
def _gap(polys, centre, u, r2):
    """Squared distance less r2, and its derivative in u, of the point whose coordinates are
    the Gear polynomials `polys` (6-tuples) at u from `centre` (a tuple as long)."""
    v, dv = taylor(polys[0], u)
    e = v - centre[0]
    s = e ** 2
    ds = e * dv
    for i in range(1, len(polys)):
        v, dv = taylor(polys[i], u)
        e = v - centre[i]
        s += e ** 2
        ds += e * dv
    return s - r2, 2.0 * ds


@njit(cache=True)
def separation(polys, centre, reach, shift):
    """Fraction u of the step at which the step's Gear polynomial leaves the fixed ball.

    polys: the polynomials of the ball's coordinates (6-tuples; 2D (x, y), 3D (x, y, z)),
    which describe the step at u + shift (shift 0: the step's starting polynomial; -1: the
    predicted one, which the predictor has moved on by one step); centre: the fixed ball's
    coordinates (its normal coordinate 0).  The step started in contact (overlap at u = 0)
    and ended out of it (u = 1).  Safeguarded Newton on the squared distance, started from
    the linear interpolation; returns a point at which the overlap has ended.
    """
    r2 = reach * reach
    d_lo, _ = _gap(polys, centre, 0.0 + shift, r2)
    if d_lo >= 0.0:
        return 0.0
    d_hi, _ = _gap(polys, centre, 1.0 + shift, r2)
    if d_hi <= 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    u = d_lo / (d_lo - d_hi)
    for _ in range(60):
        dv, dd = _gap(polys, centre, u + shift, r2)
        if dv < 0.0:
            lo = u
        else:
            hi = u
        if hi - lo <= 1e-15:
            break
        if dd != 0.0:
            du = dv / dd
            if abs(du) <= 1e-15:
                # converged; Newton approaches from one side, so lo or hi may not have moved
                if dv < 0.0:
                    return min(u + 4.0 * abs(du) + 1e-16, hi)
                return u
            u = bracketed(u - du, lo, hi)
        else:
            u = 0.5 * (lo + hi)
    return hi


@njit(cache=True, inline="always")
def onset_series(vn, g_n, kn, gn, inv_m):
    """The normal force's value and first three derivatives (f0, f1 / s, ...) at the onset of
    a contact, from its own solution at xi = 0+: M xi'' = -k_n xi - gamma_n xi' - M g.n.

    vn: v.n at impact (m/s); g_n = g.n (m/s^2).  f = k_n xi + gamma_n xi' (N), so f0 =
    gamma_n (-v_n), and f_k follows from the derivatives of xi.  Gear restarts with these
    (`restart_force`) instead of the flight's q_2 = g dt^2/2, q_3..5 = 0, which would leave
    an error of 6e-3 in the restitution at dt = t_c/50 (this start: ~2e-7).
    """
    xi1 = -vn
    xi2 = -g_n - gn * xi1 * inv_m
    xi3 = -(kn * xi1 + gn * xi2) * inv_m
    xi4 = -(kn * xi2 + gn * xi3) * inv_m
    return (gn * xi1, kn * xi1 + gn * xi2, kn * xi2 + gn * xi3, kn * xi3 + gn * xi4)


@njit(cache=True, inline="always")
def restart_force(g, f0, f1, f2, f3, inv_m, dt):
    """Gear's q_2 .. q_5 of a position at a contact's onset: g (m/s^2) and the force f0 and
    its derivatives f1 .. f3 (N, N/s, ...) on it, scaled by dt^k / k! / M."""
    dt3 = dt * dt * dt / 6.0
    dt4 = dt3 * dt / 4.0
    return (0.5 * dt * dt * (g + f0 * inv_m), dt3 * f1 * inv_m, dt4 * f2 * inv_m,
            dt4 * dt / 5.0 * f3 * inv_m)


@njit(cache=True, inline="always")
def restart_torque(t0, t1, t2, t3, inv_j, dt):
    """Gear's q_2 .. q_5 of a rotation angle at a contact's onset from the torque t0 and its
    derivatives t1 .. t3 (N m, N m/s, ...), scaled by dt^k / k! / J."""
    dt3 = dt * dt * dt / 6.0
    dt4 = dt3 * dt / 4.0
    return (0.5 * dt * dt * t0 * inv_j, dt3 * t1 * inv_j, dt4 * t2 * inv_j,
            dt4 * dt / 5.0 * t3 * inv_j)


# ============================================================================ collisions
@njit(cache=True)
def collision_impulse(vn, vs2, e_n, beta0, mu, inv_m, inv_j, R):
    """The impulses of an instantaneous collision with a fixed ball (the event-driven
    integrator; docs/event.md): (J_n (N s), c (kg), sticking).

    vn = v . n < 0 (m/s) is the approach speed along n (from the fixed ball's centre to the
    ball's), vs2 = |v_s|^2 (m^2/s^2) the squared slip of the surfaces at the contact point
    (2D: v_s = v . s + omega R; 3D: v_t + omega x (-R n)).  Normal: J_n = M (1 + e_n) |v_n|
    along n, so v_n' = -e_n v_n.  Tangential (Walton's model), J_t = c v_s along the slip
    with the torque of a force at the contact point (2D: R J_t; 3D: (-R n) x J_t), so that
    v_s' = v_s (1 + c / m_t), m_t = 1/(1/M + R^2/J): sticking, c = -m_t (1 + beta0) and
    v_s' = -beta0 v_s, when that impulse is at most mu J_n; sliding otherwise,
    c = -mu J_n / |v_s| (Coulomb's limit).  Every impulse acts at the contact point, so the
    angular momentum about it is conserved; with |beta0| <= 1 no energy is created.
    """
    jn = (1.0 + e_n) * (-vn) / inv_m
    m_t = 1.0 / (inv_m + R * R * inv_j)
    stick = m_t * (1.0 + beta0)
    vs = math.sqrt(vs2)
    if stick * vs <= mu * jn:
        return jn, -stick, True
    return jn, -mu * jn / vs, False


# ============================================================================ records
@njit(cache=True)
def write_row(table, row, values):
    """Write the tuple of floats `values` into table[row, :len(values)] (an impact row, a
    section row: each kernel's columns in its own order)."""
    for i in range(len(values)):
        table[row, i] = values[i]


@njit(cache=True, inline="always")
def dissipate(E, pn, pt, dt):
    """The energy dissipated over a step by the trapezoidal rule: E = (dissipated normal,
    tangential (J), the powers at the last step (W)); pn, pt: the powers now."""
    diss_n, diss_t, pn_prev, pt_prev = E
    return diss_n + 0.5 * (pn_prev + pn) * dt, diss_t + 0.5 * (pt_prev + pt) * dt, pn, pt


@njit(cache=True, inline="always")
def window_due(w_time, wtime, dt):
    """True when the window being accumulated (w_time long) has reached its length wtime."""
    return w_time >= wtime - 0.5 * dt


@njit(cache=True, inline="always")
def window_write(win, n, t, w_time, ends, sums, w_contact):
    """Write window row n: end time, duration, `ends` (positions at the end), the time averages
    sums / w_time, and the contact fraction.  `ends` and `sums` are tuples of any length
    (2D: (x, y, phi) and the integrals of (v_x, v_y, omega))."""
    win[n, 0] = t
    win[n, 1] = w_time
    for i in range(len(ends)):
        win[n, 2 + i] = ends[i]
    m = 2 + len(ends)
    for i in range(len(sums)):
        win[n, m + i] = sums[i] / w_time
    win[n, m + len(sums)] = w_contact / w_time


# ============================================================================ exact flights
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
            t = bracketed(t - dn, a, b)
        else:
            t = 0.5 * (a + b)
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
def first_entering_root(c4, c3, c2, c1, c0, tmax):
    """First t in [0, tmax] at which the quartic D(t) = c4 t^4 + ... + c0 goes down through 0.

    D is a flight's squared distance to a line ball less the squared contact distance (any
    dimension: `flight_contact_time` builds it in 2D; in 3D the coefficients take 3D dot
    products).  D is split into monotone pieces at the roots of D' (themselves isolated
    between the roots of the quadratic D''), so no root is missed, however grazing the
    trajectory; each piece with an entering sign change is solved by safeguarded Newton.
    Returns inf when D does not enter before tmax, and 0 when it is already <= 0 and
    decreasing at t = 0 (D(0) <= 0 with D'(0) = c1 >= 0 is a contact that is ending).
    """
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
def flight_quartic(gg, gv, vv, gd, dv, dd, reach):
    """Coefficients (c4, ..., c0) of D(t) = |d + v t + g t^2/2|^2 - reach^2, any dimension.

    From the dot products of the centre's offset d from the fixed ball, its velocity v and
    the acceleration g: gg = |g/2|^2, gv = (g/2).v, vv = |v|^2, gd = (g/2).d, dv = d.v,
    dd = |d|^2.  c4 = |g/2|^2, c3 = 2 (g/2).v, c2 = |v|^2 + 2 (g/2).d, c1 = 2 d.v,
    c0 = |d|^2 - reach^2 (written (|d| - reach)(|d| + reach), which keeps its digits near
    contact).
    """
    d = math.sqrt(dd)
    return gg, 2.0 * gv, vv + 2.0 * gd, 2.0 * dv, (d - reach) * (d + reach)


@njit(cache=True, inline="always")
def flight_span(x0, h0, speed, vx, vh, gx, gh, tseg, seg, h_floor):
    """Length (s) and x-range of the next flight segment, which ends at the latest after tseg.

    Shared by the 2D and the 3D kernel.  The ball flies from x0 with velocity vx and
    acceleration gx along x, from height h0 with vh and gh along the normal (2D: y; 3D: z),
    and with horizontal speed `speed` (2D: |v_x|; 3D: |(v_x, v_y)|; m/s).  The segment ends
    after a horizontal travel of `seg` (m; 2D: the smallest pitch; 3D: the plane's spacing),
    so that few fixed balls are candidates, and before the height falls to h_floor (m), the
    lowest height of a ball touching nothing (the bottom of the deepest valley or hole).
    Returns (tseg, xmin, xmax): the segment's length (s) and the range of x it covers (m).
    """
    agx = abs(gx)
    if agx > 0.0:
        tx = (math.sqrt(speed * speed + 2.0 * agx * seg) - speed) / agx
    elif speed > 0.0:
        tx = seg / speed
    else:
        tx = np.inf
    if tx < tseg:
        tseg = tx
    # a ball touching nothing cannot sink below h_floor: the flight ends before h(t) = h_floor
    if gh < 0.0 and h0 > h_floor:
        c = h0 - h_floor
        tf = (vh + math.sqrt(vh * vh + 2.0 * (-gh) * c)) / (-gh)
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
    return tseg, xmin, xmax


#: A fixed ball that a flight's box keeps farther than reach by more than this fraction of
#: the flight's scale squared is skipped without its quartic (`sweep_range`).
FAR_MARGIN = 1e-9


@njit(cache=True, inline="always")
def sweep_range(v, g, T):
    """(lo, hi): the range of v t + g t^2 / 2 over t in [0, T], along one axis (m).

    A flight's box (each axis's range about its start) bounds its distance to a fixed ball
    from below: the ball is skipped without its quartic when that bound exceeds reach by
    FAR_MARGIN of the flight's scale squared (the offsets, the sweeps and reach summed),
    where the quartic's rounding is ~1e-15 of it, so that every value of the quartic is
    positive and its first entering root inf: the result is the same, without the solve.
    """
    e = (v + 0.5 * g * T) * T
    lo, hi = min(0.0, e), max(0.0, e)
    if g != 0.0:
        tv = -v / g
        if 0.0 < tv < T:
            ev = (v + 0.5 * g * tv) * tv
            lo, hi = min(lo, ev), max(hi, ev)
    return lo, hi


@njit(cache=True, inline="always")
def least_offset(d0, lo, hi):
    """The least |d0 + s| for s in [lo, hi] (m): one axis of the gap to a fixed ball."""
    a = d0 + lo
    b = d0 + hi
    return a if a > 0.0 else (-b if b < 0.0 else 0.0)


@njit(cache=True)
def first_reach(c, vx, gx):
    """First t > 0 at which x0 + vx t + gx t^2/2 reaches x_stop, c = x0 - x_stop < 0."""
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
        return ts
    return -c / vx


@njit(cache=True)
def fly(q, rate, acc, npos, sums, win, n_win, w_time, w_contact, t, tau, wtime, dt):
    """Move along a flight's parabola for tau (s), closing every window on the way with its
    exact integrals (any dimension).

    q: the coordinates, the `npos` positions (m) first, then the rotation angles (rad); rate:
    their rates (m/s, rad/s), those of the positions advanced by the accelerations `acc`
    (m/s^2); sums: the current window's integrals of the rates (a window's mean rate is its
    integral over its duration: the exact displacement for a position).  All four are tuples
    of floats as long as q (no array is allocated for a flight).  The window table must have
    room (the caller checks).  Returns (n_win, w_time, w_contact, t, q, rate, sums) after the
    flight, n_win = -1 if a window closes on a position that is not finite.
    """
    n = len(q)
    rest = tau
    while True:
        piece = wtime - w_time
        last = piece >= rest
        if last:
            piece = rest
        for i in range(npos):
            new = q[i] + (rate[i] + 0.5 * acc[i] * piece) * piece
            sums = tuple_setitem(sums, i, sums[i] + (new - q[i]))
            q = tuple_setitem(q, i, new)
            rate = tuple_setitem(rate, i, rate[i] + acc[i] * piece)
        for i in range(npos, n):
            sums = tuple_setitem(sums, i, sums[i] + rate[i] * piece)
            q = tuple_setitem(q, i, q[i] + rate[i] * piece)
        w_time += piece
        t += piece
        rest -= piece
        if window_due(w_time, wtime, dt):
            for i in range(npos):
                if not math.isfinite(q[i]):
                    return -1, w_time, w_contact, t, q, rate, sums
            window_write(win, n_win, t, w_time, q, sums, w_contact)
            n_win += 1
            for i in range(n):
                sums = tuple_setitem(sums, i, 0.0)
            w_time = 0.0
            w_contact = 0.0
        if last:
            break
    return n_win, w_time, w_contact, t, q, rate, sums
