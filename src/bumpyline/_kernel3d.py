"""The compiled 3D kernel: a sphere on an inclined plane made of fixed spheres.

Contract: `advance(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps)` advances
the state held in the arrays `st` (floats) and `ist` (ints) in place by at most `max_steps`
timesteps of the 3D model (docs/plane.md), recording impacts into `imp` (only if
prm[P_RECORD] is 1: otherwise `imp` is never touched, and one row will do) and windowed
averages into `win`, and returns a status code.  Like the 2D kernel (`bumpyline._kernel`)
it takes arrays and scalars only, draws no random numbers, and imports only the kernel
modules; the index constants below are its whole interface.  The physics (the contact law
with vectors `pair_force_3d`, the contact events, the separation, the Gear restart at an
impact, the records, a flight's windows and its quartic's root) is
`bumpyline._kernel_physics`, the same pieces as the line's; what is the plane's own is
here: the tile and its cells (`gather`), the neighbour list (`_rebuild`), the Gear step in
vector instructions, and the loop `_loop`, composed of `_load3` / `_store3`, `_flight3`
(with `_first_contact3`, `_flight_onset3`), `_separate3`, `_close_window3` and `_stop3`.  `bumpyline.plane` builds the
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
full reach R + r.  So a step costs the same whatever the tile's size.  A ball touching nothing
that has moved less than 9/10 of the gap it had at the last scan to the nearest sphere of the
list cannot touch any (what is left of the gap is at least 1e-10 (R + r), far above the
round-off of the distances): the scan is skipped and finds nothing, as it would have.  A
rebuilt list (or a flight) invalidates the gap.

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
                the physics' `gear_predict` and `gear_correct` operation for operation,
                run on all six lanes at once in vector instructions (`gear_predict6`,
                `gear_correct6`).
  SCHEME_HYBRID exact ballistic flights with constant omega; the contact time against every
                plane sphere the parabola can reach (from the cells) is the first entering
                root of the quartic |p(t) - c|^2 - (R + r)^2, found by the shared
                `first_entering_root` on the quartic's 3D coefficients; Gear
                inside contacts, restarted at onset with the contact's own derivatives, and
                the step in which the last contact ends cut at the exact separation, as in 2D.
  SCHEME_EVENT  event-driven: the hybrid's loop, where a flight that ends on one sphere's
                contact onset approached faster than P_EVENT_V becomes an instantaneous
                collision (`_collide3`, the shared `collision_impulse`) and the ball flies on;
                slower onsets stay the hybrid's soft contacts (docs/event.md).
"""

import math
from types import FunctionType

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from ._kernel_entry import Entry

# the shared pieces, by concern
# isort: off
from ._kernel_physics import GC0, GC1, GC3, GC4, GC5, TINY, taylor  # Gear (the vector step)
from ._kernel_physics import pair_force_3d, onset_time, end_time, separation, dissipate
from ._kernel_physics import onset_series, restart_force, restart_torque  # Gear at an impact
from ._kernel_physics import write_row, window_due, window_write  # the records
from ._kernel_physics import flight_span, flight_quartic, first_entering_root, first_reach, fly
from ._kernel_physics import FAR_MARGIN, least_offset, sweep_range  # flights: skipped spheres
from ._kernel_physics import SHARED_SLOTS
from ._kernel_physics import collision_impulse  # the event-driven integrator
# isort: on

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
# slots 0-12: the layout both kernels share (`_kernel_physics.SHARED_SLOTS`), named in the
# plane's frame: the radii R and r (of the plane spheres), 1/M, 1/J, k_n, gamma_n, gamma_s, mu,
# gravity along x and z (m/s^2), dt, rest_speed^2, rest_time
(P_R, P_RS, P_INV_M, P_INV_J, P_KN, P_GN, P_GS, P_MU, P_GX, P_GZ, P_DT, P_REST_V2,
 P_REST_T) = SHARED_SLOTS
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
P_EVENT_V = 42  # event: an approach faster than this is an instantaneous collision, m/s
P_BETA0 = 43  # event: tangential restitution of a sticking collision
P_EN = 44  # event: normal restitution e_n
NP = 45

SCHEME_GEAR = 0
SCHEME_HYBRID = 2
SCHEME_EVENT = 3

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
#: Internal to the hybrid's step (never returned by `advance`): a grazing touch, no separation
#: to cut the step at (`_separate3`).
NO_CUT = -1


# ----------------------------------------------------------------------------- Gear in vectors
# The predictor and the corrector of the six degrees of freedom, written as vector
# instructions (numba leaves straight-line code scalar, and a loop over the lanes compiles
# into masked vector code whose masked loads wait for the scalar stores before them).  Each
# Gear order k of lanes 0-5 is loaded from Q[8 k], Q[8 k + 4] as a 4-lane and a 2-lane vector
# (256-bit instructions: no AVX-512 clock penalty), and every lane gets the shared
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
    """Gear predictor on Q[8 k + lane], lanes 0-5, in place (as `_kernel_physics.gear_predict`)."""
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
    """Gear corrector on Q[8 k + lane], lanes 0-5, in place (as `_kernel_physics.gear_correct`), with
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
    |d(t)|^2 - reach^2 is the quartic `flight_quartic` builds from the 3D dot products, whose
    first entering root `first_entering_root` isolates (never missing a grazing root).
    Returns inf if there is no contact in [0, tmax].
    """
    ax, az = 0.5 * gx, 0.5 * gz
    c4, c3, c2, c1, c0 = flight_quartic(ax * ax + az * az, ax * vx + az * vz,
                                        vx * vx + vy * vy + vz * vz, ax * dx + az * dz,
                                        dx * vx + dy * vy + dz * vz, dx * dx + dy * dy + dz * dz,
                                        reach)
    return first_entering_root(c4, c3, c2, c1, c0, tmax)


# ============================================================================ state in and out
@njit(cache=True, inline="always")
def _params3(prm):
    """(R, R + r, (R + r)^2, 1/M, 1/J, k_n, gamma_n, gamma_s, mu, g_x, g_z, dt, dt^2/2, 1/dt,
    z_lo, skin^2, z_guard) from `prm`."""
    R = prm[P_R]
    reach = R + prm[P_RS]
    dt = prm[P_DT]
    return (R, reach, reach * reach, prm[P_INV_M], prm[P_INV_J], prm[P_KN], prm[P_GN],
            prm[P_GS], prm[P_MU], prm[P_GX], prm[P_GZ], dt, 0.5 * dt * dt, 1.0 / dt,
            prm[P_Z_LO], prm[P_SKIN] ** 2, prm[P_Z_GUARD])


@njit(cache=True, inline="always")
def _stops3(prm):
    """(rest_speed^2, rest_time, runaway length, runaway height, max_time, x_stop, window
    length) from `prm`."""
    return (prm[P_REST_V2], prm[P_REST_T], prm[P_RUNAWAY], prm[P_ZMAX], prm[P_TMAX],
            prm[P_XSTOP], prm[P_WTIME])


@njit(cache=True, inline="always")
def _gear_load(st):
    """The loop's Gear state Q from st: Q[8 k + lane] = q_k of lane x, y, z, phi_x, phi_y,
    phi_z = 0..5 (lanes 6, 7 are padding), Q[Q_WSUM + lane] their window integrals.  So
    Q[0..2] is the position, Q[8..13] dt times the velocities."""
    Q = np.zeros(Q_SIZE)
    for lane in range(6):
        for k in range(6):
            Q[8 * k + lane] = st[6 * lane + k]
        Q[Q_WSUM + lane] = st[S_WSUM + lane]
    return Q


@njit(cache=True, inline="always")
def _gear_store(st, Q):
    """Write the Gear state Q back into st (the inverse of `_gear_load`)."""
    for lane in range(6):
        for k in range(6):
            st[6 * lane + k] = Q[8 * k + lane]
        st[S_WSUM + lane] = Q[Q_WSUM + lane]


@njit(cache=True)
def _load3(st, ist):
    """The loop's scalars: (t, w_time, w_contact, diss_n, diss_t, last_end, lift_x, lift_y,
    last_fast, contact_time, max_flight, apex, max_apex, pn_prev, pt_prev, nb_x, nb_y) and
    (step, n_active, n_imp, n_win, n_flight, n_nb, nb_wide, nb_builds), the slots of the
    same names."""
    return ((st[S_T], st[S_WTIME], st[S_WCONTACT], st[S_DISS_N], st[S_DISS_T], st[S_LAST_END],
             st[S_LIFT_X], st[S_LIFT_Y], st[S_LAST_FAST], st[S_CONTACT_TIME], st[S_MAX_FLIGHT],
             st[S_APEX], st[S_MAX_APEX], st[S_PN_PREV], st[S_PT_PREV], st[S_NB_X], st[S_NB_Y]),
            (ist[I_STEP], ist[I_NACTIVE], ist[I_NIMP], ist[I_NWIN], ist[I_NFLIGHT], ist[I_NNB],
             ist[I_NB_WIDE], ist[I_NB_BUILDS]))


@njit(cache=True)
def _store3(st, ist, F, N):
    """Write back what `_load3` read (F: the floats, N: the counters)."""
    (st[S_T], st[S_WTIME], st[S_WCONTACT], st[S_DISS_N], st[S_DISS_T], st[S_LAST_END],
     st[S_LIFT_X], st[S_LIFT_Y], st[S_LAST_FAST], st[S_CONTACT_TIME], st[S_MAX_FLIGHT],
     st[S_APEX], st[S_MAX_APEX], st[S_PN_PREV], st[S_PT_PREV], st[S_NB_X], st[S_NB_Y]) = F
    (ist[I_STEP], ist[I_NACTIVE], ist[I_NIMP], ist[I_NWIN], ist[I_NFLIGHT], ist[I_NNB],
     ist[I_NB_WIDE], ist[I_NB_BUILDS]) = N


# ============================================================================ contacts
@njit(cache=True)
def record_impact3(imp, row, t, k, cx, cy, nx, ny, nz, vn, vtx, vty, vtz, wx, wy, wz, flight,
                   hop):
    """Write one impact row (C_* columns): time, sphere, its centre, the angle between n and
    the plane's normal, n's azimuth, v.n, |v_t|, omega, the flight before it and its hop."""
    write_row(imp, row, (t, float(k), cx, cy, math.atan2(math.sqrt(nx * nx + ny * ny), nz),
                         math.atan2(ny, nx), vn, math.sqrt(vtx * vtx + vty * vty + vtz * vtz),
                         wx, wy, wz, flight, hop, np.nan))


@njit(cache=True)
def _scratch3(nb_i, nb_f):
    """The loop's work arrays: a neighbour list being rebuilt (tmp_i, tmp_f), a flight's
    candidates (fl_i, fl_f) and the ones it hits (hit_i, hit_t), and the list entries whose
    contact ended in a step with their rows in the impact table (ended, ended_row)."""
    n = nb_i.shape[0]
    return (np.empty_like(nb_i), np.empty_like(nb_f), np.empty_like(nb_i), np.empty_like(nb_f),
            np.empty(n, dtype=np.int64), np.empty(n), np.empty(n, dtype=np.int64),
            np.empty(n, dtype=np.int64))


@njit(cache=True, inline="always")
def _flight_ends3(fl_x, fl_y, max_flight, apex, max_apex):
    """(max_flight, max_apex) when a flight that covered (fl_x, fl_y) with its highest point at
    apex ends on an impact."""
    flight = math.sqrt(fl_x * fl_x + fl_y * fl_y)
    if flight > max_flight:
        max_flight = flight
    if apex > max_apex:
        max_apex = apex
    return max_flight, max_apex


@njit(cache=True, inline="always")
def _contact_ends3(imp, nb_i, ended, ended_row, n_ended, i, t_off, rec_imp):
    """List entry i's contact ended at t_off: its duration, closed in the list, and noted as
    the n_ended-th contact that ended in this step."""
    row = nb_i[i, 3]
    if rec_imp:
        imp[row, C_DURATION] = t_off - imp[row, C_T]
    nb_i[i, 3] = -1
    ended[n_ended] = i
    ended_row[n_ended] = row


@njit(cache=True)
def _scan_events3(n_scan, ball, t, dt, nb_i, nb_f, imp, ended, ended_row, n_imp, n_active,
                  last_end, lift_x, lift_y, apex, max_flight, max_apex, rec_imp, pair):
    """The contact events of the first n_scan spheres of the list in the step dt that ends
    at t, at the predicted state ball = (x, y, z, vx, vy, vz, wx, wy, wz) whose forces the
    loop's scan summed, in the list's order (called only when that scan counted events): a
    contact that began is an impact (its normal and velocities `pair_force_3d`'s again, the
    same bits), recorded at `onset_time` (`record_impact3`, with the flight and the hop it
    ends) and opened in nb_i[:, 3]; one that ended is closed at `end_time`
    (`_contact_ends3`), and the last one to end starts a flight (last_end, lift_x, lift_y,
    apex).

    Returns (n_imp, n_active, n_ended, last_end, lift_x, lift_y, apex, max_flight,
    max_apex): n_ended contacts ended (in `ended`, `ended_row` for the hybrid's cut).
    pair: (R, reach, reach2, kn, gn, gs, mu)."""
    R, reach, reach2, kn, gn, gs, mu = pair
    x0, y0, z0, vx, vy, vz, wx, wy, wz = ball
    was_airborne = n_active == 0
    n_ended = np.int64(0)
    z2 = z0 * z0
    for i in range(n_scan):
        ddx = x0 - nb_f[i, 0]
        ddy = y0 - nb_f[i, 1]
        d2 = ddx * ddx + ddy * ddy + z2
        if d2 < reach2 and nb_i[i, 3] < 0:  # the contact began since the last step: an impact
            (_, _, _, _, _, _, _, _, nx, ny, nz, vn, vtx, vty, vtz,
             xi) = pair_force_3d(ddx, ddy, z0, d2, vx, vy, vz, wx, wy, wz, R, reach, kn, gn, gs, mu)
            t_on = onset_time(t, dt, xi, vn)
            if rec_imp:
                record_impact3(imp, n_imp, t_on, nb_i[i, 0], nb_f[i, 0], nb_f[i, 1], nx, ny, nz,
                               vn, vtx, vty, vtz, wx, wy, wz,
                               t_on - last_end if was_airborne else 0.0,
                               apex - reach if was_airborne else 0.0)
            if was_airborne:
                max_flight, max_apex = _flight_ends3(x0 - lift_x, y0 - lift_y, max_flight, apex,
                                                     max_apex)
            nb_i[i, 3] = n_imp
            n_imp, n_active = n_imp + 1, n_active + 1
        elif d2 >= reach2 and nb_i[i, 3] >= 0:  # the contact ended since the last step
            t_off = end_time(t, dt, d2, vx * ddx + vy * ddy + vz * z0, reach)
            _contact_ends3(imp, nb_i, ended, ended_row, n_ended, i, t_off, rec_imp)
            n_active, n_ended = n_active - 1, n_ended + 1
            if n_active == 0:
                last_end, lift_x, lift_y, apex = t_off, x0, y0, z0
    return n_imp, n_active, n_ended, last_end, lift_x, lift_y, apex, max_flight, max_apex


@njit(cache=True, inline="always")
def _room3(n_imp, n_win, cap_nb, cap_imp, cap_win):
    """GROW_IMPACTS, GROW_WINDOWS or RUNNING before a step: a step records at most one impact
    per list entry, and at most one window."""
    if n_imp + cap_nb > cap_imp:
        return GROW_IMPACTS
    if n_win + 1 > cap_win:
        return GROW_WINDOWS
    return RUNNING


@njit(cache=True, inline="always")
def _finite6(x, y, z, vx, vy, vz):
    """True when the position and the velocity are finite."""
    return (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(vx)
            and math.isfinite(vy) and math.isfinite(vz))


@njit(cache=True)
def _close_window3(win, n_win, t, w_time, w_contact, Q, vx, vy, vz):
    """Write window row n_win from the Gear state Q and zero its sums; NON_FINITE (nothing
    written) if the position or the velocity is not finite."""
    if not _finite6(Q[0], Q[1], Q[2], vx, vy, vz):
        return NON_FINITE
    window_write(win, n_win, t, w_time, (Q[0], Q[1], Q[2], Q[3], Q[4], Q[5]),
                 (Q[48], Q[49], Q[50], Q[51], Q[52], Q[53]), w_contact)
    Q[48] = Q[49] = Q[50] = Q[51] = Q[52] = Q[53] = 0.0
    return RUNNING


@njit(cache=True, inline="always")
def _stop3(t, x, y, z, vx, vy, vz, wx, wy, wz, R, n_active, lift_x, lift_y, last_fast,
           max_flight, apex, max_apex, stops):
    """The stop rules after an MD step: (status, last_fast, max_flight, max_apex)."""
    rest_v2, rest_t, runaway, zmax, tmax, xstop, _ = stops
    if vx * vx + vy * vy + vz * vz > rest_v2 or (wx * wx + wy * wy + wz * wz) * R * R > rest_v2:
        last_fast = t
    if t - last_fast > rest_t:
        return AT_REST, last_fast, max_flight, max_apex
    if n_active == 0:
        fl_x = x - lift_x
        fl_y = y - lift_y
        if fl_x * fl_x + fl_y * fl_y > runaway * runaway:
            return RUNAWAY, last_fast, math.sqrt(fl_x * fl_x + fl_y * fl_y), max_apex
        if z > zmax:
            if apex > max_apex:
                max_apex = apex
            return RUNAWAY, last_fast, max_flight, max_apex
    if x >= xstop:
        return DONE_DISTANCE, last_fast, max_flight, max_apex
    if t >= tmax:
        return DONE_TIME, last_fast, max_flight, max_apex
    return RUNNING, last_fast, max_flight, max_apex


# ============================================================================ exact flights
@njit(cache=True)
def _first_contact3(x, y, z, vx, vy, vz, gx, gz, reach, tseg, hw, box, fl_f, ncand, hit_i,
                    hit_t):
    """The earliest contact of a flight segment among the `ncand` candidates (centres fl_f)
    within hw of the segment's box (xmin, xmax, ymin, ymax): (its time, inf if none within
    tseg; its candidate, -1 if none; the number of candidates hit, in hit_i, hit_t)."""
    xmin, xmax, ymin, ymax = box
    thit = np.inf
    khit = -1
    n_hits = 0
    # a sphere the segment's box keeps beyond reach is skipped (`sweep_range`); every horizon
    # below is shorter than T
    T = tseg * (1.0 + 1e-6) + 1e-12
    exl, exh = sweep_range(vx, gx, T)
    eyl, eyh = sweep_range(vy, 0.0, T)
    zlo, _ = sweep_range(vz, gz, T)
    zmin = z + zlo  # the lowest height above the plane, if positive
    scale = (abs(vx) + abs(vy) + abs(vz)) * T + 0.5 * (abs(gx) + abs(gz)) * T * T + abs(z) \
        + reach
    reach2 = reach * reach
    for i in range(ncand):
        cx = fl_f[i, 0]
        cy = fl_f[i, 1]
        if cx < xmin - hw or cx > xmax + hw or cy < ymin - hw or cy > ymax + hw:
            continue
        dx0 = x - cx
        dy0 = y - cy
        if zmin > 0.0:
            hx = least_offset(dx0, exl, exh)
            hy = least_offset(dy0, eyl, eyh)
            far = abs(dx0) + abs(dy0) + scale
            if hx * hx + hy * hy + zmin * zmin - reach2 > FAR_MARGIN * far * far:
                continue
        horizon = thit * (1.0 + 1e-9) + 1e-15 if thit < tseg else tseg
        th = contact_time3(dx0, dy0, z, vx, vy, vz, gx, gz, reach, horizon)
        if th < np.inf:
            hit_i[n_hits] = i
            hit_t[n_hits] = th
            n_hits += 1
        if th < thit:
            thit = th
            khit = i
    return thit, khit, n_hits


@njit(cache=True, inline="always")
def _onset_terms3(nx, ny, nz, vn, vx, vy, vz, wx, wy, wz, R, kn, gn, gs, mu, g_n, inv_m):
    """One contact's part in Gear's restart at a flight's end (as the 2D `_flight_onset`):
    (the dissipation powers at impact, the force and torque now, the normal force's
    derivatives f1..f3, and the force and torque per unit of them), with the capped friction
    -mu f along the slip (or, viscous at onset, only its value)."""
    vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
    slx = vtx - R * (wy * nz - wz * ny)
    sly = vty - R * (wz * nx - wx * nz)
    slz = vtz - R * (wx * ny - wy * nx)
    vs = math.sqrt(slx * slx + sly * sly + slz * slz)
    f0, f1, f2, f3 = onset_series(vn, g_n, kn, gn, inv_m)
    cap = mu * abs(f0)
    ux = uy = uz = 0.0
    if gs * vs < cap:  # viscous at onset: only its value enters
        ftx, fty, ftz = -gs * slx, -gs * sly, -gs * slz
        mus = 0.0
    else:
        if vs > 0.0:
            ux, uy, uz = slx / vs, sly / vs, slz / vs
        ftx, fty, ftz = -cap * ux, -cap * uy, -cap * uz
        mus = mu
    # now: the force and the torque (-R n) x F_t; the derivatives: per unit f, the force
    # along n - mus u and the torque mus R (n x u) f
    now = (f0 * nx + ftx, f0 * ny + fty, f0 * nz + ftz, -R * (ny * ftz - nz * fty),
           -R * (nz * ftx - nx * ftz), -R * (nx * fty - ny * ftx))
    per = (nx - mus * ux, ny - mus * uy, nz - mus * uz, mus * R * (ny * uz - nz * uy),
           mus * R * (nz * ux - nx * uz), mus * R * (nx * uy - ny * ux))
    return (gn * vn * vn, -(ftx * slx + fty * sly + ftz * slz), now, f1, f2, f3, per,
            math.sqrt(vtx * vtx + vty * vty + vtz * vtz))


@njit(cache=True, inline="always")
def _axpy6(a, f, e):
    """a + f e for 6-tuples a, e (the same operations as a[i] += f * e[i])."""
    return (a[0] + f * e[0], a[1] + f * e[1], a[2] + f * e[2], a[3] + f * e[3],
            a[4] + f * e[4], a[5] + f * e[5])


@njit(cache=True)
def _open_in_list(nb_i, nb_f, n_nb, fl_i, i, cx, cy, row):
    """Mark flight candidate i open (impact row `row`) in the neighbour list, appending it if
    the list does not hold it; returns the list's length, -1 if it is full."""
    for j in range(n_nb):
        if nb_i[j, 0] == fl_i[i, 0] and nb_i[j, 1] == fl_i[i, 1] and nb_i[j, 2] == fl_i[i, 2]:
            nb_i[j, 3] = row
            return n_nb
    if n_nb >= nb_i.shape[0]:
        return -1
    for c in range(3):
        nb_i[n_nb, c] = fl_i[i, c]
    nb_i[n_nb, 3] = row
    nb_f[n_nb, 0] = cx
    nb_f[n_nb, 1] = cy
    return n_nb + 1


@njit(cache=True)
def _flight_onset3(st, ist, prm, Q, sx, sy, cell_start, nb_i, nb_f, imp, fl_i, fl_f, hit_i,
                   hit_t, n_hits, thit, v, tmp_i, tmp_f):
    """Start the contacts a flight ends on (as the 2D `_flight_onset`): rebuild the neighbour
    list, record the impacts at their exact time (contacts starting at the same instant are
    registered with it), and restart Gear with the derivatives of the contacts' own solution
    at xi = 0+, superposed.  v = (v_x, v_y, v_z, omega_x, omega_y, omega_z) at the impact.
    Returns a status (NEIGHBOURS_FULL if the list overflows)."""
    R, reach, _, inv_m, inv_j, kn, gn, gs, mu, gx, gz, dt, _, _, z_lo, _, _ = _params3(prm)
    vx, vy, vz, wx, wy, wz = v
    t = st[S_T]
    wide = Q[2] < z_lo
    n_nb = _rebuild(Q[0], Q[1], wide, prm, sx, sy, cell_start, nb_i, nb_f, np.int64(0), tmp_i,
                    tmp_f)  # an empty list to carry over (not a literal: one signature)
    ist[I_NNB] = n_nb
    ist[I_NB_BUILDS] += 1
    if n_nb < 0:
        return NEIGHBOURS_FULL
    ist[I_NB_WIDE] = 1 if wide else 0
    st[S_NB_X] = Q[0]
    st[S_NB_Y] = Q[1]
    same = 1e-12 * thit + 1e-15
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    A0 = A1 = A2 = A3 = zero
    pn_prev = pt_prev = 0.0
    for h in range(n_hits):
        if hit_t[h] > thit + same:
            continue
        i = hit_i[h]
        cx = fl_f[i, 0]
        cy = fl_f[i, 1]
        ddx = Q[0] - cx
        ddy = Q[1] - cy
        d = math.sqrt(ddx * ddx + ddy * ddy + Q[2] * Q[2])
        nx, ny, nz = ddx / d, ddy / d, Q[2] / d
        vn = vx * nx + vy * ny + vz * nz
        pn, pt, now, f1, f2, f3, per, vt = _onset_terms3(nx, ny, nz, vn, vx, vy, vz, wx, wy,
                                                         wz, R, kn, gn, gs, mu,
                                                         gx * nx + gz * nz, inv_m)
        row = ist[I_NIMP]
        ist[I_NIMP] = row + 1
        if prm[P_RECORD] != 0.0:
            write_row(imp, row, (t, float(fl_i[i, 0]), cx, cy,
                                 math.atan2(math.sqrt(nx * nx + ny * ny), nz),
                                 math.atan2(ny, nx), vn, vt, wx, wy, wz, t - st[S_LAST_END],
                                 st[S_APEX] - reach, np.nan))
        n_nb = _open_in_list(nb_i, nb_f, n_nb, fl_i, i, cx, cy, row)
        ist[I_NNB] = n_nb
        if n_nb < 0:
            return NEIGHBOURS_FULL
        ist[I_NACTIVE] += 1
        pn_prev += pn
        pt_prev += pt
        A0 = (A0[0] + now[0], A0[1] + now[1], A0[2] + now[2], A0[3] + now[3], A0[4] + now[4],
              A0[5] + now[5])
        A1 = _axpy6(A1, f1, per)
        A2 = _axpy6(A2, f2, per)
        A3 = _axpy6(A3, f3, per)
    st[S_PN_PREV] = pn_prev
    st[S_PT_PREV] = pt_prev
    for lane in range(6):
        if lane < 3:
            q = restart_force(gx if lane == 0 else (gz if lane == 2 else 0.0), A0[lane],
                              A1[lane], A2[lane], A3[lane], inv_m, dt)
        else:
            q = restart_torque(A0[lane], A1[lane], A2[lane], A3[lane], inv_j, dt)
        for k in range(4):
            Q[8 * (k + 2) + lane] = q[k]
    return RUNNING


@njit(cache=True)
def _flight3(st, ist, prm, Q, sx, sy, cell_start, nb_i, nb_f, imp, win, fl_i, fl_f, hit_i,
             hit_t, tmp_i, tmp_f):
    """One exact free flight (parabola, constant omega) from the state in st and Q to the
    next event: the first contact (`_flight_onset3`), the end of the segment (`flight_span`:
    max_time, a sideways travel of P_SEG, or just past the height z_floor, below which a
    ball touching nothing cannot be), or x_stop.  Windows that close on the way are closed
    exactly along the parabola (`fly`).  Returns a status; GROW_WINDOWS and NEIGHBOURS_FULL
    leave the motion unchanged."""
    R, reach, _, _, _, _, _, _, _, gx, gz, dt, half_dt2, inv_dt, _, _, _ = _params3(prm)
    rest_v2, _, runaway, zmax, tmax, xstop, wtime = _stops3(prm)
    hw = prm[P_HW]
    seg = prm[P_SEG]
    t = st[S_T]
    vx, vy, vz = Q[8] * inv_dt, Q[9] * inv_dt, Q[10] * inv_dt
    wx, wy, wz = Q[11] * inv_dt, Q[12] * inv_dt, Q[13] * inv_dt
    v2_start = vx * vx + vy * vy + vz * vz
    tseg, xmin, xmax = flight_span(Q[0], Q[2], math.sqrt(vx * vx + vy * vy), vx, vz, gx, gz,
                                   tmax - t, seg, prm[P_Z_FLOOR])
    ye = Q[1] + vy * tseg
    # every contact of the segment is within hw of its path, which stays within seg
    ncand = gather(Q[0], Q[1], hw + seg, prm, sx, sy, cell_start, fl_i, fl_f)
    if ncand < 0:
        return NEIGHBOURS_FULL
    thit, khit, n_hits = _first_contact3(Q[0], Q[1], Q[2], vx, vy, vz, gx, gz, reach, tseg, hw,
                                         (xmin, xmax, min(Q[1], ye), max(Q[1], ye)), fl_f,
                                         ncand, hit_i, hit_t)
    tau = thit if khit >= 0 else tseg
    stop_line = False
    if Q[0] < xstop <= xmax:
        ts = first_reach(Q[0] - xstop, vx, gx)
        if ts <= tau:
            tau = ts
            khit = -1
            stop_line = True
    # the highest point of the segment (for the hop and the runaway criterion)
    apex = st[S_APEX]
    if vz > 0.0 and gz < 0.0:
        tap = -vz / gz
        if tap > tau:
            tap = tau
        zap = Q[2] + (vz + 0.5 * gz * tap) * tap
        if zap > apex:
            apex = zap
    st[S_APEX] = apex
    if ist[I_NWIN] + int((st[S_WTIME] + tau) / wtime) + 1 > win.shape[0]:
        return GROW_WINDOWS
    n_win, w_time, w_contact, t, q, rate, sums = fly(
        (Q[0], Q[1], Q[2], Q[3], Q[4], Q[5]), (vx, vy, vz, wx, wy, wz),
        (gx, 0.0, gz, 0.0, 0.0, 0.0), 3,
        (Q[Q_WSUM], Q[Q_WSUM + 1], Q[Q_WSUM + 2], Q[Q_WSUM + 3], Q[Q_WSUM + 4], Q[Q_WSUM + 5]),
        win, ist[I_NWIN], st[S_WTIME], st[S_WCONTACT], t, tau, wtime, dt)
    for lane in range(6):
        Q[lane] = q[lane]
        Q[Q_WSUM + lane] = sums[lane]
    if n_win < 0:
        return NON_FINITE
    vx, vz = rate[0], rate[2]
    ist[I_NWIN] = n_win
    st[S_WTIME] = w_time
    st[S_WCONTACT] = w_contact
    st[S_T] = t
    ist[I_NFLIGHT] += 1
    st[S_PN_PREV] = 0.0
    st[S_PT_PREV] = 0.0
    Q[8], Q[9], Q[10] = vx * dt, vy * dt, vz * dt
    Q[16], Q[17], Q[18] = half_dt2 * gx, 0.0, half_dt2 * gz
    Q[19] = Q[20] = Q[21] = 0.0
    for k in range(3, 6):
        for lane in range(6):
            Q[8 * k + lane] = 0.0
    w2r = (wx * wx + wy * wy + wz * wz) * R * R
    if max(v2_start, vx * vx + vy * vy + vz * vz) > rest_v2 or w2r > rest_v2:
        st[S_LAST_FAST] = t
    if apex > st[S_MAX_APEX]:
        st[S_MAX_APEX] = apex
    fl_x = Q[0] - st[S_LIFT_X]
    fl_y = Q[1] - st[S_LIFT_Y]
    flight = math.sqrt(fl_x * fl_x + fl_y * fl_y)
    if khit >= 0:
        if flight > st[S_MAX_FLIGHT]:
            st[S_MAX_FLIGHT] = flight
        status = _flight_onset3(st, ist, prm, Q, sx, sy, cell_start, nb_i, nb_f, imp, fl_i, fl_f,
                                hit_i, hit_t, n_hits, thit, (vx, vy, vz, wx, wy, wz), tmp_i,
                                tmp_f)
        if status != RUNNING:
            return status
    elif flight > runaway:
        st[S_MAX_FLIGHT] = flight
        return RUNAWAY
    if apex > zmax:
        return RUNAWAY
    if stop_line or Q[0] >= xstop:
        return DONE_DISTANCE
    if t >= tmax:
        return DONE_TIME
    return RUNNING


@njit(cache=True)
def _separate3(st, Q, prm, nb_f, imp, ended, ended_row, n_ended):
    """The last contact ended inside this step: stop the step at the exact separation on its
    Gear polynomial and set the state there, ready to fly (as the 2D `_separate`).

    Q holds the step's predicted polynomials (the step's own at u - 1).  The contacts that
    ended get their durations at their exact instants.  Returns NO_CUT, leaving the step to
    stand, for a grazing touch (the contacts that ended never overlapped in the step: a
    flight can find one at its own start, and cutting would find it again forever)."""
    R, reach, _, _, _, _, gn, gs, mu, _, _, dt, _, inv_dt, _, _, _ = _params3(prm)
    t = st[S_T]
    X = (Q[0], Q[8], Q[16], Q[24], Q[32], Q[40])
    Y = (Q[1], Q[9], Q[17], Q[25], Q[33], Q[41])
    Z = (Q[2], Q[10], Q[18], Q[26], Q[34], Q[42])
    u_sep = 0.0
    last_i = -1
    for e in range(n_ended):
        i = ended[e]
        u = separation((X, Y, Z), (nb_f[i, 0], nb_f[i, 1], 0.0), reach, -1.0)
        if prm[P_RECORD] != 0.0:
            row = ended_row[e]
            imp[row, C_DURATION] = t - dt + u * dt - imp[row, C_T]
        if u >= u_sep:
            u_sep = u
            last_i = i
    if u_sep <= 0.0:
        return NO_CUT
    # the step's start and the separation, on the predicted polynomials (at u - 1)
    um = u_sep - 1.0
    xa, xd = taylor(X, um)
    ya, yd = taylor(Y, um)
    za, zd = taylor(Z, um)
    pa, pad = taylor((Q[3], Q[11], Q[19], Q[27], Q[35], Q[43]), um)
    pb, pbd = taylor((Q[4], Q[12], Q[20], Q[28], Q[36], Q[44]), um)
    pc, pcd = taylor((Q[5], Q[13], Q[21], Q[29], Q[37], Q[45]), um)
    vx, vy, vz = xd * inv_dt, yd * inv_dt, zd * inv_dt
    wx, wy, wz = pad * inv_dt, pbd * inv_dt, pcd * inv_dt
    # the dissipation powers at separation (xi = 0: F_n = -gamma_n v_n, capped friction)
    psn = 0.0
    pst = 0.0
    if last_i >= 0:
        ddx = xa - nb_f[last_i, 0]
        ddy = ya - nb_f[last_i, 1]
        d = math.sqrt(ddx * ddx + ddy * ddy + za * za)
        nx, ny, nz = ddx / d, ddy / d, za / d
        vn = vx * nx + vy * ny + vz * nz
        slx = vx - vn * nx - R * (wy * nz - wz * ny)
        sly = vy - vn * ny - R * (wz * nx - wx * nz)
        slz = vz - vn * nz - R * (wx * ny - wy * nx)
        vs = math.sqrt(slx * slx + sly * sly + slz * slz)
        psn = gn * vn * vn
        pst = min(gs * vs, mu * gn * abs(vn)) * vs
    h = u_sep * dt
    st[S_DISS_N] += 0.5 * (st[S_PN_PREV] + psn) * h
    st[S_DISS_T] += 0.5 * (st[S_PT_PREV] + pst) * h
    st[S_PN_PREV] = 0.0
    st[S_PT_PREV] = 0.0
    Q[Q_WSUM] += xa - taylor(X, -1.0)[0]
    Q[Q_WSUM + 1] += ya - taylor(Y, -1.0)[0]
    Q[Q_WSUM + 2] += za - taylor(Z, -1.0)[0]
    Q[Q_WSUM + 3] += wx * h
    Q[Q_WSUM + 4] += wy * h
    Q[Q_WSUM + 5] += wz * h
    st[S_WTIME] += h
    st[S_WCONTACT] += h
    st[S_CONTACT_TIME] += h
    Q[0], Q[1], Q[2] = xa, ya, za
    Q[3], Q[4], Q[5] = pa, pb, pc
    Q[8], Q[9], Q[10] = vx * dt, vy * dt, vz * dt
    Q[11], Q[12], Q[13] = wx * dt, wy * dt, wz * dt
    t = t - dt + h
    st[S_T] = t
    st[S_LAST_END] = t
    st[S_LIFT_X] = xa
    st[S_LIFT_Y] = ya
    st[S_APEX] = za
    return RUNNING


@njit(cache=True)
def _collide3(st, ist, prm, Q, nb_i, nb_f, imp):
    """The event-driven integrator (as the 2D `_collide`): the flight just ended on one
    sphere's contact onset (`_flight_onset3` opened it); if the approach speed -v.n exceeds
    P_EVENT_V, the contact is closed again as an instantaneous collision
    (`collision_impulse`: e_n, beta0, mu): the velocities and spins leave by its impulses,
    the impact keeps a duration of 0, the energy lost goes to the books, and Q is set to fly
    on (the flight's q_2 = g dt^2/2, no higher orders).  A slower approach is left as the
    soft contact it is."""
    R, _, _, inv_m, inv_j, _, _, _, mu, gx, gz, dt, half_dt2, inv_dt, _, _, _ = _params3(prm)
    j = -1
    for i in range(ist[I_NNB]):
        if nb_i[i, 3] >= 0:
            j = i
    ddx, ddy = Q[0] - nb_f[j, 0], Q[1] - nb_f[j, 1]
    d = math.sqrt(ddx * ddx + ddy * ddy + Q[2] * Q[2])
    nx, ny, nz = ddx / d, ddy / d, Q[2] / d
    vx, vy, vz = Q[8] * inv_dt, Q[9] * inv_dt, Q[10] * inv_dt
    wx, wy, wz = Q[11] * inv_dt, Q[12] * inv_dt, Q[13] * inv_dt
    vn = vx * nx + vy * ny + vz * nz
    if -vn <= prm[P_EVENT_V]:
        return
    # the slip of the surfaces at the contact point, v_t + omega x (-R n)
    slx = vx - vn * nx - R * (wy * nz - wz * ny)
    sly = vy - vn * ny - R * (wz * nx - wx * nz)
    slz = vz - vn * nz - R * (wx * ny - wy * nx)
    vs2 = slx * slx + sly * sly + slz * slz
    e_n = prm[P_EN]
    jn, c, _ = collision_impulse(vn, vs2, e_n, prm[P_BETA0], mu, inv_m, inv_j, R)
    jx, jy, jz = c * slx, c * sly, c * slz  # at the contact point: angular impulse (-R n) x J_t
    Q[8] = (vx + (jn * nx + jx) * inv_m) * dt
    Q[9] = (vy + (jn * ny + jy) * inv_m) * dt
    Q[10] = (vz + (jn * nz + jz) * inv_m) * dt
    Q[11] = (wx - R * (ny * jz - nz * jy) * inv_j) * dt
    Q[12] = (wy - R * (nz * jx - nx * jz) * inv_j) * dt
    Q[13] = (wz - R * (nx * jy - ny * jx) * inv_j) * dt
    f = 1.0 + c * (inv_m + R * R * inv_j)  # v_s' = f v_s, |f| <= 1
    st[S_DISS_N] += 0.5 * (1.0 - e_n * e_n) * vn * vn / inv_m
    st[S_DISS_T] += 0.5 * (1.0 - f * f) * vs2 / (inv_m + R * R * inv_j)
    st[S_PN_PREV] = 0.0
    st[S_PT_PREV] = 0.0
    if prm[P_RECORD] != 0.0:
        imp[nb_i[j, 3], C_DURATION] = 0.0
    nb_i[j, 3] = -1
    ist[I_NACTIVE] = 0
    for k in range(2, 6):
        for lane in range(6):
            Q[8 * k + lane] = 0.0
    Q[16], Q[18] = half_dt2 * gx, half_dt2 * gz
    t = st[S_T]
    st[S_LAST_END] = t
    st[S_LIFT_X] = Q[0]
    st[S_LIFT_Y] = Q[1]
    st[S_APEX] = Q[2]
    v2 = (Q[8] * Q[8] + Q[9] * Q[9] + Q[10] * Q[10]) * inv_dt * inv_dt
    w2r = (Q[11] * Q[11] + Q[12] * Q[12] + Q[13] * Q[13]) * inv_dt * inv_dt * R * R
    if v2 > prm[P_REST_V2] or w2r > prm[P_REST_V2]:
        st[S_LAST_FAST] = t


# ============================================================================ the stepping loop
#: Each compiled copy of `_loop` has its own `hybrid` and `event` (`_compiled_loop`); these
#: are unused.
hybrid = None
event = False


def _loop(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """The stepping loop, not compiled itself: `_compiled_loop` compiles a copy of it as
    `_run_gear` or `_run_hybrid` with the global `hybrid` a compile-time constant, so that each
    compiles without the other's branches (as 2D's `_md_loop`).
    The pieces called on every step take scalars and tuples; the rare ones (a flight, a
    separation, an impact's row) take arrays, and work on the state written back to st.  The
    Gear state is the local array Q (see `_gear_load`), stepped in vector instructions.
    """
    (R, reach, reach2, inv_m, inv_j, kn, gn, gs, mu, gx, gz, dt, half_dt2, inv_dt, z_lo, skin2,
     z_guard) = _params3(prm)
    pair = (R, reach, reach2, kn, gn, gs, mu)
    stops = _stops3(prm)
    wtime = stops[6]
    rec_imp = prm[P_RECORD] != 0.0  # if not, the table is never written (bounded memory)
    cap_imp = imp.shape[0] if rec_imp else np.iinfo(np.int64).max // 2
    cap_win, cap_nb = win.shape[0], nb_i.shape[0]
    Q = _gear_load(st)
    (t, w_time, w_contact, diss_n, diss_t, last_end, lift_x, lift_y, last_fast, contact_time,
     max_flight, apex, max_apex, pn_prev, pt_prev, nbx, nby), \
        (step, n_active, n_imp, n_win, n_flight, n_nb, nb_wide, nb_builds) = _load3(st, ist)
    # the ball touches nothing while within sqrt(free_r2) of (free_x, free_y, free_z) (-1: scan)
    free_r2 = -1.0
    free_x = free_y = free_z = 0.0
    tmp_i, tmp_f, fl_i, fl_f, hit_i, hit_t, ended, ended_row = _scratch3(nb_i, nb_f)
    status = RUNNING
    for _ in range(max_steps):
        status = _room3(n_imp, n_win, cap_nb, cap_imp, cap_win)
        if status != RUNNING:
            break
        if hybrid and n_active == 0:  # an exact free flight to the next event, on the arrays
            _store3(st, ist, (t, w_time, w_contact, diss_n, diss_t, last_end, lift_x, lift_y,
                              last_fast, contact_time, max_flight, apex, max_apex, pn_prev,
                              pt_prev, nbx, nby),
                    (step, n_active, n_imp, n_win, n_flight, n_nb, nb_wide, nb_builds))
            status = _flight3(st, ist, prm, Q, sx, sy, cell_start, nb_i, nb_f, imp, win, fl_i,
                              fl_f, hit_i, hit_t, tmp_i, tmp_f)
            if event:  # a fast onset on one sphere: an instantaneous collision (`_collide3`)
                if status == RUNNING and ist[I_NACTIVE] == 1:
                    _collide3(st, ist, prm, Q, nb_i, nb_f, imp)
            (t, w_time, w_contact, diss_n, diss_t, last_end, lift_x, lift_y, last_fast,
             contact_time, max_flight, apex, max_apex, pn_prev, pt_prev, nbx, nby), \
                (step, n_active, n_imp, n_win, n_flight, n_nb, nb_wide, nb_builds) = \
                _load3(st, ist)
            free_r2 = -1.0
            if status != RUNNING:
                break
            continue
        # ---- predict: all six degrees of freedom at once, in vector instructions
        gear_predict6(Q)
        t += dt
        step += 1
        vx, vy, vz = Q[8] * inv_dt, Q[9] * inv_dt, Q[10] * inv_dt
        wx, wy, wz = Q[11] * inv_dt, Q[12] * inv_dt, Q[13] * inv_dt
        if Q[2] < z_guard:
            status = THROUGH_PLANE
            break
        # ---- the neighbour list: rebuilt after a sideways move of more than the skin
        wide = Q[2] < z_lo
        dxb, dyb = Q[0] - nbx, Q[1] - nby
        if dxb * dxb + dyb * dyb > skin2 or nb_wide < 0 or (wide and nb_wide == 0):
            n_nb = _rebuild(Q[0], Q[1], wide, prm, sx, sy, cell_start, nb_i, nb_f, n_nb,
                            tmp_i, tmp_f)
            nb_builds, free_r2, nb_wide, nbx, nby = nb_builds + 1, -1.0, int(wide), Q[0], Q[1]
            if n_nb < 0:
                status = NEIGHBOURS_FULL
                break
        # ---- forces of the spheres of the list (none while the ball stays in its free ball:
        # module docstring, "Contact search")
        n_scan = n_nb
        if n_active == 0:
            dmx, dmy, dmz = Q[0] - free_x, Q[1] - free_y, Q[2] - free_z
            if dmx * dmx + dmy * dmy + dmz * dmz < free_r2:
                n_scan = 0
        fx = fy = fz = tqx = tqy = tqz = pn = pt = 0.0
        x0, y0, z2, d2min, n_events = Q[0], Q[1], Q[2] * Q[2], np.inf, 0
        for i in range(n_scan):
            ddx = x0 - nb_f[i, 0]
            ddy = y0 - nb_f[i, 1]
            d2 = ddx * ddx + ddy * ddy + z2
            d2min = min(d2min, d2)
            if d2 < reach2:
                (fxk, fyk, fzk, txk, tyk, tzk, pnk, ptk, _, _, _, _, _, _, _,
                 _) = pair_force_3d(ddx, ddy, Q[2], d2, vx, vy, vz, wx, wy, wz, R, reach, kn, gn,
                                    gs, mu)
                fx, fy, fz = fx + fxk, fy + fyk, fz + fzk
                tqx, tqy, tqz = tqx + txk, tqy + tyk, tqz + tzk
                pn, pt = pn + pnk, pt + ptk
                if nb_i[i, 3] < 0:  # the contact began since the last step: an impact
                    n_events += 1
            elif nb_i[i, 3] >= 0:  # the contact ended since the last step
                n_events += 1
        n_ended = np.int64(0)  # not a literal: one signature of _separate3
        if n_events > 0:  # impacts and contacts' ends (`_scan_events3`)
            (n_imp, n_active, n_ended, last_end, lift_x, lift_y, apex, max_flight,
             max_apex) = _scan_events3(n_scan, (Q[0], Q[1], Q[2], vx, vy, vz, wx, wy, wz), t, dt,
                                       nb_i, nb_f, imp, ended, ended_row, n_imp, n_active,
                                       last_end, lift_x, lift_y, apex, max_flight, max_apex,
                                       rec_imp, pair)
        if n_scan == n_nb and n_active == 0:
            # the scan found nothing: the gap to the nearest sphere of the list
            gap = math.sqrt(d2min) - reach
            free_r2 = 0.81 * gap * gap if gap > 1e-9 * reach else -1.0
            free_x, free_y, free_z = Q[0], Q[1], Q[2]
        if hybrid and n_active == 0:  # the last contact ended in this step: cut it there
            _store3(st, ist, (t, w_time, w_contact, diss_n, diss_t, last_end, lift_x, lift_y,
                              last_fast, contact_time, max_flight, apex, max_apex, pn_prev,
                              pt_prev, nbx, nby),
                    (step, n_active, n_imp, n_win, n_flight, n_nb, nb_wide, nb_builds))
            if _separate3(st, Q, prm, nb_f, imp, ended, ended_row, n_ended) == RUNNING:
                (t, w_time, w_contact, diss_n, diss_t, last_end, lift_x, lift_y, last_fast,
                 contact_time, max_flight, apex, max_apex, pn_prev, pt_prev, nbx, nby), _ = \
                    _load3(st, ist)
                continue
        diss_n, diss_t, pn_prev, pt_prev = dissipate((diss_n, diss_t, pn_prev, pt_prev), pn, pt,
                                                     dt)
        # ---- correct: dt^2/2 times the accelerations, then the corrector on all six at once,
        # which also adds the step's v dt and omega dt to the window sums
        gear_correct6(Q, half_dt2 * (fx * inv_m + gx), half_dt2 * (fy * inv_m),
                      half_dt2 * (fz * inv_m + gz), half_dt2 * (tqx * inv_j),
                      half_dt2 * (tqy * inv_j), half_dt2 * (tqz * inv_j), inv_dt, dt)
        vx, vy, vz = Q[8] * inv_dt, Q[9] * inv_dt, Q[10] * inv_dt
        wx, wy, wz = Q[11] * inv_dt, Q[12] * inv_dt, Q[13] * inv_dt
        # ---- observe (the window sums were advanced by `gear_correct6`)
        w_time += dt
        if n_active > 0:
            w_contact += dt
            contact_time += dt
        elif Q[2] > apex:
            apex = Q[2]
        if window_due(w_time, wtime, dt):
            status = _close_window3(win, n_win, t, w_time, w_contact, Q, vx, vy, vz)
            if status != RUNNING:
                break
            n_win, w_time, w_contact = n_win + 1, 0.0, 0.0
        status, last_fast, max_flight, max_apex = _stop3(t, Q[0], Q[1], Q[2], vx, vy, vz, wx, wy,
                                                         wz, R, n_active, lift_x, lift_y,
                                                         last_fast, max_flight, apex, max_apex,
                                                         stops)
        if status != RUNNING:
            break
    _gear_store(st, Q)
    _store3(st, ist, (t, w_time, w_contact, diss_n, diss_t, last_end, lift_x, lift_y, last_fast,
                      contact_time, max_flight, apex, max_apex, pn_prev, pt_prev, nbx, nby),
            (step, n_active, n_imp, n_win, n_flight, n_nb, nb_wide, nb_builds))
    ist[I_STATUS] = status
    return status


def _compiled_loop(hybrid, name, doc, event=False):
    """`_loop` compiled as a function of its own, `name`, with `hybrid` (and `event`: the
    event-driven integrator, the hybrid loop with `_collide3` after its flights) among its
    globals (numba takes a global for a compile-time constant and drops the branches it
    rules out).
    Its own function rather than `_loop` inlined into a wrapper: numba's inlining copies the
    loop's IR twice, which took about a third of the hybrid loop's compile."""
    run = FunctionType(_loop.__code__, {**globals(), "hybrid": hybrid, "event": event}, name)
    run.__qualname__ = name
    run.__doc__ = doc
    return njit(cache=True)(run)


_run_gear = _compiled_loop(False, "_run_gear", """SCHEME_GEAR: predict, forces of the list's
    spheres, correct, observe; every step.""")
_run_hybrid = _compiled_loop(True, "_run_hybrid", """SCHEME_HYBRID: exact flights between
    contacts (`_flight3`), Gear steps inside them, each contact's end found exactly on the
    step's polynomial (`_separate3`).""")
_run_event = _compiled_loop(True, "_run_event", """SCHEME_EVENT: the hybrid's loop, a fast
    contact onset ending its flight resolved as an instantaneous collision (`_collide3`).""",
                            True)


def _scheme(prm):
    scheme = int(prm[P_SCHEME])
    return scheme if scheme in (SCHEME_HYBRID, SCHEME_EVENT) else SCHEME_GEAR


#: advance(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps): advance the
#: state by at most `max_steps` steps (a hybrid flight counts as one) and return a status code
#: (see the module).  Only the integrator's own loop is compiled (`_kernel_entry.Entry`).
advance = Entry("the 3D kernel", {SCHEME_GEAR: (_run_gear, "gear"),
                                  SCHEME_HYBRID: (_run_hybrid, "hybrid"),
                                  SCHEME_EVENT: (_run_event, "event")}, _scheme)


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


#: The loops' compiled callees by name, for `bumpyline._kernel_warm`, which compiles them
#: apart (in helper processes, at the same time) before a loop's first compile.
PIECES = {"load3": _load3, "scratch3": _scratch3, "store3": _store3, "rebuild": _rebuild,
          "scan_events3": _scan_events3, "close_window3": _close_window3,
          "flight_onset3": _flight_onset3, "first_contact3": _first_contact3,
          "separate3": _separate3, "collide3": _collide3, "flight3": _flight3}
