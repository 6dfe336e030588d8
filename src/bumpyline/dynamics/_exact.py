"""The exact section map: the model's equations on the line integrated with every jump of
the force law located as an event, and the map's Jacobian by the tangent (variational)
equations with saltation matrices.

The motion between two section passages is a sequence of *segments* in each of which the set
of line balls in contact (overlap xi > 0) is constant.  A segment is integrated by
`scipy.integrate.solve_ivp` (DOP853, tight tolerances) with one event function for each way
it can end:

- a contact's onset (xi rising through 0) or separation (xi falling through 0): the vector
  field jumps there by the dashpot's force -gamma_n v_n (paper eq. (4), not clipped) and the
  friction it caps;
- the section, x = x_1 moving downhill (the map's end).

The friction (eq. (5), -min(gamma_s |v_s|, mu |F_n|) sign(v_s)) is a continuous function of
the state with a switching surface gamma_s |v_s| = mu |F_n| between its viscous and Coulomb
branches (and a kink where F_n changes sign): the field is continuous there, only its
derivative jumps, so its saltation matrix is the identity and the segment runs across it
(the field picks the branch at each evaluation; the step control resolves the kink).  Each
such switch as an event of its own was tried and dropped: near a contact's end the switch
and the normal force's sign change come in pairs closer than a step, whose sign changes an
event search between step ends misses, and the map then jumped with the tolerance.

The state is z = (x, y, v_x, v_y, omega) (the rotation angle does not enter the forces); the
tangent matrix Phi = dz / ds (5 x 4, s the section state) is integrated with it, dPhi/dt =
Df(z) Phi, Df's columns taken by complex-step differentiation of the field on the branch the
real state is on (exact to rounding).  At an onset or separation, surface h(z) = xi = 0, the
tangent jumps by the saltation matrix (Mueller 1995; Dabrowski et al. 2020)

    S = I + (f+ - f-) grad_h^T / (grad_h . f-),

f- and f+ the fields before and after.  At the section x = x_1 the map's Jacobian is
(I - f e_x^T / f_x) Phi, restricted to (v_x, v_y, omega, y).

**Grazing.**  When an overlap reaches a local extremum at xi = 0 (a contact that just
touches, or a rolling contact that just does not let go: the rolling/hop switch at a line
ball's top), grad_h . f- = d(xi)/dt is 0 and the saltation formula's denominator vanishes.
In this model the jump f+ - f- vanishes with it (the dashpot's force -gamma_n v_n is
gamma_n d(xi)/dt, and the friction it caps is at most mu times that, or the viscous force of
a slip that must then vanish too), so S stays bounded and the map stays C^1 there, but its
second derivative does not: finite differences across a grazing are not the derivative.
Each map reports its nearness to grazing, `grazing_depth`: the smallest of |xi| at the
overlaps' local extrema near 0 (a near miss, a near release) and xidot^2 / (2 |xiddot|) at
onsets and separations (the depth of the extremum the crossing is near), in metres, set
beside the static overlap M g / k_n; below `GRAZING_REL` of it the map is flagged as
grazing.  A contact that began and ended between two steps (an extremum on the wrong side
of 0) is not integrated through: the map raises `OrbitError` there.  Flights are integrated
with steps of at most t_c / 4, so only a touch shorter than that could be missed, and its
extremum shows it.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..scenario import Scenario, check_real
from ._section import HEIGHT_SCALE, MAP_MAX_TIME, OrbitError, require_regular

#: solve_ivp's relative tolerance for the exact map (the absolute ones follow from the
#: scales of each component, `_atol`); `exact_map_convergence` shows the map converged in it.
EXACT_RTOL = 1e-11
#: A map whose grazing depth is below this fraction of the static overlap M g / k_n is
#: flagged as grazing: its derivative is still the tangent's, its second derivative is not.
GRAZING_REL = 1e-3
#: The most events (onsets, separations, friction kinks) one pitch may meet.
MAX_EVENTS = 10000
#: The complex step of the tangent's directional derivatives (any value far below the
#: state's scales gives the derivative to rounding).
COMPLEX_STEP = 1e-30

INACTIVE, ACTIVE = 0, 1
# the parameter vector of the numba field
_P_R, _P_REACH, _P_M, _P_J, _P_KN, _P_GN, _P_GS, _P_MU, _P_GX, _P_GY = range(10)


@njit(cache=True)
def _field(z, modes, cen, prm):
    """The vector field at z (complex, 5) with the contacts of `modes` (paper eqs. (4)-(5),
    as docs/model.md writes them); the friction's branch is the real part's."""
    R, reach, M, J = prm[_P_R], prm[_P_REACH], prm[_P_M], prm[_P_J]
    kn, gn, gs, mu = prm[_P_KN], prm[_P_GN], prm[_P_GS], prm[_P_MU]
    x, y, vx, vy, w = z[0], z[1], z[2], z[3], z[4]
    fx = 0j
    fy = 0j
    tq = 0j
    for j in range(cen.shape[0]):
        if modes[j] == INACTIVE:
            continue
        dx = x - cen[j]
        d = cmath.sqrt(dx * dx + y * y)
        nx = dx / d
        ny = y / d
        fn = kn * (reach - d) - gn * (vx * nx + vy * ny)
        vs = vx * ny - vy * nx + w * R
        if gs * abs(vs.real) <= mu * abs(fn.real):
            fs = -gs * vs
        else:
            sigma = (1.0 if fn.real > 0.0 else -1.0) * (1.0 if vs.real > 0.0 else -1.0)
            fs = -mu * sigma * fn
        fx += fn * nx + fs * ny
        fy += fn * ny - fs * nx
        tq += R * fs
    out = np.empty(5, dtype=np.complex128)
    out[0] = vx
    out[1] = vy
    out[2] = prm[_P_GX] + fx / M
    out[3] = prm[_P_GY] + fy / M
    out[4] = tq / J
    return out


@njit(cache=True)
def _rhs(Y, modes, cen, prm, ncol):
    """d/dt of (z, Phi): the field and its derivative along each of Phi's `ncol` columns
    (complex step)."""
    out = np.empty(Y.shape[0])
    z = np.empty(5, dtype=np.complex128)
    for i in range(5):
        z[i] = Y[i]
    f = _field(z, modes, cen, prm)
    for i in range(5):
        out[i] = f[i].real
    h = COMPLEX_STEP
    for c in range(ncol):
        for i in range(5):
            z[i] = Y[i] + 1j * h * Y[5 + i * ncol + c]
        g = _field(z, modes, cen, prm)
        for i in range(5):
            out[5 + i * ncol + c] = g[i].imag / h
    return out


def saltation_matrix(f_minus, f_plus, grad) -> np.ndarray:
    """The saltation matrix S = I + (f+ - f-) grad_h^T / (grad_h . f-) of a crossing of the
    surface h(z) = 0 (gradient `grad`) where the vector field jumps from `f_minus` to
    `f_plus`: the tangent just after the crossing is S times the one just before (Mueller
    1995).  `OrbitError` at a grazing crossing (grad_h . f- = 0), where S is undefined."""
    f_minus, f_plus, grad = (np.asarray(a, dtype=float) for a in (f_minus, f_plus, grad))
    denom = float(grad @ f_minus)
    if denom == 0.0:
        raise OrbitError("The exact map met a contact exactly grazing (d xi/dt = 0 at xi = 0): "
                         "its saltation matrix is undefined there.")
    return np.eye(len(f_minus)) + np.outer(f_plus - f_minus, grad) / denom


def _real_field(z, modes, cen, prm):
    return _field(np.asarray(z[:5], dtype=np.complex128), modes, cen, prm).real


@dataclass(frozen=True)
class ExactPassage:
    """One application of the exact map P^pitches.

    Attributes
    ----------
    state : ndarray (4,)
        The section state (v_x m/s, v_y m/s, omega rad/s, height m) at the top of line ball
        `pitches`.
    time : float
        The time it took, s.
    jacobian : ndarray (4, 4) or None
        D(P^pitches) in SI units (row: image component, column: state component), by the
        tangent equations with saltation matrices; None if not asked for.
    events : int
        The segments' ends (onsets and separations) met.
    onsets, separations : int
        Contacts begun and ended.
    grazing_depth : float
        The nearness to grazing, m (module docstring); inf if no contact came near.
    grazing : bool
        grazing_depth below `GRAZING_REL` of the static overlap.
    max_saltation : float
        The largest |S - I| (2-norm) of a saltation matrix met (SI units of z).
    """

    state: np.ndarray
    time: float
    jacobian: np.ndarray | None = field(repr=False)
    events: int
    onsets: int
    separations: int
    grazing_depth: float
    grazing: bool
    max_saltation: float


class ExactMap:
    """The section map of `scenario` integrated exactly (module docstring).

    Calling it, ``ExactMap(sc)(s, pitches=1, jacobian=True)``, returns an `ExactPassage`;
    `OrbitError` where the ball does not reach the next top (it stops, or rolls back over
    line ball 0) or presses a tenth of r into a line ball.

    Parameters
    ----------
    scenario : Scenario
        The model, on a regular line (every line ball alike); its integrator and dt are not
        used.
    rtol : float, default `EXACT_RTOL`
        solve_ivp's relative tolerance, in [1e-13, 1e-4].

    """

    def __init__(self, scenario: Scenario, rtol: float = EXACT_RTOL):
        require_regular(scenario)
        self.rtol = check_real("ExactMap", "rtol", rtol, 1e-13, 1e-4)
        s = scenario
        self.scenario = s
        cos_t = math.sqrt(1.0 - s.sin_theta ** 2)
        self.prm = np.array([s.R, s.R + s.r, s.mass, s.moment_of_inertia, s.k_n, s.gamma_n,
                             s.gamma_s, s.mu, s.g * s.sin_theta, -s.g * cos_t])
        self.pitch = s.pitch
        self.reach = s.R + s.r
        # the line balls the ball can touch while x is in [-pitch, pitch]: |c| < pitch + R + r
        k = math.floor((self.pitch + self.reach) / self.pitch)
        self.cen = np.arange(-k, k + 1, dtype=float) * self.pitch
        self.static_overlap = s.mass * s.g * cos_t / s.k_n
        self.xi_stop = 0.1 * s.r
        #: how long a segment's first surface keeps its side (`_events`), s
        self.skip = 1e-9 * s.collision_time
        #: the longest step of a flight, s (module docstring, "Grazing")
        self.flight_step = 0.25 * s.collision_time
        #: the Euler step that tells which side of a kink the motion entered, s
        self.probe = 1e-6 * s.collision_time
        # the absolute tolerances: rtol times the scales of z (1 cm, 0.1 m/s, 0.1 m/s / R) and,
        # for the tangent's entries dz_i / ds_c, the scale of z_i over that of s_c
        zscale = np.array([1e-2, 1e-2, 0.1, 0.1, 0.1 / s.R])
        sscale = np.array([0.1, 0.1, 0.1 / s.R, HEIGHT_SCALE * s.r])
        self.atol5 = self.rtol * zscale
        self.atol_tangent = self.rtol * np.outer(zscale, 1.0 / sscale).ravel()

    # ------------------------------------------------------------------ one contact's pieces
    def _contact(self, z, j):
        """(xi, xidot, F_n, v_s) of line ball j at state z."""
        dx, y = z[0] - self.cen[j], z[1]
        d = math.hypot(dx, y)
        nx, ny = dx / d, y / d
        vn = z[2] * nx + z[3] * ny
        xi = self.reach - d
        fn = self.prm[_P_KN] * xi - self.prm[_P_GN] * vn
        vs = z[2] * ny - z[3] * nx + z[4] * self.prm[_P_R]
        return xi, -vn, fn, vs

    def _guarded(self, fun, surface, side, guard, t0):
        """`fun`, or if `surface` began the segment (`guard` = (surface, side)), `fun` held on
        `side` for `self.skip` s."""
        if guard is None or guard[0] != surface:
            return fun
        side = guard[1]
        t_on = t0 + self.skip

        def g(t, Y):
            v = fun(t, Y)
            return v if t > t_on else side * max(abs(v), 1e-300)
        return g

    def _switch_fun(self, j):
        gs, mu = self.prm[_P_GS], self.prm[_P_MU]

        def switch(t, Y):
            _, _, fn, vs = self._contact(Y, j)
            return gs * abs(vs) - mu * abs(fn)
        return switch

    def _normal_fun(self, j):
        def normal(t, Y):
            return self._contact(Y, j)[2]
        return normal

    def _events(self, modes, x_end, guard=None, t0=0.0):
        """The event functions of a segment, each with (kind, ball) in `kinds`.  `guard`, the
        ball whose onset or separation began the segment: its overlap keeps the sign of the
        side just entered for `self.skip` s, so that a root located a rounding short of the
        crossing does not end the segment at once (a true re-crossing that soon is a grazing;
        `_one` raises there)."""
        evs, kinds = [], []
        for j in range(len(self.cen)):
            c = self.cen[j]
            side = -1.0 if modes[j] == INACTIVE else 1.0

            def xi(t, Y, c=c):
                return self.reach - math.hypot(Y[0] - c, Y[1])

            def xidot(t, Y, c=c):
                dx, y = Y[0] - c, Y[1]
                return -(dx * Y[2] + y * Y[3]) / math.hypot(dx, y)

            cross = self._guarded(xi, ("xi", j), side, guard, t0)
            # an onset (xi rising) or a separation; the overlap's local max (a near miss) or
            # min (a near release)
            cross.terminal, cross.direction = True, -side
            xidot.terminal, xidot.direction = False, side
            evs += [cross, xidot]
            kinds += [("onset" if side < 0 else "separation", j), ("extremum", j)]
            if modes[j] == INACTIVE:
                continue
            # the friction's kinks: its switch gamma_s |v_s| = mu |F_n| and F_n = 0 (on the
            # Coulomb branch); the segment ends there so that no step straddles a kink
            for name, fun in (("switch", self._switch_fun(j)), ("normal", self._normal_fun(j))):
                g = self._guarded(fun, (name, j), 0.0, guard, t0)
                g.terminal, g.direction = True, 0.0
                evs.append(g)
                kinds.append((name, j))

        def section(t, Y):
            return Y[0] - x_end

        def back(t, Y):
            return Y[0] + self.pitch

        section.terminal, section.direction = True, 1.0
        back.terminal, back.direction = True, -1.0
        evs += [section, back]
        kinds += [("section", -1), ("back", -1)]
        return evs, kinds

    # ------------------------------------------------------------------------ the map
    def __call__(self, state: Sequence[float], pitches: int = 1, jacobian: bool = True
                 ) -> ExactPassage:
        from ..scenario import check_int

        pitches = check_int("ExactMap", "pitches", pitches, 1, 64)
        st = np.asarray(state, dtype=float)
        if st.shape != (4,) or not np.all(np.isfinite(st)):
            raise OrbitError(f"The section state must be 4 finite floats (v_x, v_y, omega, "
                             f"height); got {state!r}.")
        jac = np.eye(4) if jacobian else None
        total_t, tally = 0.0, [0, 0, 0, math.inf, 0.0]
        for _ in range(int(pitches)):
            st, t, j1 = self._one(st, jacobian, tally)
            total_t += t
            if jacobian:
                jac = j1 @ jac
        depth = tally[3]
        return ExactPassage(state=st, time=total_t, jacobian=jac, events=tally[0],
                            onsets=tally[1], separations=tally[2], grazing_depth=depth,
                            grazing=bool(depth < GRAZING_REL * self.static_overlap),
                            max_saltation=tally[4])

    def _one(self, s, jacobian, tally):
        """One pitch from the section state s above x = 0: (state, time, 4 x 4 Jacobian)."""
        from scipy.integrate import solve_ivp

        vx, vy, w, h = s
        z = np.array([0.0, self.reach + h, vx, vy, w])
        ncol = 4  # always: the tangent's error control resolves the friction's kinks
        phi = np.zeros((5, 4))
        phi[1, 3] = 1.0  # y = R + r + height
        phi[2, 0] = phi[3, 1] = phi[4, 2] = 1.0
        n = len(self.cen)
        modes = np.zeros(n, dtype=np.int64)
        for j in range(n):
            xi, xid = self._contact(z, j)[:2]
            if xi > 0.0 or (xi == 0.0 and xid > 0.0):
                modes[j] = ACTIVE
        atol = np.concatenate([self.atol5, self.atol_tangent]) if ncol else self.atol5
        t, t_end, x_end = 0.0, MAP_MAX_TIME, self.pitch
        guard, t_guard = None, 0.0
        while True:
            Y = np.concatenate([z, phi.ravel()]) if ncol else z.copy()
            evs, kinds = self._events(modes, x_end, guard, t_guard)
            m_ = modes.copy()
            sol = solve_ivp(lambda _t, y, m_=m_: _rhs(y, m_, self.cen, self.prm, ncol),
                            (t, t_end), Y, method="DOP853", rtol=self.rtol, atol=atol[:len(Y)],
                            events=evs, max_step=np.inf if m_.any() else self.flight_step)
            if sol.status == -1:
                raise OrbitError(f"The exact map's integration failed: {sol.message}")
            for (kind, j), ye in zip(kinds, sol.y_events):
                if kind != "extremum":
                    continue
                for y in ye:  # an overlap's local extremum: how near it came to grazing
                    xi = self._contact(y, j)[0]
                    tally[3] = min(tally[3], abs(xi))
                    if (xi > 0.0) != bool(m_[j]):
                        raise OrbitError(
                            f"From the section state {tuple(map(float, s))} a contact with "
                            f"line ball {j} {'began and ended' if xi > 0 else 'ended and began'}"
                            f" within one step (overlap {xi:.3g} m at its extremum): a grazing "
                            "contact, where the map is not smooth.")
            if sol.status == 0:
                raise OrbitError(
                    f"From the section state (v_x, v_y, omega, height) = {tuple(map(float, s))} "
                    f"the ball did not reach the next line-ball top in {MAP_MAX_TIME:g} s "
                    "(it is stopping): no periodic orbit through this state.")
            # the terminal event that ended the segment: the one at the segment's end time
            t1 = sol.t[-1]
            kind, j, Ye = [(kind, j, ye[-1]) for (kind, j), te, ye in zip(kinds, sol.t_events,
                                                                        sol.y_events)
                           if len(te) and te[-1] == t1 and kind != "extremum"][0]
            z = Ye[:5].copy()
            if ncol:
                phi = Ye[5:].reshape(5, 4).copy()
            t = t1
            tally[0] += 1
            if tally[0] > MAX_EVENTS:
                raise OrbitError(f"From the section state {tuple(map(float, s))} the exact map "
                                 f"met more than {MAX_EVENTS} events in one pitch.")
            if kind in ("switch", "normal"):  # a kink of the friction: S = I, go on
                # the side entered: the function's sign a short Euler step on
                fun = self._switch_fun(j) if kind == "switch" else self._normal_fun(j)
                probe = z + self.probe * _real_field(z, modes, self.cen, self.prm)
                guard, t_guard = ((kind, j), math.copysign(1.0, fun(t1, probe))), t1
                continue
            if kind == "section":
                f = _real_field(z, modes, self.cen, self.prm)
                if ncol:
                    phi = phi - np.outer(f, phi[0]) / f[0]  # the arrival time's variation
                jac = phi[[2, 3, 4, 1]] if ncol else None
                return np.array([z[2], z[3], z[4], z[1] - self.reach]), t, jac
            if kind == "back":
                raise OrbitError(
                    f"From the section state {tuple(map(float, s))} the ball rolled back over "
                    "line ball 0: the exact map follows one pitch downhill only.")
            if guard is not None and guard[0] == ("xi", j) and t1 - t_guard <= 2.0 * self.skip:
                raise OrbitError(
                    f"From the section state {tuple(map(float, s))} the exact map met a "
                    f"contact's {kind} {t1 - t_guard:.2g} s after its last event: a grazing "
                    "contact, where the map is not smooth.")
            guard, t_guard = (("xi", j), 1.0 if kind == "onset" else -1.0), t1
            f_minus = _real_field(z, modes, self.cen, self.prm)
            xid = self._contact(z, j)[1]
            modes[j] = ACTIVE if kind == "onset" else INACTIVE
            tally[1 if kind == "onset" else 2] += 1
            f_plus = _real_field(z, modes, self.cen, self.prm)
            # the depth of the extremum this crossing is near: xidot^2 / (2 |xiddot|)
            dx, dy = z[0] - self.cen[j], z[1]
            d = math.hypot(dx, dy)
            xidd = -((f_minus[2] * dx + f_minus[3] * dy) / d
                     + (z[2] ** 2 + z[3] ** 2 - xid ** 2) / d)
            tally[3] = min(tally[3], xid * xid / (2.0 * max(abs(xidd), 1e-300)))
            grad = np.array([-dx / d, -dy / d, 0.0, 0.0, 0.0])
            salt = saltation_matrix(f_minus, f_plus, grad)
            tally[4] = max(tally[4], float(np.linalg.norm(salt - np.eye(5), 2)))
            phi = salt @ phi
            if any(self._contact(z, jj)[0] > self.xi_stop for jj in range(n) if modes[jj]):
                raise OrbitError("The ball pressed more than 0.1 r into a line ball: the "
                                 "exact map stops there.")


def scaled_map(emap: ExactMap, scale: np.ndarray, period: int, count: list | None = None):
    """(P, DP): the exact map P^period and its tangent Jacobian in the scaled coordinates
    u = s / scale (`state_scale`), each evaluation counted in `count[0]` (pitches)."""
    def run(u):
        if count is not None:
            count[0] += period
        return emap(np.asarray(u) * scale, period)

    def P(u):
        return run(u).state / scale

    def DP(u):
        got = run(u)
        return got.state / scale, got.jacobian * scale[None, :] / scale[:, None], got
    return P, DP


#: The exact map's finite-difference checks of the tangent Jacobian: the issue's pair of steps
#: (scaled); more steps are more evidence, each costs 8 maps.
EXACT_FD_STEPS = (1e-2, 1e-4)
