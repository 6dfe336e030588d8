"""The compiled 3D kernel: a sphere on an inclined plane made of fixed spheres.

Contract: `advance(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps)` advances
the state held in the arrays `st` (floats) and `ist` (ints) in place by at most `max_steps`
timesteps of the 3D model (docs/plane.md), recording impacts into `imp` (only if
prm[P_RECORD] is 1: otherwise `imp` is never touched, and one row will do) and windowed
averages into `win`, and returns a status code.  Like the 2D kernel (`bumpyline._kernel`)
it takes arrays and scalars only, draws no random numbers, and imports only the 2D kernel's
shared pieces; the index constants below are its whole interface.  `bumpyline.plane` builds the
plane's tile and packs a run into these arrays.

Frame: x down the slope, y across it, z normal to the plane; gravity g (sin theta, 0,
-cos theta).  The plane's spheres (radius r) have their centres at z = 0.  Rolling downhill
without slip means omega_y R = v_x (right-handed).

The plane is a periodic tile, a parallelogram spanned by T1 and T2 with its corner at O (a
lattice's tile is a whole number of its primitive cells; a disordered tile a rectangle).  The
tile is cut into c1 x c2 cells along T1, T2; `cell_start` (CSR) lists the spheres of each
cell, whose centres in the tile at the origin are (sx, sy).  A point p lies in the tile image
(n1, n2) = floor(B^-1 (p - O)); a sphere of cell j in image M has its centre at
(sx, sy) + M1 T1 + M2 T2.  The ball's x, y are never wrapped.

Contact search: a small neighbour list (`nb_i`, `nb_f`: tile index, image M1, M2 and impact
row of the open contact or -1; the centre) holds the spheres within a horizontal radius
hw + skin of the point where it was built; it is rebuilt from the cells when the ball has
moved more than `skin` sideways.  hw = sqrt((R + r)^2 - z_lo^2) is the horizontal reach of any
contact of a ball above z_lo, a little below the lowest height z_floor of a ball touching
nothing (the deepest hole); a ball below z_lo (never seen in a physical run) switches to the
full reach R + r.  So a step costs the same whatever the tile's size.

Integrators (the loop is shared; the scheme is a loop-invariant branch):
  SCHEME_GEAR   the paper's fifth-order Gear predictor-corrector (as the 2D kernel) on six
                degrees of freedom: x, y, z and the three components of the rotation vector
                phi = integral of omega dt.  A sphere's inertia is isotropic, so
                J d(omega)/dt = torque exactly and phi is a second-order variable like the 2D
                angle; it is not an orientation (rotations do not commute), which no force
                needs.  Using the same scheme makes a run confined to one row (y = 0,
                omega along y) the 2D kernel's run, step for step, up to round-off.  The
                Gear state lives in one lane-major array (Q[8 k + lane]: q_k of x, y, z,
                phi_x, phi_y, phi_z in lanes 0-5), so that the predictor and the corrector,
                the 2D kernel's `gear_predict` and `gear_correct` operation for operation,
                run on all six lanes at once in vector instructions (`gear_predict6`,
                `gear_correct6`).
  SCHEME_HYBRID exact ballistic flights with constant omega; the contact time against every
                plane sphere the parabola can reach (from the cells) is the first entering
                root of the quartic |p(t) - c|^2 - (R + r)^2, found by the 2D kernel's
                `first_entering_root` on the quartic's 3D coefficients; Gear
                inside contacts, restarted at onset with the contact's own derivatives, and
                the step in which the last contact ends cut at the exact separation, as in 2D.
"""

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from ._kernel_physics import (
    GC0,
    GC1,
    GC3,
    GC4,
    GC5,
    TINY,
    first_entering_root,
    flight_span,
    taylor,
    window_due,
    window_write,
)

# ----------------------------------------------------------------------------- float state
S_X = 0  # 6 scaled derivatives q_k = dt^k/k! d^k x/dt^k of x: st[S_X + k]
S_Y = 6
S_Z = 12
S_PX = 18  # rotation vector phi = integral of omega dt, components x, y, z
S_PY = 24
S_PZ = 30
S_T = 36  # time, s
S_WSUM = 37  # 6 window accumulators: integrals of v_x, v_y, v_z, omega_x, omega_y, omega_z dt
S_WTIME = 43  # time accumulated in the current window, s
S_WCONTACT = 44  # time in contact in the current window, s
S_DISS_N = 45  # energy dissipated by the normal dashpot, J
S_DISS_T = 46  # energy dissipated by the tangential force, J
S_LAST_END = 47  # time the last contact ended, s
S_LIFT_X = 48  # x, y at that moment, m
S_LIFT_Y = 49
S_LAST_FAST = 50  # last time |v| or |omega| R exceeded rest_speed, s
S_CONTACT_TIME = 51  # total time with at least one contact, s
S_MAX_FLIGHT = 52  # longest flight so far (horizontal distance), m
S_APEX = 53  # highest z of the current (or last) flight, m
S_MAX_APEX = 54  # highest z of any flight, m
S_PN_PREV = 55  # dissipation powers at the last step, W (trapezoidal rule)
S_PT_PREV = 56
S_NB_X = 57  # where the neighbour list was built, m
S_NB_Y = 58
NS = 60

# ----------------------------------------------------------------------------- int state
I_STEP = 0  # MD timesteps done
I_NACTIVE = 1  # plane spheres in contact now
I_NIMP = 2  # impacts so far (rows written only when P_RECORD is 1)
I_NWIN = 3  # windows recorded
I_STATUS = 4  # last status
I_NFLIGHT = 5  # flights done in closed form (hybrid)
I_NNB = 6  # entries in the neighbour list
I_NB_WIDE = 7  # 1: the list was built with the full reach R + r; 0: with hw; -1: build it
I_NB_BUILDS = 8  # neighbour-list builds
NIS = 10

# ----------------------------------------------------------------------------- parameters
P_R = 0  # radius R of the ball, m
P_RS = 1  # radius r of the plane spheres, m
P_INV_M = 2  # 1/M, 1/kg
P_INV_J = 3  # 1/J, 1/(kg m^2)
P_KN = 4  # k_n, N/m
P_GN = 5  # gamma_n, kg/s
P_GS = 6  # gamma_s, kg/s
P_MU = 7  # mu
P_GX = 8  # g sin(theta), m/s^2
P_GZ = 9  # -g cos(theta), m/s^2
P_DT = 10  # timestep, s
P_REST_V2 = 11  # rest_speed^2, m^2/s^2
P_REST_T = 12  # rest_time, s
P_RUNAWAY = 13  # longest flight allowed (horizontal distance), m
P_ZMAX = 14  # a ball in flight higher than this is a runaway, m
P_TMAX = 15  # max_time, s
P_XSTOP = 16  # the run ends when x reaches this, m
P_WTIME = 17  # window length, s
P_SCHEME = 18  # integrator (SCHEME_*, as a float)
P_SEG = 19  # a flight segment travels at most this far sideways (hybrid), m
P_Z_FLOOR = 20  # lowest height of the centre of a ball touching nothing (deepest hole), m
P_Z_LO = 21  # z_floor less 5 % of R + r: below it the contact search uses the full reach, m
P_HW = 22  # sqrt((R + r)^2 - z_lo^2): horizontal reach of a contact above z_lo, m
P_SKIN = 23  # neighbour-list skin, m
P_Z_GUARD = 24  # a centre below this has passed through the plane, m
P_OX = 25  # corner O of the tile, m
P_OY = 26
P_T1X = 27  # tile vectors T1, T2, m
P_T1Y = 28
P_T2X = 29
P_T2Y = 30
P_B11 = 31  # B^-1, the inverse of the matrix [T1 T2], 1/m
P_B12 = 32
P_B21 = 33
P_B22 = 34
P_C1 = 35  # cells along T1 and T2 (as floats)
P_C2 = 36
P_MARGIN = 37  # spheres lie within this many cell widths of their cell's centre, minus 1/2
P_N1 = 38  # |row 1 of B^-1| c1: cells along T1 per metre of radius
P_N2 = 39
P_RECORD = 40  # 1: write the impact table; 0: count impacts only (the table is not touched)
P_LANES = 41  # reserved (set to 8 by the packer; the vector Gear step no longer reads it)
NP = 42

SCHEME_GEAR = 0
SCHEME_HYBRID = 2

# the loop's Gear state (see `_loop`): 6 orders x 8 lanes (lanes 6, 7 are padding), then the
# window sums of the six lanes
Q_WSUM = 48
Q_SIZE = 56

# ----------------------------------------------------------------------------- impact table
C_T = 0  # time the overlap became positive, s
C_K = 1  # tile index of the plane sphere
C_CX = 2  # its centre (x, y) in the unwrapped plane, m
C_CY = 3
C_GAMMA = 4  # impact angle: between the line of centres n and the plane's normal z, rad
C_PSI = 5  # azimuth of n in the plane, atan2(n_y, n_x), rad (pi: the sphere's uphill side)
C_VN = 6  # v . n just before impact, m/s (< 0 approaching)
C_VT = 7  # |v - (v . n) n|, the tangential speed, m/s
C_WX = 8  # angular velocity, rad/s
C_WY = 9
C_WZ = 10
C_FLIGHT = 11  # time since the ball last touched nothing (0 if another contact was on), s
C_HOP = 12  # highest z of that flight less R + r (the top of a plane sphere), m (0 if none)
C_DURATION = 13  # duration of the contact, s (NaN while it lasts)
NI = 14

# ----------------------------------------------------------------------------- window table
W_T = 0  # time at the end of the window, s
W_DUR = 1  # duration, s
W_X = 2  # position at the end (x, y unwrapped), m
W_Y = 3
W_Z = 4
W_PX = 5  # rotation vector at the end, rad
W_PY = 6
W_PZ = 7
W_VX = 8  # time averages, m/s and rad/s
W_VY = 9
W_VZ = 10
W_WX = 11
W_WY = 12
W_WZ = 13
W_CONTACT = 14  # fraction of the window with at least one contact
NW = 15

# ----------------------------------------------------------------------------- status codes
RUNNING = 0  # max_steps done
DONE_DISTANCE = 1  # x reached the requested distance
DONE_TIME = 2  # reached max_time
AT_REST = 3  # came to rest
RUNAWAY = 4  # a flight longer than the runaway length, or higher than the runaway hop
GROW_IMPACTS = 6  # impact buffer full: grow it and call again
GROW_WINDOWS = 7  # window buffer full: grow it and call again
THROUGH_PLANE = 8  # the centre sank below z_guard: the ball passed through the plane
NON_FINITE = 9  # the state became NaN or infinite
NEIGHBOURS_FULL = 10  # more spheres within the search radius than the list holds


# ----------------------------------------------------------------------------- Gear in vectors
# The predictor and the corrector of the six degrees of freedom, written as vector
# instructions (numba leaves straight-line code scalar, and a loop over the lanes compiles
# into masked vector code whose masked loads wait for the scalar stores before them).  Each
# Gear order k of lanes 0-5 is loaded from Q[8 k], Q[8 k + 4] as a 4-lane and a 2-lane vector
# (256-bit instructions: no AVX-512 clock penalty), and every lane gets the 2D kernel's
# `gear_predict` / `gear_correct` arithmetic, operation for operation (IEEE, no contraction
# into FMA), so the trajectory is the same to the bit.
_F64 = ir.DoubleType()
_I32 = ir.IntType(32)
_CHUNKS = ((0, 4), (4, 2))  # (first lane, lanes) of the vectors a Gear order is cut into


def _q_ptrs(context, builder, aryty, aryval, first, width, orders):
    """Pointers to the `width`-lane vectors Q[8 k + first], k = 0 .. orders - 1."""
    data = context.make_array(aryty)(context, builder, aryval).data
    vptr = ir.VectorType(_F64, width).as_pointer()
    return [builder.bitcast(builder.gep(data, [ir.Constant(ir.IntType(64), 8 * k + first)],
                                        inbounds=True), vptr) for k in range(orders)]


def _splat(width, x):
    """A constant `width`-lane vector of x."""
    return ir.Constant(ir.VectorType(_F64, width), [x] * width)


def _broadcast(builder, width, x):
    """A `width`-lane vector of the run-time scalar x."""
    vty = ir.VectorType(_F64, width)
    one = builder.insert_element(ir.Constant(vty, ir.Undefined), x, ir.Constant(_I32, 0))
    return builder.shuffle_vector(one, one, ir.Constant(ir.VectorType(_I32, width), [0] * width))


@intrinsic
def gear_predict6(typingctx, q):
    """Gear predictor on Q[8 k + lane], lanes 0-5, in place (as `_kernel.gear_predict`)."""
    sig = types.void(q)

    def codegen(context, builder, signature, args):
        fa, fm = builder.fadd, builder.fmul
        for first, w in _CHUNKS:
            ptrs = _q_ptrs(context, builder, signature.args[0], args[0], first, w, 6)
            q0, q1, q2, q3, q4, q5 = [builder.load(p, align=8) for p in ptrs]
            c2, c3, c4, c5, c6, c10 = (_splat(w, x) for x in (2.0, 3.0, 4.0, 5.0, 6.0, 10.0))
            n0 = fa(q0, fa(fa(fa(fa(q1, q2), q3), q4), q5))
            n1 = fa(q1, fa(fa(fa(fm(c2, q2), fm(c3, q3)), fm(c4, q4)), fm(c5, q5)))
            n2 = fa(q2, fa(fa(fm(c3, q3), fm(c6, q4)), fm(c10, q5)))
            n3 = fa(q3, fa(fm(c4, q4), fm(c10, q5)))
            n4 = fa(q4, fm(c5, q5))
            for v, p in zip((n0, n1, n2, n3, n4), ptrs):
                builder.store(v, p, align=8)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def gear_correct6(typingctx, q, a0, a1, a2, a3, a4, a5, inv_dt, dt):
    """Gear corrector on Q[8 k + lane], lanes 0-5, in place (as `_kernel.gear_correct`), with
    a0 .. a5 the step's dt^2/2 times the accelerations of the six lanes (scalars, put into
    the vectors in registers); then adds (q_1 inv_dt) dt, the step's v dt and omega dt, to
    the window sums in Q[48 + lane] (the loop's arithmetic before it was vectorised)."""
    sig = types.void(q, a0, a1, a2, a3, a4, a5, inv_dt, dt)

    def codegen(context, builder, signature, args):
        fa, fm, fs = builder.fadd, builder.fmul, builder.fsub
        acc = args[1:7]
        for first, w in _CHUNKS:
            ptrs = _q_ptrs(context, builder, signature.args[0], args[0], first, w, 7)
            q0, q1, q2, q3, q4, q5, ws = [builder.load(p, align=8) for p in ptrs]
            a = ir.Constant(ir.VectorType(_F64, w), ir.Undefined)
            for lane in range(w):
                a = builder.insert_element(a, acc[first + lane], ir.Constant(_I32, lane))
            cq = fs(a, q2)
            news = [fa(q0, fm(_splat(w, GC0), cq)), fa(q1, fm(_splat(w, GC1), cq)), fa(q2, cq)]
            vty = ir.VectorType(_F64, w)
            fabs = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vty, [vty]),
                                                  f"llvm.fabs.v{w}f64")
            for qk, gk in ((q3, GC3), (q4, GC4), (q5, GC5)):
                v = fa(qk, fm(_splat(w, gk), cq))
                keep = builder.fcmp_ordered(">", builder.call(fabs, [v]), _splat(w, TINY))
                news.append(builder.select(keep, v, _splat(w, 0.0)))
            news.append(fa(ws, fm(fm(news[1], _broadcast(builder, w, args[7])),
                                  _broadcast(builder, w, args[8]))))
            for v, p in zip(news, ptrs):
                builder.store(v, p, align=8)
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def gather(x, y, radius, prm, sx, sy, cell_start, out_i, out_f):
    """Plane spheres whose centre lies within horizontal distance `radius` of (x, y).

    Fills out_i[:, 0..3] with (tile index, image M1, M2, -1) and out_f[:, 0..1] with the
    centre in the unwrapped plane; returns their number, or -1 if `out_i` is too short.
    Visits only the cells that can hold such a sphere: the cost does not depend on the tile.
    """
    px = x - prm[P_OX]
    py = y - prm[P_OY]
    f1 = prm[P_B11] * px + prm[P_B12] * py
    f2 = prm[P_B21] * px + prm[P_B22] * py
    n1 = math.floor(f1)
    n2 = math.floor(f2)
    c1 = int(prm[P_C1])
    c2 = int(prm[P_C2])
    u1 = (f1 - n1) * c1
    u2 = (f2 - n2) * c2
    e1 = radius * prm[P_N1]
    e2 = radius * prm[P_N2]
    mg = prm[P_MARGIN]
    j1lo = int(math.ceil(u1 - e1 - 0.5 - mg))
    j1hi = int(math.floor(u1 + e1 - 0.5 + mg))
    j2lo = int(math.ceil(u2 - e2 - 0.5 - mg))
    j2hi = int(math.floor(u2 + e2 - 0.5 + mg))
    t1x, t1y, t2x, t2y = prm[P_T1X], prm[P_T1Y], prm[P_T2X], prm[P_T2Y]
    r2 = radius * radius
    cap = out_i.shape[0]
    cnt = 0
    for j1 in range(j1lo, j1hi + 1):
        m1 = j1 // c1
        w1 = j1 - m1 * c1
        big1 = n1 + m1
        for j2 in range(j2lo, j2hi + 1):
            m2 = j2 // c2
            w2 = j2 - m2 * c2
            big2 = n2 + m2
            shx = big1 * t1x + big2 * t2x
            shy = big1 * t1y + big2 * t2y
            cell = w1 * c2 + w2
            for idx in range(cell_start[cell], cell_start[cell + 1]):
                cx = sx[idx] + shx
                cy = sy[idx] + shy
                dx = x - cx
                dy = y - cy
                if dx * dx + dy * dy < r2:
                    if cnt >= cap:
                        return -1
                    out_i[cnt, 0] = idx
                    out_i[cnt, 1] = big1
                    out_i[cnt, 2] = big2
                    out_i[cnt, 3] = -1
                    out_f[cnt, 0] = cx
                    out_f[cnt, 1] = cy
                    cnt += 1
    return cnt


@njit(cache=True)
def _rebuild(x, y, wide, prm, sx, sy, cell_start, nb_i, nb_f, n_nb, tmp_i, tmp_f):
    """Rebuild the neighbour list around (x, y), carrying the open contacts' impact rows over.

    Returns the new length, or -1 if the list is too short.
    """
    radius = (prm[P_R] + prm[P_RS] if wide else prm[P_HW]) + prm[P_SKIN]
    cnt = gather(x, y, radius, prm, sx, sy, cell_start, tmp_i, tmp_f)
    if cnt < 0:
        return -1
    for i in range(n_nb):
        row = nb_i[i, 3]
        if row < 0:
            continue
        found = False
        for j in range(cnt):
            if tmp_i[j, 0] == nb_i[i, 0] and tmp_i[j, 1] == nb_i[i, 1] \
                    and tmp_i[j, 2] == nb_i[i, 2]:
                tmp_i[j, 3] = row
                found = True
                break
        if not found:
            # an open contact is always within the radius; keep it anyway so that it ends
            if cnt >= tmp_i.shape[0]:
                return -1
            for c in range(4):
                tmp_i[cnt, c] = nb_i[i, c]
            tmp_f[cnt, 0] = nb_f[i, 0]
            tmp_f[cnt, 1] = nb_f[i, 1]
            cnt += 1
    for j in range(cnt):
        for c in range(4):
            nb_i[j, c] = tmp_i[j, c]
        nb_f[j, 0] = tmp_f[j, 0]
        nb_f[j, 1] = tmp_f[j, 1]
    return cnt


@njit(cache=True)
def contact_time3(dx, dy, dz, vx, vy, vz, gx, gz, reach, tmax):
    """Exact time in [0, tmax] at which a ball in free flight starts to overlap a sphere.

    The centre relative to the sphere is d + v t + a t^2, a = g/2, g = (gx, 0, gz), so
    |d(t)|^2 - reach^2 is the quartic a.a t^4 + 2 a.v t^3 + (v.v + 2 a.d) t^2 + 2 d.v t
    + (|d| - reach)(|d| + reach), whose first entering root the 2D kernel's
    `first_entering_root` isolates (never missing a grazing root).  Returns inf if there is
    no contact in [0, tmax].
    """
    ax, az = 0.5 * gx, 0.5 * gz
    dn = math.sqrt(dx * dx + dy * dy + dz * dz)
    return first_entering_root(ax * ax + az * az, 2.0 * (ax * vx + az * vz),
                               vx * vx + vy * vy + vz * vz + 2.0 * (ax * dx + az * dz),
                               2.0 * (dx * vx + dy * vy + dz * vz),
                               (dn - reach) * (dn + reach), tmax)


@njit(cache=True)
def _separation3(X, Y, Z, cx, cy, reach):
    """Fraction u of the step at which the step's Gear polynomial leaves the sphere at (cx, cy).

    As the 2D kernel's separation: the step started in contact (u = 0) and ended out of it
    (u = 1); safeguarded Newton on the squared distance; returns a point past the end.  X, Y, Z
    are the *predicted* tuples: the predictor moves the polynomial on by one step, so the
    step's own polynomial at u is the predicted one at u - 1 (no copy of the start is kept).
    """
    r2 = reach * reach
    xv, _ = taylor(X, -1.0)
    yv, _ = taylor(Y, -1.0)
    zv, _ = taylor(Z, -1.0)
    d_lo = (xv - cx) ** 2 + (yv - cy) ** 2 + zv * zv - r2
    if d_lo >= 0.0:
        return 0.0
    d_hi = (X[0] - cx) ** 2 + (Y[0] - cy) ** 2 + Z[0] * Z[0] - r2
    if d_hi <= 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    u = d_lo / (d_lo - d_hi)
    for _ in range(60):
        xv, xd = taylor(X, u - 1.0)
        yv, yd = taylor(Y, u - 1.0)
        zv, zd = taylor(Z, u - 1.0)
        dv = (xv - cx) ** 2 + (yv - cy) ** 2 + zv * zv - r2
        if dv < 0.0:
            lo = u
        else:
            hi = u
        if hi - lo <= 1e-15:
            break
        dd = 2.0 * ((xv - cx) * xd + (yv - cy) * yd + zv * zd)
        if dd != 0.0:
            du = dv / dd
            if abs(du) <= 1e-15:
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
def _loop(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps, hybrid):
    """The stepping loop; `hybrid` is a compile-time constant in `_run_gear`, `_run_hybrid`.

    Each of those inlines this loop with its own constant, so the compiler removes the other
    scheme's branches (as the 2D kernel's `_md_loop`).  Arrays are indexed in this body only;
    the pieces called on every step take scalars and tuples.  The Gear state is the local
    array Q (Q[8 k + lane] = q_k of lane x, y, z, phi_x, phi_y, phi_z = 0..5): Q[0], Q[1],
    Q[2] are the position, Q[8..13] dt times the velocities, Q[16..21] dt^2/2 times the
    accelerations.
    """
    R = prm[P_R]
    reach = R + prm[P_RS]
    reach2 = reach * reach
    inv_m = prm[P_INV_M]
    inv_j = prm[P_INV_J]
    kn = prm[P_KN]
    gn = prm[P_GN]
    gs = prm[P_GS]
    mu = prm[P_MU]
    gx = prm[P_GX]
    gz = prm[P_GZ]
    dt = prm[P_DT]
    rest_v2 = prm[P_REST_V2]
    rest_t = prm[P_REST_T]
    runaway = prm[P_RUNAWAY]
    zmax = prm[P_ZMAX]
    tmax = prm[P_TMAX]
    xstop = prm[P_XSTOP]
    wtime = prm[P_WTIME]
    seg = prm[P_SEG]
    z_floor = prm[P_Z_FLOOR]
    z_lo = prm[P_Z_LO]
    hw = prm[P_HW]
    skin2 = prm[P_SKIN] ** 2
    z_guard = prm[P_Z_GUARD]
    half_dt2 = 0.5 * dt * dt
    inv_dt = 1.0 / dt
    rec_imp = prm[P_RECORD] != 0.0
    # without recording the table is never written (a run's memory stays bounded)
    cap_imp = imp.shape[0] if rec_imp else np.iinfo(np.int64).max // 2
    cap_win = win.shape[0]
    cap_nb = nb_i.shape[0]

    # the Gear state of the six degrees of freedom x, y, z, phi_x, phi_y, phi_z: Q[8 k + lane]
    # holds q_k of lane 0..5 (lanes 6, 7 are padding), stepped by `gear_predict6` and
    # `gear_correct6` in vector instructions; Q[Q_WSUM + lane] = Q[48 + lane] holds the window
    # integrals of v_x, v_y, v_z, omega_x, omega_y, omega_z dt
    Q = np.zeros(Q_SIZE)
    Q[0], Q[8], Q[16], Q[24], Q[32], Q[40] = st[0], st[1], st[2], st[3], st[4], st[5]
    Q[1], Q[9], Q[17], Q[25], Q[33], Q[41] = st[6], st[7], st[8], st[9], st[10], st[11]
    Q[2], Q[10], Q[18], Q[26], Q[34], Q[42] = st[12], st[13], st[14], st[15], st[16], st[17]
    Q[3], Q[11], Q[19], Q[27], Q[35], Q[43] = st[18], st[19], st[20], st[21], st[22], st[23]  # phi_x
    Q[4], Q[12], Q[20], Q[28], Q[36], Q[44] = st[24], st[25], st[26], st[27], st[28], st[29]  # phi_y
    Q[5], Q[13], Q[21], Q[29], Q[37], Q[45] = st[30], st[31], st[32], st[33], st[34], st[35]  # phi_z
    t = st[S_T]
    Q[48], Q[49], Q[50] = st[S_WSUM], st[S_WSUM + 1], st[S_WSUM + 2]
    Q[51], Q[52], Q[53] = st[S_WSUM + 3], st[S_WSUM + 4], st[S_WSUM + 5]
    w_time = st[S_WTIME]
    w_contact = st[S_WCONTACT]
    diss_n = st[S_DISS_N]
    diss_t = st[S_DISS_T]
    last_end = st[S_LAST_END]
    lift_x = st[S_LIFT_X]
    lift_y = st[S_LIFT_Y]
    last_fast = st[S_LAST_FAST]
    contact_time = st[S_CONTACT_TIME]
    max_flight = st[S_MAX_FLIGHT]
    apex = st[S_APEX]
    max_apex = st[S_MAX_APEX]
    pn_prev = st[S_PN_PREV]
    pt_prev = st[S_PT_PREV]
    nbx = st[S_NB_X]
    nby = st[S_NB_Y]
    step = ist[I_STEP]
    n_active = ist[I_NACTIVE]
    n_imp = ist[I_NIMP]
    n_win = ist[I_NWIN]
    n_flight = ist[I_NFLIGHT]
    n_nb = ist[I_NNB]
    nb_wide = ist[I_NB_WIDE]
    nb_builds = ist[I_NB_BUILDS]

    # the ball touches nothing while within sqrt(free_r2) of (free_x, free_y, free_z) (see the
    # contact scan; -1: unknown, scan)
    free_r2 = -1.0
    free_x = free_y = free_z = 0.0
    tmp_i = np.empty_like(nb_i)
    tmp_f = np.empty_like(nb_f)
    fl_i = np.empty_like(nb_i)  # flight candidates
    fl_f = np.empty_like(nb_f)
    hit_i = np.empty(cap_nb, dtype=np.int64)
    hit_t = np.empty(cap_nb)
    ended = np.empty(cap_nb, dtype=np.int64)  # list entries whose contact ended in this step
    ended_row = np.empty(cap_nb, dtype=np.int64)  # and their rows in the impact table

    status = RUNNING
    for _ in range(max_steps):
        # a step records at most one impact per list entry, and at most one window
        if n_imp + cap_nb > cap_imp:
            status = GROW_IMPACTS
            break
        if n_win + 1 > cap_win:
            status = GROW_WINDOWS
            break

        if hybrid and n_active == 0:
            # ---- exact free flight (parabola, constant omega) to the next event
            vx = Q[8] * inv_dt
            vy = Q[9] * inv_dt
            vz = Q[10] * inv_dt
            wx = Q[11] * inv_dt
            wy = Q[12] * inv_dt
            wz = Q[13] * inv_dt
            v2_start = vx * vx + vy * vy + vz * vz
            # a segment ends at max_time, after a sideways travel of `seg` (few candidate
            # spheres), or just past the height z_floor, below which a ball touching nothing
            # cannot be; windows that close on the way are closed along the parabola
            tseg, xmin, xmax = flight_span(Q[0], Q[2], math.sqrt(vx * vx + vy * vy), vx, vz, gx,
                                           gz, tmax - t, seg, z_floor)
            ye = Q[1] + vy * tseg
            ymin = min(Q[1], ye)
            ymax = max(Q[1], ye)
            # every contact of the segment is within hw of its path, which stays within seg
            ncand = gather(Q[0], Q[1], hw + seg, prm, sx, sy, cell_start, fl_i, fl_f)
            if ncand < 0:
                status = NEIGHBOURS_FULL
                break
            thit = np.inf
            khit = -1
            n_hits = 0
            for i in range(ncand):
                cx = fl_f[i, 0]
                cy = fl_f[i, 1]
                if cx < xmin - hw or cx > xmax + hw or cy < ymin - hw or cy > ymax + hw:
                    continue
                horizon = thit * (1.0 + 1e-9) + 1e-15 if thit < tseg else tseg
                th = contact_time3(Q[0] - cx, Q[1] - cy, Q[2], vx, vy, vz, gx, gz, reach, horizon)
                if th < np.inf:
                    hit_i[n_hits] = i
                    hit_t[n_hits] = th
                    n_hits += 1
                if th < thit:
                    thit = th
                    khit = i
            tau = thit if khit >= 0 else tseg
            stop_line = False
            if Q[0] < xstop <= xmax:
                # the first time x reaches xstop: (gx/2) t^2 + vx t + (Q[0] - xstop) = 0
                cc = Q[0] - xstop
                if gx != 0.0:
                    disc = vx * vx - 2.0 * gx * cc
                    sq = math.sqrt(max(disc, 0.0))
                    q = -0.5 * (vx + sq) if vx >= 0.0 else -0.5 * (vx - sq)
                    ra = q / (0.5 * gx) if q != 0.0 else np.inf
                    rb = cc / q if q != 0.0 else np.inf
                    ts = np.inf
                    if ra > 0.0:
                        ts = ra
                    if 0.0 < rb < ts:
                        ts = rb
                else:
                    ts = -cc / vx
                if ts <= tau:
                    tau = ts
                    khit = -1
                    stop_line = True
            # the highest point of the segment (for the hop and the runaway criterion)
            if vz > 0.0 and gz < 0.0:
                tap = -vz / gz
                if tap > tau:
                    tap = tau
                zap = Q[2] + (vz + 0.5 * gz * tap) * tap
                if zap > apex:
                    apex = zap
            if n_win + int((w_time + tau) / wtime) + 1 > cap_win:
                status = GROW_WINDOWS
                break
            rest = tau
            while True:
                piece = wtime - w_time
                last = piece >= rest
                if last:
                    piece = rest
                nx0 = Q[0] + (vx + 0.5 * gx * piece) * piece
                ny0 = Q[1] + vy * piece
                nz0 = Q[2] + (vz + 0.5 * gz * piece) * piece
                Q[48] += nx0 - Q[0]
                Q[49] += ny0 - Q[1]
                Q[50] += nz0 - Q[2]
                Q[51] += wx * piece
                Q[52] += wy * piece
                Q[53] += wz * piece
                w_time += piece
                Q[0] = nx0
                Q[1] = ny0
                Q[2] = nz0
                Q[3] += wx * piece
                Q[4] += wy * piece
                Q[5] += wz * piece
                vx += gx * piece
                vz += gz * piece
                t += piece
                rest -= piece
                if window_due(w_time, wtime, dt):
                    if not (math.isfinite(Q[0]) and math.isfinite(Q[1]) and math.isfinite(Q[2])):
                        status = NON_FINITE
                        break
                    window_write(win, n_win, t, w_time, (Q[0], Q[1], Q[2], Q[3], Q[4], Q[5]),
                                 (Q[48], Q[49], Q[50], Q[51], Q[52], Q[53]), w_contact)
                    n_win += 1
                    Q[48] = Q[49] = Q[50] = Q[51] = Q[52] = Q[53] = 0.0
                    w_time = 0.0
                    w_contact = 0.0
                if last:
                    break
            if status != RUNNING:
                break
            n_flight += 1
            pn_prev = 0.0
            pt_prev = 0.0
            Q[8] = vx * dt
            Q[9] = vy * dt
            Q[10] = vz * dt
            Q[16] = half_dt2 * gx
            Q[17] = 0.0
            Q[18] = half_dt2 * gz
            Q[19] = Q[20] = Q[21] = 0.0
            Q[24] = Q[32] = Q[40] = 0.0
            Q[25] = Q[33] = Q[41] = 0.0
            Q[26] = Q[34] = Q[42] = 0.0
            Q[27] = Q[35] = Q[43] = 0.0
            Q[28] = Q[36] = Q[44] = 0.0
            Q[29] = Q[37] = Q[45] = 0.0
            w2r = (wx * wx + wy * wy + wz * wz) * R * R
            if max(v2_start, vx * vx + vy * vy + vz * vz) > rest_v2 or w2r > rest_v2:
                last_fast = t
            if apex > max_apex:
                max_apex = apex
            fl_x = Q[0] - lift_x
            fl_y = Q[1] - lift_y
            flight = math.sqrt(fl_x * fl_x + fl_y * fl_y)
            if khit >= 0:
                # The impact, at its exact time; contacts starting at the same instant are
                # registered with it.  Gear restarts with the derivatives of the contacts'
                # own solution at xi = 0+ (along each n, M xi'' = -k xi - gamma_n xi' - M g.n,
                # friction capped, -mu f along the slip), superposed (as in 2D).
                if flight > max_flight:
                    max_flight = flight
                same = 1e-12 * thit + 1e-15
                fx0 = fy0 = fz0 = tx0 = ty0 = tz0 = 0.0
                fx1 = fy1 = fz1 = tx1 = ty1 = tz1 = 0.0
                fx2 = fy2 = fz2 = tx2 = ty2 = tz2 = 0.0
                fx3 = fy3 = fz3 = tx3 = ty3 = tz3 = 0.0
                wide = Q[2] < z_lo
                n_nb = _rebuild(Q[0], Q[1], wide, prm, sx, sy, cell_start, nb_i, nb_f, 0,
                                tmp_i, tmp_f)
                nb_builds += 1
                free_r2 = -1.0
                if n_nb < 0:
                    status = NEIGHBOURS_FULL
                    break
                nb_wide = 1 if wide else 0
                nbx = Q[0]
                nby = Q[1]
                for h in range(n_hits):
                    if hit_t[h] > thit + same:
                        continue
                    i = hit_i[h]
                    cx = fl_f[i, 0]
                    cy = fl_f[i, 1]
                    ddx = Q[0] - cx
                    ddy = Q[1] - cy
                    d = math.sqrt(ddx * ddx + ddy * ddy + Q[2] * Q[2])
                    nx = ddx / d
                    ny = ddy / d
                    nz = Q[2] / d
                    vn = vx * nx + vy * ny + vz * nz
                    vtx = vx - vn * nx
                    vty = vy - vn * ny
                    vtz = vz - vn * nz
                    slx = vtx - R * (wy * nz - wz * ny)
                    sly = vty - R * (wz * nx - wx * nz)
                    slz = vtz - R * (wx * ny - wy * nx)
                    vs = math.sqrt(slx * slx + sly * sly + slz * slz)
                    row = n_imp
                    n_imp += 1
                    if rec_imp:
                        imp[row, C_T] = t
                        imp[row, C_K] = fl_i[i, 0]
                        imp[row, C_CX] = cx
                        imp[row, C_CY] = cy
                        imp[row, C_GAMMA] = math.atan2(math.sqrt(nx * nx + ny * ny), nz)
                        imp[row, C_PSI] = math.atan2(ny, nx)
                        imp[row, C_VN] = vn
                        imp[row, C_VT] = math.sqrt(vtx * vtx + vty * vty + vtz * vtz)
                        imp[row, C_WX] = wx
                        imp[row, C_WY] = wy
                        imp[row, C_WZ] = wz
                        imp[row, C_FLIGHT] = t - last_end
                        imp[row, C_HOP] = apex - reach
                        imp[row, C_DURATION] = np.nan
                    # mark it open in the neighbour list
                    marked = False
                    for j in range(n_nb):
                        if nb_i[j, 0] == fl_i[i, 0] and nb_i[j, 1] == fl_i[i, 1] \
                                and nb_i[j, 2] == fl_i[i, 2]:
                            nb_i[j, 3] = row
                            marked = True
                            break
                    if not marked:
                        if n_nb >= cap_nb:
                            status = NEIGHBOURS_FULL
                            break
                        for c in range(3):
                            nb_i[n_nb, c] = fl_i[i, c]
                        nb_i[n_nb, 3] = row
                        nb_f[n_nb, 0] = cx
                        nb_f[n_nb, 1] = cy
                        n_nb += 1
                    n_active += 1
                    xi1 = -vn
                    xi2 = -(gx * nx + gz * nz) - gn * xi1 * inv_m
                    xi3 = -(kn * xi1 + gn * xi2) * inv_m
                    xi4 = -(kn * xi2 + gn * xi3) * inv_m
                    f0 = gn * xi1
                    f1 = kn * xi1 + gn * xi2
                    f2 = kn * xi2 + gn * xi3
                    f3 = kn * xi3 + gn * xi4
                    cap = mu * abs(f0)
                    if gs * vs < cap:
                        # viscous at onset: only its value enters
                        ftx = -gs * slx
                        fty = -gs * sly
                        ftz = -gs * slz
                        ux = uy = uz = 0.0
                        mus = 0.0
                    else:
                        if vs > 0.0:
                            ux, uy, uz = slx / vs, sly / vs, slz / vs
                        else:
                            ux = uy = uz = 0.0
                        ftx = -cap * ux
                        fty = -cap * uy
                        ftz = -cap * uz
                        mus = mu
                    pn_prev += gn * vn * vn
                    pt_prev += -(ftx * slx + fty * sly + ftz * slz)
                    fx0 += f0 * nx + ftx
                    fy0 += f0 * ny + fty
                    fz0 += f0 * nz + ftz
                    # torque (-R n) x F_t
                    tx0 += -R * (ny * ftz - nz * fty)
                    ty0 += -R * (nz * ftx - nx * ftz)
                    tz0 += -R * (nx * fty - ny * ftx)
                    # higher derivatives: force per unit f along n - mus u, torque
                    # mus R (n x u) f
                    ex = nx - mus * ux
                    ey = ny - mus * uy
                    ez = nz - mus * uz
                    qx = mus * R * (ny * uz - nz * uy)
                    qy = mus * R * (nz * ux - nx * uz)
                    qz = mus * R * (nx * uy - ny * ux)
                    fx1 += f1 * ex
                    fy1 += f1 * ey
                    fz1 += f1 * ez
                    tx1 += f1 * qx
                    ty1 += f1 * qy
                    tz1 += f1 * qz
                    fx2 += f2 * ex
                    fy2 += f2 * ey
                    fz2 += f2 * ez
                    tx2 += f2 * qx
                    ty2 += f2 * qy
                    tz2 += f2 * qz
                    fx3 += f3 * ex
                    fy3 += f3 * ey
                    fz3 += f3 * ez
                    tx3 += f3 * qx
                    ty3 += f3 * qy
                    tz3 += f3 * qz
                if status != RUNNING:
                    break
                dt3 = dt * dt * dt / 6.0
                dt4 = dt3 * dt / 4.0
                dt5 = dt4 * dt / 5.0
                Q[16] = half_dt2 * (gx + fx0 * inv_m)
                Q[17] = half_dt2 * (fy0 * inv_m)
                Q[18] = half_dt2 * (gz + fz0 * inv_m)
                Q[19] = half_dt2 * tx0 * inv_j
                Q[20] = half_dt2 * ty0 * inv_j
                Q[21] = half_dt2 * tz0 * inv_j
                Q[24] = dt3 * fx1 * inv_m
                Q[25] = dt3 * fy1 * inv_m
                Q[26] = dt3 * fz1 * inv_m
                Q[27] = dt3 * tx1 * inv_j
                Q[28] = dt3 * ty1 * inv_j
                Q[29] = dt3 * tz1 * inv_j
                Q[32] = dt4 * fx2 * inv_m
                Q[33] = dt4 * fy2 * inv_m
                Q[34] = dt4 * fz2 * inv_m
                Q[35] = dt4 * tx2 * inv_j
                Q[36] = dt4 * ty2 * inv_j
                Q[37] = dt4 * tz2 * inv_j
                Q[40] = dt5 * fx3 * inv_m
                Q[41] = dt5 * fy3 * inv_m
                Q[42] = dt5 * fz3 * inv_m
                Q[43] = dt5 * tx3 * inv_j
                Q[44] = dt5 * ty3 * inv_j
                Q[45] = dt5 * tz3 * inv_j
            elif flight > runaway:
                max_flight = flight
                status = RUNAWAY
                break
            if apex > zmax:
                status = RUNAWAY
                break
            if stop_line or Q[0] >= xstop:
                status = DONE_DISTANCE
                break
            if t >= tmax:
                status = DONE_TIME
                break
            continue

        # ---- predict
        # all six degrees of freedom at once, in vector instructions (`gear_predict6`)
        gear_predict6(Q)
        t += dt
        step += 1
        vx = Q[8] * inv_dt
        vy = Q[9] * inv_dt
        vz = Q[10] * inv_dt
        wx = Q[11] * inv_dt
        wy = Q[12] * inv_dt
        wz = Q[13] * inv_dt

        if Q[2] < z_guard:
            status = THROUGH_PLANE
            break
        # ---- the neighbour list: rebuilt after a sideways move of more than the skin
        wide = Q[2] < z_lo
        dxb = Q[0] - nbx
        dyb = Q[1] - nby
        if dxb * dxb + dyb * dyb > skin2 or nb_wide < 0 or (wide and nb_wide == 0):
            n_nb = _rebuild(Q[0], Q[1], wide, prm, sx, sy, cell_start, nb_i, nb_f, n_nb,
                            tmp_i, tmp_f)
            nb_builds += 1
            free_r2 = -1.0
            if n_nb < 0:
                status = NEIGHBOURS_FULL
                break
            nb_wide = 1 if wide else 0
            nbx = Q[0]
            nby = Q[1]

        fx = 0.0
        fy = 0.0
        fz = 0.0
        tqx = 0.0
        tqy = 0.0
        tqz = 0.0
        pn = 0.0
        pt = 0.0
        n_ended = 0
        was_airborne = n_active == 0
        # A ball touching nothing that has moved less than 9/10 of the gap it had at the last
        # scan to the nearest sphere of the list cannot touch any (what is left of the gap
        # is at least 1e-10 (R + r), far above the round-off of the distances): the scan is
        # skipped and finds nothing, as it would have.  A rebuilt list invalidates the gap.
        n_scan = n_nb
        if was_airborne:
            dmx = Q[0] - free_x
            dmy = Q[1] - free_y
            dmz = Q[2] - free_z
            if dmx * dmx + dmy * dmy + dmz * dmz < free_r2:
                n_scan = 0
        x0 = Q[0]
        y0 = Q[1]
        z2 = Q[2] * Q[2]
        d2min = np.inf
        for i in range(n_scan):
            ddx = x0 - nb_f[i, 0]
            ddy = y0 - nb_f[i, 1]
            d2 = ddx * ddx + ddy * ddy + z2
            d2min = min(d2min, d2)
            if d2 < reach2:
                d = math.sqrt(d2)
                inv_d = 1.0 / d
                nx = ddx * inv_d
                ny = ddy * inv_d
                nz = Q[2] * inv_d
                xi = reach - d
                vn = vx * nx + vy * ny + vz * nz  # = -d(xi)/dt
                vtx = vx - vn * nx
                vty = vy - vn * ny
                vtz = vz - vn * nz
                # slip of the surfaces at the contact point: v_t + omega x (-R n)
                slx = vtx - R * (wy * nz - wz * ny)
                sly = vty - R * (wz * nx - wx * nz)
                slz = vtz - R * (wx * ny - wy * nx)
                vs2 = slx * slx + sly * sly + slz * slz
                fn = kn * xi - gn * vn  # along n; not clipped (paper eq. 4)
                ft_max = mu * abs(fn)
                # F_t = -min(gamma_s |v_s|, mu |F_n|) v_s / |v_s| (paper eq. 5, along the slip);
                # the viscous branch needs no |v_s|
                if gs * gs * vs2 <= ft_max * ft_max:
                    cf = -gs
                    pt += gs * vs2
                else:
                    vs = math.sqrt(vs2)
                    cf = -ft_max / vs
                    pt += ft_max * vs
                ftx = cf * slx
                fty = cf * sly
                ftz = cf * slz
                fx += fn * nx + ftx
                fy += fn * ny + fty
                fz += fn * nz + ftz
                tqx += -R * (ny * ftz - nz * fty)
                tqy += -R * (nz * ftx - nx * ftz)
                tqz += -R * (nx * fty - ny * ftx)
                pn += gn * vn * vn
                if nb_i[i, 3] < 0:
                    # the contact began since the last step: interpolate the zero crossing
                    t_on = t - xi / (-vn) if vn < 0.0 else t
                    if t_on < t - dt:
                        t_on = t - dt
                    row = n_imp
                    n_imp += 1
                    if rec_imp:
                        imp[row, C_T] = t_on
                        imp[row, C_K] = nb_i[i, 0]
                        imp[row, C_CX] = nb_f[i, 0]
                        imp[row, C_CY] = nb_f[i, 1]
                        imp[row, C_GAMMA] = math.atan2(math.sqrt(nx * nx + ny * ny), nz)
                        imp[row, C_PSI] = math.atan2(ny, nx)
                        imp[row, C_VN] = vn
                        imp[row, C_VT] = math.sqrt(vtx * vtx + vty * vty + vtz * vtz)
                        imp[row, C_WX] = wx
                        imp[row, C_WY] = wy
                        imp[row, C_WZ] = wz
                        imp[row, C_FLIGHT] = t_on - last_end if was_airborne else 0.0
                        imp[row, C_HOP] = apex - reach if was_airborne else 0.0
                        imp[row, C_DURATION] = np.nan
                    if was_airborne:
                        fl_x = Q[0] - lift_x
                        fl_y = Q[1] - lift_y
                        flight = math.sqrt(fl_x * fl_x + fl_y * fl_y)
                        if flight > max_flight:
                            max_flight = flight
                        if apex > max_apex:
                            max_apex = apex
                    nb_i[i, 3] = row
                    n_active += 1
            elif nb_i[i, 3] >= 0:
                # the contact ended since the last step: interpolate the zero crossing
                d = math.sqrt(d2)
                vn = (vx * ddx + vy * ddy + vz * Q[2]) / d
                t_off = t - (d - reach) / vn if vn > 0.0 else t
                if t_off < t - dt:
                    t_off = t - dt
                row = nb_i[i, 3]
                if rec_imp:
                    imp[row, C_DURATION] = t_off - imp[row, C_T]
                nb_i[i, 3] = -1
                n_active -= 1
                ended[n_ended] = i
                ended_row[n_ended] = row
                n_ended += 1
                if n_active == 0:
                    last_end = t_off
                    lift_x = Q[0]
                    lift_y = Q[1]
                    apex = Q[2]
        if n_scan == n_nb and n_active == 0:
            # the scan found nothing: the gap to the nearest sphere of the list
            gap = math.sqrt(d2min) - reach
            if gap > 1e-9 * reach:
                free_r2 = 0.81 * gap * gap
                free_x = Q[0]
                free_y = Q[1]
                free_z = Q[2]
            else:
                free_r2 = -1.0

        if hybrid and n_active == 0:
            # the last contact ended inside this step: stop the step at the exact separation
            # on its Gear polynomial and fly from there (as in 2D)
            u_sep = 0.0
            last_i = -1
            for e in range(n_ended):
                i = ended[e]
                u = _separation3((Q[0], Q[8], Q[16], Q[24], Q[32], Q[40]), (Q[1], Q[9], Q[17], Q[25], Q[33], Q[41]),
                                 (Q[2], Q[10], Q[18], Q[26], Q[34], Q[42]), nb_f[i, 0], nb_f[i, 1], reach)
                # durations of the contacts that ended in this step, at their exact instants
                row_e = ended_row[e]
                if rec_imp:
                    imp[row_e, C_DURATION] = t - dt + u * dt - imp[row_e, C_T]
                if u >= u_sep:
                    u_sep = u
                    last_i = i
            # a grazing touch (the contacts that ended never overlapped in the step: a
            # flight can find one at its own start) has no separation to cut at: the
            # step, free of contact forces, stands, or the flight would find the same
            # touch again forever (as in 2D, `_kernel._separate`)
            if u_sep > 0.0:
                # the step's start and the separation, on the predicted polynomials (at u - 1)
                um = u_sep - 1.0
                xs, _ = taylor((Q[0], Q[8], Q[16], Q[24], Q[32], Q[40]), -1.0)
                ys, _ = taylor((Q[1], Q[9], Q[17], Q[25], Q[33], Q[41]), -1.0)
                zs, _ = taylor((Q[2], Q[10], Q[18], Q[26], Q[34], Q[42]), -1.0)
                xa, xd = taylor((Q[0], Q[8], Q[16], Q[24], Q[32], Q[40]), um)
                ya, yd = taylor((Q[1], Q[9], Q[17], Q[25], Q[33], Q[41]), um)
                za, zd = taylor((Q[2], Q[10], Q[18], Q[26], Q[34], Q[42]), um)
                pa, pad = taylor((Q[3], Q[11], Q[19], Q[27], Q[35], Q[43]), um)
                pb, pbd = taylor((Q[4], Q[12], Q[20], Q[28], Q[36], Q[44]), um)
                pc, pcd = taylor((Q[5], Q[13], Q[21], Q[29], Q[37], Q[45]), um)
                vx = xd * inv_dt
                vy = yd * inv_dt
                vz = zd * inv_dt
                wx = pad * inv_dt
                wy = pbd * inv_dt
                wz = pcd * inv_dt
                psn = 0.0
                pst = 0.0
                if last_i >= 0:
                    ddx = xa - nb_f[last_i, 0]
                    ddy = ya - nb_f[last_i, 1]
                    d = math.sqrt(ddx * ddx + ddy * ddy + za * za)
                    nx = ddx / d
                    ny = ddy / d
                    nz = za / d
                    vn = vx * nx + vy * ny + vz * nz
                    slx = vx - vn * nx - R * (wy * nz - wz * ny)
                    sly = vy - vn * ny - R * (wz * nx - wx * nz)
                    slz = vz - vn * nz - R * (wx * ny - wy * nx)
                    vs = math.sqrt(slx * slx + sly * sly + slz * slz)
                    psn = gn * vn * vn
                    pst = min(gs * vs, mu * gn * abs(vn)) * vs
                h = u_sep * dt
                diss_n += 0.5 * (pn_prev + psn) * h
                diss_t += 0.5 * (pt_prev + pst) * h
                pn_prev = 0.0
                pt_prev = 0.0
                Q[48] += xa - xs
                Q[49] += ya - ys
                Q[50] += za - zs
                Q[51] += wx * h
                Q[52] += wy * h
                Q[53] += wz * h
                w_time += h
                w_contact += h
                contact_time += h
                Q[0], Q[1], Q[2] = xa, ya, za
                Q[3], Q[4], Q[5] = pa, pb, pc
                Q[8], Q[9], Q[10] = vx * dt, vy * dt, vz * dt
                Q[11], Q[12], Q[13] = wx * dt, wy * dt, wz * dt
                t = t - dt + h
                last_end = t
                lift_x = Q[0]
                lift_y = Q[1]
                apex = Q[2]
                continue

        diss_n += 0.5 * (pn_prev + pn) * dt
        diss_t += 0.5 * (pt_prev + pt) * dt
        pn_prev = pn
        pt_prev = pt

        # ---- correct
        # dt^2/2 times the accelerations, then the corrector on all six at once, which also
        # adds the step's v dt and omega dt to the window sums (`gear_correct6`)
        gear_correct6(Q, half_dt2 * (fx * inv_m + gx), half_dt2 * (fy * inv_m),
                      half_dt2 * (fz * inv_m + gz), half_dt2 * (tqx * inv_j),
                      half_dt2 * (tqy * inv_j), half_dt2 * (tqz * inv_j), inv_dt, dt)
        vx = Q[8] * inv_dt
        vy = Q[9] * inv_dt
        vz = Q[10] * inv_dt
        wx = Q[11] * inv_dt
        wy = Q[12] * inv_dt
        wz = Q[13] * inv_dt

        # ---- observe
        # (the window sums were advanced by `gear_correct6`)
        w_time += dt
        if n_active > 0:
            w_contact += dt
            contact_time += dt
        elif Q[2] > apex:
            apex = Q[2]
        if window_due(w_time, wtime, dt):
            if not (math.isfinite(Q[0]) and math.isfinite(Q[1]) and math.isfinite(Q[2])
                    and math.isfinite(vx) and math.isfinite(vy) and math.isfinite(vz)):
                status = NON_FINITE
                break
            window_write(win, n_win, t, w_time, (Q[0], Q[1], Q[2], Q[3], Q[4], Q[5]),
                         (Q[48], Q[49], Q[50], Q[51], Q[52], Q[53]), w_contact)
            n_win += 1
            Q[48] = Q[49] = Q[50] = Q[51] = Q[52] = Q[53] = 0.0
            w_time = 0.0
            w_contact = 0.0
        if vx * vx + vy * vy + vz * vz > rest_v2 or (wx * wx + wy * wy + wz * wz) * R * R \
                > rest_v2:
            last_fast = t
        if t - last_fast > rest_t:
            status = AT_REST
            break
        if n_active == 0:
            fl_x = Q[0] - lift_x
            fl_y = Q[1] - lift_y
            if fl_x * fl_x + fl_y * fl_y > runaway * runaway:
                max_flight = math.sqrt(fl_x * fl_x + fl_y * fl_y)
                status = RUNAWAY
                break
            if Q[2] > zmax:
                if apex > max_apex:
                    max_apex = apex
                status = RUNAWAY
                break
        if Q[0] >= xstop:
            status = DONE_DISTANCE
            break
        if t >= tmax:
            status = DONE_TIME
            break

    st[0], st[1], st[2], st[3], st[4], st[5] = Q[0], Q[8], Q[16], Q[24], Q[32], Q[40]
    st[6], st[7], st[8], st[9], st[10], st[11] = Q[1], Q[9], Q[17], Q[25], Q[33], Q[41]
    st[12], st[13], st[14], st[15], st[16], st[17] = Q[2], Q[10], Q[18], Q[26], Q[34], Q[42]
    st[18], st[19], st[20], st[21], st[22], st[23] = Q[3], Q[11], Q[19], Q[27], Q[35], Q[43]
    st[24], st[25], st[26], st[27], st[28], st[29] = Q[4], Q[12], Q[20], Q[28], Q[36], Q[44]
    st[30], st[31], st[32], st[33], st[34], st[35] = Q[5], Q[13], Q[21], Q[29], Q[37], Q[45]
    st[S_T] = t
    st[S_WSUM], st[S_WSUM + 1], st[S_WSUM + 2] = Q[48], Q[49], Q[50]
    st[S_WSUM + 3], st[S_WSUM + 4], st[S_WSUM + 5] = Q[51], Q[52], Q[53]
    st[S_WTIME] = w_time
    st[S_WCONTACT] = w_contact
    st[S_DISS_N] = diss_n
    st[S_DISS_T] = diss_t
    st[S_LAST_END] = last_end
    st[S_LIFT_X] = lift_x
    st[S_LIFT_Y] = lift_y
    st[S_LAST_FAST] = last_fast
    st[S_CONTACT_TIME] = contact_time
    st[S_MAX_FLIGHT] = max_flight
    st[S_APEX] = apex
    st[S_MAX_APEX] = max_apex
    st[S_PN_PREV] = pn_prev
    st[S_PT_PREV] = pt_prev
    st[S_NB_X] = nbx
    st[S_NB_Y] = nby
    ist[I_STEP] = step
    ist[I_NACTIVE] = n_active
    ist[I_NIMP] = n_imp
    ist[I_NWIN] = n_win
    ist[I_NFLIGHT] = n_flight
    ist[I_NNB] = n_nb
    ist[I_NB_WIDE] = nb_wide
    ist[I_NB_BUILDS] = nb_builds
    ist[I_STATUS] = status
    return status


@njit(cache=True)
def _run_gear(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    return _loop(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps, False)


@njit(cache=True)
def _run_hybrid(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    return _loop(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps, True)


@njit(cache=True)
def advance(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """Advance the state by at most `max_steps` steps; return a status code (see module).

    For the hybrid integrator a free flight counts as one step.
    """
    if int(prm[P_SCHEME]) == SCHEME_HYBRID:
        return _run_hybrid(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps)
    return _run_gear(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps)


@njit(cache=True)
def rsa_accept(cand, pts, n, n_target, grid, lx, ly, dmin):
    """Random sequential addition in a periodic lx x ly rectangle: accept candidates in order.

    The candidates (uniform points, drawn by the caller) are taken one after the other; each
    is kept if it is at least `dmin` from every point kept so far (minimum image), until
    `n_target` points are kept.  `grid` (cells of side < dmin/sqrt(2), so at most one point
    each; -1 where empty) holds the kept points' indices.  Draws no random numbers.  Returns
    the new number of points and the number of candidates used.
    """
    gxn = grid.shape[0]
    gyn = grid.shape[1]
    cwx = lx / gxn
    cwy = ly / gyn
    hx = 0.5 * lx
    hy = 0.5 * ly
    d2 = dmin * dmin
    # the 5 x 5 block of cells around the candidate's, the nearest first (most rejections)
    offs = np.empty((25, 2), dtype=np.int64)
    k = 0
    for ring in range(3):
        for ox in range(-2, 3):
            for oy in range(-2, 3):
                if max(abs(ox), abs(oy)) == ring:
                    offs[k, 0] = ox
                    offs[k, 1] = oy
                    k += 1
    used = 0
    for q in range(cand.shape[0]):
        if n >= n_target:
            break
        used += 1
        px = cand[q, 0]
        py = cand[q, 1]
        ix = min(int(px / cwx), gxn - 1)
        iy = min(int(py / cwy), gyn - 1)
        ok = True
        for k in range(25):
            ga = ix + offs[k, 0]
            if ga < 0:
                ga += gxn
            elif ga >= gxn:
                ga -= gxn
            gb = iy + offs[k, 1]
            if gb < 0:
                gb += gyn
            elif gb >= gyn:
                gb -= gyn
            j = grid[ga, gb]
            if j >= 0:
                dx = px - pts[j, 0]
                if dx > hx:
                    dx -= lx
                elif dx < -hx:
                    dx += lx
                dy = py - pts[j, 1]
                if dy > hy:
                    dy -= ly
                elif dy < -hy:
                    dy += ly
                if dx * dx + dy * dy < d2:
                    ok = False
                    break
        if ok:
            grid[ix, iy] = n
            pts[n, 0] = px
            pts[n, 1] = py
            n += 1
    return n, used
