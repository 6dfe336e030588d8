"""The paper's e_n = 0 rolling theory: closed forms and the iterated rolling model of section IV.

Every function here is a pure function of the geometry (Phi = R/r, epsilon), the inclination
(sin theta) and, where a time scale enters, the line-ball radius r and gravity g; nothing is
simulated.  `rolling_model` iterates the paper's rolling model (eqs. (motion) and (boundary))
to its steady state, exactly as the paper obtains its theoretical mean velocity (Fig. 12);
`summary` collects everything for the CLI (``bumpyline theory``).

Units are SI throughout: lengths in m, times in s, angular rates in 1/s (rad/s), angles in
rad unless a name ends in ``_deg``.  Every public function checks its inputs once and raises
`ParameterError` (the package's `ValueError`, which the CLI turns into one line and exit 2)
with one line naming the parameter, the allowed range and the value, e.g.
"The 'phi' parameter of theory must be a float in the range (0, inf). Got -1.0 instead."

Paper: S. Dippel, G. G. Batrouni and D. E. Wolf, "Collision-induced friction in the motion of
a single particle on a bumpy inclined line", Phys. Rev. E 54, 6845 (1996).  Equations are
named by their LaTeX labels; the numbers in brackets are counted in the preprint's source:
(slide) [11], (omega) [14], (ekin) [16], (energies) [18], (motion) [19], (boundary) [26],
e_t [30], (steady) [31], (stop) [32], the implicit theta_AB condition [33], (phase) [34];
gamma_max is the unlabelled eq. [9] of section III.B.

The model (section IV)
----------------------
The ball (radius R = Phi r, a sphere, J = 2/5 M R^2) rolls without slipping and without ever
leaving the line (e_n = 0, mu large).  On one line ball its centre moves on a circle of
radius R + r; the impact angle gamma is measured from the line's normal, negative on the
uphill side.  It runs from -gamma_max to +gamma_max, where it touches the next line ball at
-gamma_max.  Gravity gives eq. (motion), gamma'' = 5/7 g/(R+r) sin(gamma + theta); the
completely inelastic, perfectly rough transfer to the next ball keeps only the tangential
velocity v_i cos(2 gamma_max) and redistributes spin, eq. (boundary): gamma_dot -> e_t
gamma_dot with e_t^2 = (5 cos^2(2 gamma_max) + 2)/7.

Why the iteration always has a stable fixed point (no runaway)
---------------------------------------------------------------
Energy conservation on one ball (eq. (energies)) gives the exit rate in closed form,
gamma_dot^2(+gamma_max) = gamma_dot^2(-gamma_max) + C with C = 20/7 g/(R+r) sin(gamma_max)
sin(theta) >= 0.  The map over one ball is therefore, for u = gamma_dot^2 at -gamma_max,
u -> e_t^2 (u + C): affine with slope e_t^2 < 1 for every theta, including theta > gamma_max
where the ball accelerates everywhere on every ball.  It contracts geometrically (rate e_t^2
per ball: 0.62 at Phi = 1.5, 0.83 at Phi = 3) onto u* = e_t^2 C/(1 - e_t^2), which is
eq. (steady).  The iteration can thus never run away; `RollingModelResult.runaway` is a guard
that stays False.  What does fail at large theta is the model's own assumption of permanent
contact: the normal load M (g cos(gamma + theta) - (R+r) gamma_dot^2) turns negative near
+gamma_max (reported as `min_normal_load` and `contact_lost`; this diagnostic is ours, not the
paper's), i.e. the real ball would take off, the onset of the jumping regime C.

Trapping threshold: iterated model versus eq. (phase)
-----------------------------------------------------
From a start above the steady state, u decreases monotonically towards u*.  For theta <
gamma_max the slowest point on a ball is the hilltop gamma = -theta, passed iff u exceeds
eq. (stop).  So the iterated model is trapped iff u* is below eq. (stop), which is precisely
the condition the paper solves for theta_AB: the two thresholds are the same number.
Measured by bisection on the iteration (default start, tol = 1e-10, solver rtol = 1e-12) the
trapping threshold lies below eq. (phase) by 6e-13 (Phi = 1.5), 8e-12 (2.0), 1.4e-11 (2.25),
1.5e-11 (2.5) and 9e-12 (3.0), relative: the solver's resolution (during the slow creep over
the hilltop DOP853 overestimates the energy gained per ball by up to 2e-11).  The tests check a
margin of 1e-9.  Just above theta_AB the model's mean velocity goes to zero, slowly (the time
to creep over the hilltop diverges logarithmically; 1.4 cm/s at sin theta = (1 + 1e-6)
sin theta_AB, 3.5 cm/s at 1.01 sin theta_AB for Phi = 2.25), whereas the simulations keep an
offset v_0 ~ 4 cm/s (paper eq. (eq1)).

Steady-state test, and where it is ill-conditioned
--------------------------------------------------
A ball is steady when the per-ball traversal time T and the entry rate both change by less
than `tol` (relative) from one ball to the next.  Near theta_AB, T(u) diverges
logarithmically, so floating-point noise in u (~1e-15) is amplified into T (measured 7e-8
relative at sin theta = (1 + 1e-9) sin theta_AB, Phi = 2.25, where the iteration settles into
a 3-cycle instead of converging; exactly at theta_AB the slow creep over the hilltop leaves
a per-ball error of up to 2e-12 in the entry rate and 1e-2 in T).  The iteration therefore
also stops as steady once the entry rate no longer moves systematically: it stands still, or
it changes by at most 1e-11 relative (ten times the solver's rtol) and reverses direction
(noise, not the monotone approach, which never reverses).  A plain "change below 1e-11"
fallback would stop the approach early and shift the trapping threshold by ~1e-10.  The
achieved precision of T is reported as `time_residual`.  Away from
theta_AB the relative distance to the fixed point left by the criterion is about
tol e_t^2/(1 - e_t^2) (a few tol for Phi <= 3, but growing like 1/gamma_max^2 for large Phi).

Disordered line
---------------
For a line with gaps drawn uniformly from [0, epsilon_max] the paper estimates the mean
velocity with gamma_max at the mean spacing, epsilon = epsilon_max / 2
(`mean_epsilon_disordered`), and it finds the A-B boundary of the disordered line set by the
widest gaps, i.e. by epsilon = epsilon_max (section III.A, Fig. 4).  Every function takes
`epsilon`; pass the one appropriate to the quantity.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from scipy.integrate import solve_ivp

from ._json import jsonable
from .scenario import ParameterError, check_int, check_real

__all__ = [
    "G_EARTH",
    "R_DEFAULT",
    "RollingModelResult",
    "gamma_max",
    "transfer_factor",
    "gamma_ddot",
    "gamma_dot_sq",
    "steady_gamma_dot_sq",
    "stop_gamma_dot_sq",
    "sin_theta_AB",
    "slip_threshold_mu",
    "rolls_without_slip",
    "mean_epsilon_disordered",
    "default_gamma_dot0",
    "rolling_model",
    "summary",
]

G_EARTH = 9.81
"""Gravitational acceleration used by the paper, m/s^2."""

R_DEFAULT = 5e-3
"""Radius r of the line balls in the paper's simulations, m (section II)."""

_OWNER = "theory"

#: Relative tolerance of solve_ivp (DOP853) on one line ball.  Absolute tolerances are this
#: times 1e-2 of the natural scales gamma_max and sqrt(g/(R+r)).
_SOLVER_RTOL = 1e-12

#: The entry rate is at its fixed point to the solver's accuracy once it changes by less than
#: this (relative) from one ball to the next: ten times _SOLVER_RTOL.  At theta = theta_AB the
#: per-ball energy gain carries a measured error of up to 2e-11 and the entry rate wanders by
#: 2e-12 from ball to ball.  Used only when T is too ill-conditioned to settle.
_STALL = 1e-11

#: A ball that neither reaches +gamma_max nor turns back within this many natural time units
#: sqrt((R+r)/g) is balanced on the hilltop and counted as trapped.
_MAX_TIME_UNITS = 1e6


# --------------------------------------------------------------------------------------------
# Input checks (one message format for the whole package)
# --------------------------------------------------------------------------------------------


def _real(name, value, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
    return check_real(_OWNER, name, value, lo, hi, lo_open=lo_open, hi_open=hi_open)


def _phi(phi) -> float:
    return _real("phi", phi, 0.0, None, lo_open=True)


def _geometry(phi, epsilon) -> tuple[float, float]:
    """Check Phi and epsilon together: the ball must not fit through the gap."""
    phi = _phi(phi)
    epsilon = _real("epsilon", epsilon, 0.0, phi, hi_open=True)  # else it falls through
    if not (1.0 + epsilon) / (1.0 + phi) < 1.0:  # epsilon < phi, but 1 + phi rounds to 1
        raise ParameterError(
            f"The 'phi' parameter of {_OWNER} must be a float large enough that 1 + phi "
            f"differs from 1 + epsilon in floating point (phi > {2.3e-16 * (1 + epsilon):.2g}"
            f"). Got {phi!r} instead."
        )
    return phi, epsilon


def _sin_theta(sin_theta) -> float:
    return _real("sin_theta", sin_theta, 0.0, 1.0, hi_open=True)


def _positive(name, value) -> float:
    return _real(name, value, 0.0, None, lo_open=True)


def _angle(name, value) -> float:
    return _real(name, value, -math.pi / 2, math.pi / 2)


# --------------------------------------------------------------------------------------------
# Unchecked kernels (floats in, floats out)
# --------------------------------------------------------------------------------------------


def _gmax(phi: float, epsilon: float) -> float:
    return math.asin((1.0 + epsilon) / (1.0 + phi))


def _et2(gm: float) -> float:
    return (5.0 * math.cos(2.0 * gm) ** 2 + 2.0) / 7.0


def _one_minus_et2(gm: float) -> float:
    # 1 - e_t^2 = 5 sin^2(2 gamma_max) / 7, without the cancellation of 1 - _et2(gm), which
    # is exactly 0 in floating point for gamma_max < 1e-8 (Phi > 1e8)
    return 5.0 / 7.0 * math.sin(2.0 * gm) ** 2


def _u_steady(gm: float, sin_theta: float, length: float, g: float) -> float:
    d = _one_minus_et2(gm)
    if d == 0.0:  # gamma_max below 1e-154: no loss at a transfer, so no steady rate
        return math.inf if sin_theta > 0.0 else 0.0
    return 20.0 / 7.0 * g / length * _et2(gm) / d * math.sin(gm) * sin_theta


def _u_stop(gm: float, theta: float, length: float, g: float) -> float:
    if theta >= gm:
        return 0.0
    return 10.0 / 7.0 * g / length * (1.0 - math.cos(theta - gm))


#: Below this gamma_max (rad) eq. (phase) is evaluated by its series, 5/7 gamma_max^3: the
#: relative error of the series is about gamma_max^2 (1e-10 here), and the closed form loses
#: digits to cancellation as gamma_max -> 0 (all of them by gamma_max ~ 1e-8).
_SMALL_GMAX = 1e-5


def _sin_theta_ab(gm: float) -> float:
    if gm < _SMALL_GMAX:
        return 5.0 / 7.0 * gm**3
    et2 = _et2(gm)
    et = math.sqrt(et2)
    d = _one_minus_et2(gm)
    a = (1.0 + et2) / d
    s, c = math.sin(gm), math.cos(gm)
    # a - 2 e_t c / (1 - e_t^2) = (1 + e_t^2 - 2 e_t c) / (1 - e_t^2), its numerator summed
    # without cancellation: (1 - e_t)^2 + 2 e_t (1 - c), 1 - e_t = d / (1 + e_t),
    # 1 - c = 2 sin^2(gamma_max / 2)
    num = (d / (1.0 + et)) ** 2 + 4.0 * et * math.sin(0.5 * gm) ** 2
    return s / (a * a * s * s + c * c) * (num / d)


def _normal_load(gm: float, theta: float, u_entry: float, length: float, g: float) -> float:
    # N/(M g) = cos(gamma+theta) - (R+r) gamma_dot^2 / g, with gamma_dot^2 from eq. (energies);
    # its minimum on [-gamma_max, gamma_max] is at +gamma_max since 0 <= theta < pi/2.
    return (
        17.0 / 7.0 * math.cos(theta + gm)
        - 10.0 / 7.0 * math.cos(theta - gm)
        - length * u_entry / g
    )


# --------------------------------------------------------------------------------------------
# Closed forms
# --------------------------------------------------------------------------------------------


def gamma_max(phi: float, epsilon: float = 0.0) -> float:
    """Largest impact angle on one line ball, rad (paper, section III.B, eq. [9]).

    gamma_max = arcsin((1 + epsilon) / (1 + Phi)): at +gamma_max on line ball k the moving
    ball touches line ball k+1 at -gamma_max.

    Parameters
    ----------
    phi : float
        Size ratio Phi = R/r, dimensionless, in (0, inf).
    epsilon : float, default 0.0
        Gap between neighbouring line balls in units of 2 r (the gap is 2 epsilon r, m),
        dimensionless, in [0, phi): a wider gap lets the ball fall through.

    Returns
    -------
    float
        gamma_max, rad, in (0, pi/2).

    Raises
    ------
    ParameterError
        A ValueError: if phi <= 0, epsilon < 0, either is not finite, or (1+epsilon)/(1+phi) >= 1.
    """
    phi, epsilon = _geometry(phi, epsilon)
    return _gmax(phi, epsilon)


def transfer_factor(phi: float, epsilon: float = 0.0) -> float:
    """Tangential transfer factor e_t of the move to the next line ball (eq. (boundary)).

    e_t = sqrt((5 cos^2(2 gamma_max) + 2) / 7).  At the completely inelastic (e_n = 0),
    perfectly rough transfer at -gamma_max the normal velocity v_i sin(2 gamma_max) is lost,
    the tangential one drops to v_i cos(2 gamma_max), and friction shares the unchanged spin
    omega_i = v_i / R (eq. (omegai)) with the translation until v_f = omega_f R (eq. (omegaf)),
    with the kinetic energy (eq. (ekin), J = 2/5 M R^2) conserved:
    v_i^2 cos^2(2 gamma_max)/2 + J omega_i^2 / (2 M) = 7/10 v_f^2.  Then gamma_dot -> e_t
    gamma_dot since v_t = (R+r) gamma_dot.

    Parameters
    ----------
    phi : float
        Size ratio Phi = R/r, dimensionless, in (0, inf).
    epsilon : float, default 0.0
        Gap in units of 2 r, dimensionless, in [0, phi).

    Returns
    -------
    float
        e_t, dimensionless, in [sqrt(2/7), 1).
    """
    phi, epsilon = _geometry(phi, epsilon)
    return math.sqrt(_et2(_gmax(phi, epsilon)))


def gamma_ddot(
    gamma: float,
    phi: float,
    sin_theta: float,
    epsilon: float = 0.0,
    r: float = R_DEFAULT,
    g: float = G_EARTH,
) -> float:
    """Angular acceleration of the rolling ball on one line ball, 1/s^2 (eq. (motion)).

    gamma'' = 5/7 g/(R+r) sin(gamma + theta), R = phi r.  The 5/7 is 1/(1 + J/(M R^2)) for a
    sphere rolling without slip (eq. (ekin)).

    Parameters
    ----------
    gamma : float
        Impact angle, rad, in [-gamma_max, gamma_max] (negative on the uphill side).
    phi : float
        Size ratio Phi = R/r, in (0, inf).
    sin_theta : float
        Sine of the inclination, in [0, 1).
    epsilon : float, default 0.0
        Gap in units of 2 r, in [0, phi).
    r : float, default 5e-3
        Line-ball radius, m, in (0, inf).
    g : float, default 9.81
        Gravitational acceleration, m/s^2, in (0, inf).

    Returns
    -------
    float
        d^2 gamma / dt^2, 1/s^2.
    """
    phi, epsilon, sin_theta, r, g, gm = _model_inputs(phi, sin_theta, epsilon, r, g)
    gamma = _on_ball(gamma, gm)
    return 5.0 / 7.0 * g / ((1.0 + phi) * r) * math.sin(gamma + math.asin(sin_theta))


def gamma_dot_sq(
    gamma: float,
    gamma_dot_entry: float,
    phi: float,
    sin_theta: float,
    epsilon: float = 0.0,
    r: float = R_DEFAULT,
    g: float = G_EARTH,
) -> float:
    """Squared angular rate on one line ball from energy conservation, 1/s^2 (eq. (energies)).

    With E_kin^0 = 7/10 M (R+r)^2 gamma_dot_entry^2 and E_pot^0 = M g (R+r) cos(theta -
    gamma_max) at the start -gamma_max,
    gamma_dot^2(gamma) = gamma_dot_entry^2 + 10/7 g/(R+r) (cos(theta - gamma_max)
    - cos(gamma + theta)).  A negative value means the ball turns back before `gamma`.

    Parameters
    ----------
    gamma : float
        Impact angle, rad, in [-gamma_max, gamma_max].
    gamma_dot_entry : float
        Angular rate at -gamma_max right after the transfer, 1/s, in [0, inf).
    phi, sin_theta, epsilon, r, g
        As in `gamma_ddot`.

    Returns
    -------
    float
        gamma_dot^2 at `gamma`, 1/s^2.
    """
    phi, epsilon, sin_theta, r, g, gm = _model_inputs(phi, sin_theta, epsilon, r, g)
    gamma = _on_ball(gamma, gm)
    w0 = _real("gamma_dot_entry", gamma_dot_entry, 0.0, None)
    theta = math.asin(sin_theta)
    length = (1.0 + phi) * r
    return w0 * w0 + 10.0 / 7.0 * g / length * (math.cos(theta - gm) - math.cos(gamma + theta))


def steady_gamma_dot_sq(
    phi: float,
    sin_theta: float,
    epsilon: float = 0.0,
    r: float = R_DEFAULT,
    g: float = G_EARTH,
) -> float:
    """Steady-state squared entry rate gamma_dot^2(-gamma_max), 1/s^2 (eq. (steady)).

    gamma_dot^2(-gamma_max) = 20/7 g/(R+r) e_t^2/(1 - e_t^2) sin(gamma_max) sin(theta): the
    fixed point of one ball (eq. (energies)) followed by one transfer (eq. (boundary)).  It is
    the steady state of `rolling_model` whenever that model is not trapped.

    Parameters
    ----------
    phi, sin_theta, epsilon, r, g
        As in `gamma_ddot`.

    Returns
    -------
    float
        gamma_dot^2 at -gamma_max in the steady state, 1/s^2.
    """
    phi, epsilon, sin_theta, r, g, gm = _model_inputs(phi, sin_theta, epsilon, r, g)
    return _u_steady(gm, sin_theta, (1.0 + phi) * r, g)


def stop_gamma_dot_sq(
    phi: float,
    sin_theta: float,
    epsilon: float = 0.0,
    r: float = R_DEFAULT,
    g: float = G_EARTH,
) -> float:
    """Smallest squared entry rate that carries the ball over the hilltop, 1/s^2 (eq. (stop)).

    gamma_dot^2(-gamma_max) = 10/7 g/(R+r) (1 - cos(theta - gamma_max)): the ball then just
    reaches the hilltop gamma = -theta with zero rate.  For theta >= gamma_max the hilltop is
    not on the ball (every gamma + theta >= 0, the ball accelerates all the way) and 0.0 is
    returned: any positive entry rate passes.  (The paper only uses theta < gamma_max.)

    Parameters
    ----------
    phi, sin_theta, epsilon, r, g
        As in `steady_gamma_dot_sq`.

    Returns
    -------
    float
        Threshold gamma_dot^2 at -gamma_max, 1/s^2.
    """
    phi, epsilon, sin_theta, r, g, gm = _model_inputs(phi, sin_theta, epsilon, r, g)
    return _u_stop(gm, math.asin(sin_theta), (1.0 + phi) * r, g)


def sin_theta_AB(phi: float, epsilon: float = 0.0) -> float:
    """Sine of the A-B phase boundary theta_AB of the rolling model (eq. (phase)).

    Setting eq. (steady) equal to eq. (stop) gives the implicit condition
    2 e_t^2/(1 - e_t^2) sin(gamma_max) sin(theta_AB) = 1 - cos(theta_AB - gamma_max),
    solved by the paper's closed form

        sin theta_AB = sin(gamma_max) / (A^2 sin^2(gamma_max) + cos^2(gamma_max))
                       * (A - 2 e_t/(1 - e_t^2) cos(gamma_max)),   A = (1 + e_t^2)/(1 - e_t^2).

    Squaring produced a second root (the "+" sign); it does not solve the unsquared condition
    and is not returned.  theta_AB < gamma_max always.  Below theta_AB `rolling_model` is
    trapped, above it it is steady.  The paper calls it a lower limit of the simulated
    boundary.  Independent of r and g.

    Parameters
    ----------
    phi : float
        Size ratio Phi = R/r, in (0, inf).
    epsilon : float, default 0.0
        Gap in units of 2 r, in [0, phi).  For a disordered line use epsilon_max (the deepest
        traps set the boundary, paper section III.A).

    Returns
    -------
    float
        sin(theta_AB), dimensionless.
    """
    phi, epsilon = _geometry(phi, epsilon)
    return _sin_theta_ab(_gmax(phi, epsilon))


def slip_threshold_mu(sin_theta: float, gamma: float) -> float:
    """Friction coefficient needed to roll without slipping at impact angle gamma (eq. (slide)).

    mu_min = 2/7 |tan(theta + gamma)|, from |F_s| = 2/7 M |g . s| for a rolling sphere and
    |F_n| = M g cos(theta + gamma).  As in the paper the centripetal reduction of the normal
    force, M (R+r) gamma_dot^2, is neglected (slow rolling); it would raise the threshold.

    Parameters
    ----------
    sin_theta : float
        Sine of the inclination, in [0, 1).
    gamma : float
        Impact angle, rad, in [-pi/2, pi/2].

    Returns
    -------
    float
        The threshold Coulomb coefficient, dimensionless.
    """
    sin_theta = _sin_theta(sin_theta)
    gamma = _angle("gamma", gamma)
    return 2.0 / 7.0 * abs(math.tan(math.asin(sin_theta) + gamma))


def rolls_without_slip(mu: float, sin_theta: float, gamma: float) -> bool:
    """Whether a ball with Coulomb coefficient mu rolls without slip at gamma (eq. (slide)).

    True iff mu > 2/7 |tan(theta + gamma)| (strict, as in the paper); see
    `slip_threshold_mu`.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient, dimensionless, in [0, inf).
    sin_theta, gamma
        As in `slip_threshold_mu`.

    Returns
    -------
    bool
    """
    mu = _real("mu", mu, 0.0, None)
    return bool(mu > slip_threshold_mu(sin_theta, gamma))


def mean_epsilon_disordered(epsilon_max: float) -> float:
    """Mean spacing of a disordered line, epsilon_max / 2 (paper, section IV).

    The gaps are uniform on [0, epsilon_max] (section II); the paper estimates the mean
    velocity of a disordered line with gamma_max at this mean epsilon (gamma_max of the mean,
    not the mean of gamma_max).  For the A-B boundary use epsilon_max instead: the
    simulated boundary of the disordered line coincides with that of a regular line with
    epsilon = epsilon_max (section III.A, Fig. 4).

    Parameters
    ----------
    epsilon_max : float
        Largest gap in units of 2 r, dimensionless, in [0, inf).

    Returns
    -------
    float
        The mean epsilon, dimensionless.
    """
    return 0.5 * _real("epsilon_max", epsilon_max, 0.0, None)


# --------------------------------------------------------------------------------------------
# The iterated rolling model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RollingModelResult:
    """Outcome of `rolling_model`: the steady state of the e_n = 0 rolling model, SI units.

    Exactly one of `steady`, `trapped`, `runaway` is True, unless `max_balls` ran out first
    (all three False; the numbers then describe the last ball crossed).

    Attributes
    ----------
    phi, sin_theta, epsilon, r, g : float
        The inputs (dimensionless, dimensionless, dimensionless, m, m/s^2).
    mean_velocity : float
        Mean velocity along the line, m/s: the pitch 2 r (1 + epsilon) divided by
        `time_per_ball`.  This is the time average of v_x, the paper's v-bar, the quantity to
        compare with the simulation's mean v_x (Figs. 2, 3, 12).  0.0 when trapped.
    mean_tangential_velocity : float
        Time average of the centre's speed along its arc, (R+r) gamma_dot, over one ball, m/s:
        (R+r) 2 gamma_max / time_per_ball.  By eq. (omega) it equals the mean omega R, the
        quantity of Fig. 11b.  It exceeds `mean_velocity` by gamma_max / sin(gamma_max).  0.0
        when trapped.
    trapped : bool
        The ball turned back (gamma_dot = 0 before +gamma_max): regime A.
    steady : bool
        A steady state was reached (see the module docstring for the test).
    runaway : bool
        The entry rate kept growing above the eq. (steady) fixed point when `max_balls` ran
        out.  Cannot happen in this model (the one-ball map is a contraction); a guard.
    gamma_dot_entry : float
        Entry rate gamma_dot(-gamma_max) right after the last transfer, 1/s: the steady value
        (compare `steady_gamma_dot_sq`), or, when trapped, the entry rate on the ball where
        the ball turned back.
    gamma_dot_exit : float
        Rate at +gamma_max just before the transfer, 1/s (gamma_dot_entry / e_t when steady);
        NaN when trapped.
    time_per_ball : float
        Steady traversal time of one line ball, s; inf when trapped.
    n_balls : int
        Line balls completely crossed by the iteration (the trapping ball not included).
    time_residual : float
        |T_n - T_(n-1)| / T_n on the last ball: the achieved relative precision of
        `time_per_ball` and of both velocities; NaN when trapped.
    min_normal_load : float
        Smallest normal force N / (M g) on one ball in the steady state, dimensionless
        (N = M (g cos(gamma + theta) - (R+r) gamma_dot^2), minimal at +gamma_max; not in the
        paper).  NaN when trapped.
    contact_lost : bool
        min_normal_load < 0: the steady state needs a pulling contact, so the model's
        permanent-contact assumption fails (the real ball would fly off).
    """

    phi: float
    sin_theta: float
    epsilon: float
    r: float
    g: float
    mean_velocity: float
    mean_tangential_velocity: float
    trapped: bool
    steady: bool
    runaway: bool
    gamma_dot_entry: float
    gamma_dot_exit: float
    time_per_ball: float
    n_balls: int
    time_residual: float
    min_normal_load: float
    contact_lost: bool


def _model_inputs(phi, sin_theta, epsilon, r, g):
    phi, epsilon = _geometry(phi, epsilon)
    sin_theta = _sin_theta(sin_theta)
    r = _positive("r", r)
    g = _positive("g", g)
    return phi, epsilon, sin_theta, r, g, _gmax(phi, epsilon)


def _on_ball(gamma, gm):
    return _real("gamma", gamma, -gm, gm)  # [-gamma_max, gamma_max]


def default_gamma_dot0(phi, sin_theta, epsilon=0.0, r=R_DEFAULT, g=G_EARTH) -> float:
    """The "very high" starting rate of `rolling_model`, 1/s.

    10 sqrt(max(u*, g/(R+r))) with u* from eq. (steady): at least ten times the steady entry
    rate and at least ten natural rates sqrt(g/(R+r)) (so also at theta = 0, where u* = 0).
    It scales like r^(-1/2) at fixed Phi, epsilon, theta, so the iteration is scale-free.

    Parameters
    ----------
    phi, sin_theta, epsilon, r, g
        As in `steady_gamma_dot_sq` (dimensionless, dimensionless, dimensionless, m, m/s^2).

    Returns
    -------
    float
        gamma_dot at -gamma_max on the first ball, 1/s.
    """
    phi, epsilon, sin_theta, r, g, gm = _model_inputs(phi, sin_theta, epsilon, r, g)
    return _default_w0(gm, sin_theta, (1.0 + phi) * r, g)


def _default_w0(gm, sin_theta, length, g):
    return 10.0 * math.sqrt(max(_u_steady(gm, sin_theta, length, g), g / length))


def rolling_model(
    phi: float,
    sin_theta: float,
    epsilon: float = 0.0,
    r: float = R_DEFAULT,
    g: float = G_EARTH,
    gamma_dot0: float | None = None,
    tol: float = 1e-10,
    max_balls: int = 10000,
) -> RollingModelResult:
    """Iterate the paper's rolling model ball by ball to its steady state (section IV).

    As the paper does it: start at -gamma_max with a very high rate, integrate eq. (motion)
    gamma'' = 5/7 g/(R+r) sin(gamma + theta) to +gamma_max, apply eq. (boundary)
    gamma_dot -> e_t gamma_dot, restart at -gamma_max on the next ball, until the ball rolls
    back (trapped, regime A) or is steady.  In pseudocode::

        w = gamma_dot0                       # rate at -gamma_max, 1/s
        for n in 1, 2, ..., max_balls:
            integrate (gamma, gamma_dot) from (-gamma_max, w), events:
                gamma = +gamma_max (upwards)      -> T_n, w_exit
                gamma_dot = 0 (downwards)         -> trapped: return
            w_next = e_t * w_exit                 # eq. (boundary)
            if |T_n - T_(n-1)| <= tol T_n and |w_next - w| <= tol w:  steady: return
            if w_next == w, or |w_next - w| <= 1e-11 w and w reverses direction:
                steady                            # T ill-conditioned near theta_AB
            w = w_next
        # max_balls exhausted: runaway if w still grows above the eq. (steady) value

    The integration is scipy's solve_ivp (DOP853, rtol = 1e-12) in SI units.  The map over
    one ball is the contraction u -> e_t^2 (u + C) in u = gamma_dot^2 (module docstring), so
    the steady state is eq. (steady) and it is unique; it is approached at the rate e_t^2 per
    ball (about 100 balls from the default start for Phi = 2.25).

    Parameters
    ----------
    phi : float
        Size ratio Phi = R/r, dimensionless, in (0, inf).  R = phi r.
    sin_theta : float
        Sine of the inclination theta, in [0, 1).  theta > gamma_max is allowed: the ball
        then accelerates everywhere on a ball, yet the iteration still converges (see
        `RollingModelResult.contact_lost` for where the model stops being physical).
    epsilon : float, default 0.0
        Gap in units of 2 r, in [0, phi).  For a disordered line the paper uses the mean,
        `mean_epsilon_disordered(epsilon_max)`.
    r : float, default 5e-3
        Line-ball radius, m, in (0, inf).  At fixed Phi, epsilon, theta the velocities scale
        exactly with sqrt(r) (paper, Fig. 14).
    g : float, default 9.81
        Gravitational acceleration, m/s^2, in (0, inf).
    gamma_dot0 : float or None, default None
        Starting rate at -gamma_max on the first ball, 1/s, in (0, inf).  None: the paper's
        "arbitrary and very high" start, 10 sqrt(max(u*, g/(R+r))) with u* of eq. (steady)
        (`default_gamma_dot0`).  A start below the eq. (stop) threshold, or any start when
        theta < theta_AB, ends trapped.
    tol : float, default 1e-10
        Relative change of the per-ball time and entry rate that counts as steady, in
        [1e-11, 0.1] (below 1e-11 the solver, rtol = 1e-12, cannot resolve the change).
    max_balls : int, default 10000
        Largest number of line balls to iterate, in [2, 10**8].

    Returns
    -------
    RollingModelResult
        `mean_velocity` is the quantity to compare with the simulation's mean v_x.
    """
    phi, epsilon, sin_theta, r, g, gm = _model_inputs(phi, sin_theta, epsilon, r, g)
    length = (1.0 + phi) * r
    if gamma_dot0 is None:
        w = _default_w0(gm, sin_theta, length, g)
    else:
        w = _positive("gamma_dot0", gamma_dot0)
    tol = _real("tol", tol, 1e-11, 0.1)
    max_balls = check_int(_OWNER, "max_balls", max_balls, 2, 10**8)
    et, w_scale = _transfer_and_scale(phi, epsilon, r, g, gm, length, w)
    theta = math.asin(sin_theta)
    cross = _ball_crossing(theta, gm)
    w = w / w_scale

    def result(**kw) -> RollingModelResult:
        return RollingModelResult(phi=phi, sin_theta=sin_theta, epsilon=epsilon, r=r, g=g, **kw)

    t_prev = math.nan
    w_prev_growth = 0.0
    for n in range(1, max_balls + 1):
        crossed = cross(w)
        if crossed is None:  # turned back, or balanced on the hilltop
            return result(**_TRAPPED, n_balls=n - 1, gamma_dot_entry=w * w_scale)
        t_ball, w_exit = crossed
        w_next = et * w_exit
        dw = abs(w_next - w) / w
        dt_rel = abs(t_ball - t_prev) / t_ball if n > 1 else math.inf
        # The fallback for an ill-conditioned T: the entry rate no longer moves systematically
        # (it stands still, or it reverses direction within the solver's noise).  A mere
        # "small change" would cut the monotone approach short and bias theta_AB by ~1e-10.
        stalled = n > 1 and (
            w_next == w or (dw <= _STALL and (w_next - w) * w_prev_growth < 0.0)
        )
        done = (dt_rel <= tol and dw <= tol) or stalled
        if done or n == max_balls:
            u_star = _u_steady(gm, sin_theta, length, g) / (w_scale * w_scale)
            runaway = (not done) and w_next > w and w_next * w_next > u_star * (1.0 + 1e-9)
            runaway = runaway and w_prev_growth > 0.0
            load = _normal_load(gm, theta, (w * w_scale) ** 2, length, g)
            return result(  # back to SI units
                mean_velocity=2.0 * r * (1.0 + epsilon) * w_scale / t_ball,
                mean_tangential_velocity=length * 2.0 * gm * w_scale / t_ball,
                trapped=False,
                steady=done,
                runaway=runaway,
                gamma_dot_entry=w * w_scale,
                gamma_dot_exit=w_exit * w_scale,
                time_per_ball=t_ball / w_scale,
                n_balls=n,
                time_residual=dt_rel,
                min_normal_load=load,
                contact_lost=load < 0.0,
            )
        w_prev_growth = w_next - w
        t_prev = t_ball
        w = w_next
    raise AssertionError("unreachable")  # pragma: no cover


#: What a trapped `rolling_model` reports beside its ball count and entry rate.
_TRAPPED = dict(mean_velocity=0.0, mean_tangential_velocity=0.0, trapped=True, steady=False,
                runaway=False, gamma_dot_exit=math.nan, time_per_ball=math.inf,
                time_residual=math.nan, min_normal_load=math.nan, contact_lost=False)


def _transfer_and_scale(phi, epsilon, r, g, gm, length, w) -> tuple[float, float]:
    """e_t of eq. (boundary) and the natural rate sqrt(g / (R+r)), 1/s, of `rolling_model`;
    `ParameterError` where either makes the iteration meaningless in double precision."""
    et = math.sqrt(_et2(gm))
    if et == 1.0:
        raise ParameterError(
            f"The 'phi' parameter of {_OWNER} is too large for the rolling model: gamma_max = "
            f"{gm:.3g} rad, so e_t rounds to 1 (1 - e_t^2 = {_one_minus_et2(gm):.3g}) and a "
            "transfer loses nothing in double precision; the iteration can never reach the "
            "steady state (eq. (steady) gives it in closed form). It needs (1 + epsilon) / "
            f"(1 + phi) above about 1e-8. Got phi = {phi!r}, epsilon = {epsilon!r} instead.")
    # Integrated in units of the natural rate w_scale = sqrt(g / (R+r)) (time t w_scale,
    # rates / w_scale): eq. (motion) is then gamma'' = 5/7 sin(gamma + theta) whatever r and
    # g, so that no r or g, however extreme, over- or underflows inside the solver.
    w_scale = math.sqrt(g / length)
    if not (math.isfinite(w_scale) and w_scale > 0.0 and math.isfinite(w / w_scale)
            and w > 0.0):
        raise ParameterError(
            f"The rolling model of {_OWNER} cannot be evaluated in double precision for r = "
            f"{r!r} m, g = {g!r} m/s^2, phi = {phi!r}: its natural rate sqrt(g / (R + r)) = "
            f"{w_scale:.4g} 1/s or its starting rate {w:.4g} 1/s is not a finite positive "
            "number.")
    return et, w_scale


def _ball_crossing(theta: float, gm: float):
    """The crossing of one line ball by eq. (motion), in the natural units of `rolling_model`:
    a function of the entry rate at -gamma_max that returns (the time to +gamma_max, the exit
    rate there), or None when the ball turns back or balances on the hilltop for
    `_MAX_TIME_UNITS`."""
    k = 5.0 / 7.0  # eq. (motion), in units of w_scale^2
    atol = [1e-2 * _SOLVER_RTOL * gm, 1e-2 * _SOLVER_RTOL]

    def rhs(t, y):
        return (y[1], k * math.sin(y[0] + theta))

    def at_top(t, y):
        return y[0] - gm

    at_top.terminal = True
    at_top.direction = 1.0

    def turns_back(t, y):
        return y[1]

    turns_back.terminal = True
    turns_back.direction = -1.0

    def cross(w: float) -> tuple[float, float] | None:
        sol = solve_ivp(rhs, (0.0, _MAX_TIME_UNITS), [-gm, w], method="DOP853",
                        rtol=_SOLVER_RTOL, atol=atol, events=(at_top, turns_back))
        if sol.t_events[1].size or not sol.t_events[0].size:
            return None
        return float(sol.t_events[0][0]), float(sol.y_events[0][0][1])

    return cross


# --------------------------------------------------------------------------------------------
# Everything at once, JSON-ready (the CLI's `bumpyline theory`)
# --------------------------------------------------------------------------------------------


def summary(
    phi: float,
    epsilon: float = 0.0,
    sin_theta: float | None = None,
    r: float = R_DEFAULT,
) -> dict[str, Any]:
    """All section IV predictions for one geometry as a JSON-ready dict (g = 9.81 m/s^2).

    Parameters
    ----------
    phi : float
        Size ratio Phi = R/r, in (0, inf).
    epsilon : float, default 0.0
        Gap in units of 2 r, in [0, phi).
    sin_theta : float or None, default None
        Sine of the inclination, in [0, 1); None skips the rolling model.
    r : float, default 5e-3
        Line-ball radius, m, in (0, inf).

    Returns
    -------
    dict
        Always the same keys; only str, float, int, bool and None values (no NaN or inf):

        - ``phi``, ``epsilon``, ``r`` (m), ``g`` (m/s^2), ``sin_theta`` (None if not given);
        - ``gamma_max_deg`` (deg), ``gamma_max`` (rad), ``e_t`` (eq. (boundary));
        - ``sin_theta_AB`` and ``theta_AB_deg`` (deg), eq. (phase);
        - with ``sin_theta`` given (else None): ``theta_deg`` (deg);
          ``mean_velocity`` (m/s, mean v_x, compare with the simulation) and
          ``mean_tangential_velocity`` (m/s, mean (R+r) gamma_dot = mean omega R) of
          `rolling_model`; ``trapped``, ``steady``, ``runaway``, ``n_balls``;
          ``time_per_ball`` (s, None when trapped); ``gamma_dot_start`` (1/s, where the
          iteration started: the steady rate of eq. (steady) where a steady state exists, so
          that a few integrated balls confirm it whatever Phi; the paper's "very high"
          `default_gamma_dot0` below theta_AB); ``gamma_dot_entry`` (1/s, iterated) and
          ``gamma_dot_entry_steady`` (1/s, sqrt of eq. (steady)); ``gamma_dot_stop`` (1/s,
          sqrt of eq. (stop)); ``min_normal_load`` (N/(M g)) and ``contact_lost``;
          ``mu_no_slip`` = 2/7 tan(theta + gamma_max), the Coulomb coefficient needed to roll
          without slip up to +gamma_max (eq. (slide)).
    """
    phi, epsilon = _geometry(phi, epsilon)
    r = _positive("r", r)
    g = G_EARTH
    gm = _gmax(phi, epsilon)
    s_ab = _sin_theta_ab(gm)
    out: dict[str, Any] = {
        "phi": phi,
        "epsilon": epsilon,
        "r": r,
        "g": g,
        "sin_theta": None,
        "gamma_max_deg": math.degrees(gm),
        "gamma_max": gm,
        "e_t": math.sqrt(_et2(gm)),
        "sin_theta_AB": s_ab,
        "theta_AB_deg": math.degrees(math.asin(s_ab)),
        "theta_deg": None,
        "mean_velocity": None,
        "mean_tangential_velocity": None,
        "trapped": None,
        "steady": None,
        "runaway": None,
        "n_balls": None,
        "time_per_ball": None,
        "gamma_dot_start": None,
        "gamma_dot_entry": None,
        "gamma_dot_entry_steady": None,
        "gamma_dot_stop": None,
        "min_normal_load": None,
        "contact_lost": None,
        "mu_no_slip": None,
    }
    if sin_theta is None:
        return out
    sin_theta = _sin_theta(sin_theta)
    theta = math.asin(sin_theta)
    length = (1.0 + phi) * r
    # Where a steady state exists, the iteration starts at its rate (eq. (steady)),
    # not at the paper's "very high" rate: the approach is geometric at e_t^2 per ball, which
    # takes ~10^5 balls at Phi = 100 (e_t^2 = 0.9998) and ~100 at Phi = 2.25, while from the
    # steady rate a few integrated balls confirm it (the integration, not eq. (steady), gives
    # the velocities).  Below theta_AB the paper's start is kept: the ball must be seen to stop.
    u_star = _u_steady(gm, sin_theta, length, g)
    start = None
    if math.isfinite(u_star) and u_star > _u_stop(gm, theta, length, g) and u_star > 0.0:
        start = math.sqrt(u_star)
    res = rolling_model(phi, sin_theta, epsilon=epsilon, r=r, g=g, gamma_dot0=start)
    fields = asdict(res)
    out.update(
        sin_theta=sin_theta,
        theta_deg=math.degrees(theta),
        mean_velocity=float(res.mean_velocity),
        mean_tangential_velocity=float(res.mean_tangential_velocity),
        trapped=bool(res.trapped),
        steady=bool(res.steady),
        runaway=bool(res.runaway),
        n_balls=int(res.n_balls),
        time_per_ball=jsonable(fields["time_per_ball"]),
        gamma_dot_start=start if start is not None else default_gamma_dot0(
            phi, sin_theta, epsilon, r, g),
        gamma_dot_entry=jsonable(fields["gamma_dot_entry"]),
        gamma_dot_entry_steady=math.sqrt(_u_steady(gm, sin_theta, length, g)),
        gamma_dot_stop=math.sqrt(_u_stop(gm, theta, length, g)),
        min_normal_load=jsonable(fields["min_normal_load"]),
        contact_lost=bool(res.contact_lost),
        mu_no_slip=2.0 / 7.0 * abs(math.tan(theta + gm)),
    )
    return out
