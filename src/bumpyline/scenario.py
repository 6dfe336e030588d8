"""A `Scenario` is the complete, validated, immutable description of one run.

It holds the paper's own parameters (Dippel, Batrouni & Wolf, PRE 1996, section II) and the
run controls; it derives everything else (mass, inertia, damping gamma_n, collision time, the
default timestep) on demand.  It never runs anything: `bumpyline.simulate` does.  Variants are
made with `dataclasses.replace(scenario, sin_theta=0.09)`, which validates again.

Units are SI throughout.  Every input is checked once, at construction; a bad value raises
`ParameterError` (a `ValueError`) with one line naming the parameter, the allowed range and
the value given.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

__all__ = ["Scenario", "ParameterError", "G_EARTH", "INTEGRATORS", "INERTIAS"]

G_EARTH = 9.81
"""Gravitational acceleration used by the paper, m/s^2."""

INTEGRATORS = ("gear", "verlet", "hybrid")
INERTIAS = ("sphere", "disc")
STARTS = ("top", "valley")

#: The default timestep resolves the collision time t_c by this many steps ...
STEPS_PER_COLLISION = 50
#: ... and the slip relaxation time tau_s and the normal damping time tau_n by this many.
STEPS_PER_DAMPING_TIME = 10
#: A user-given dt is refused beyond t_c / MIN_STEPS_PER_COLLISION ...
MIN_STEPS_PER_COLLISION = 10
#: ... or beyond tau_s / MIN_STEPS_PER_DAMPING_TIME or tau_n / MIN_STEPS_PER_DAMPING_TIME.
#: Measured (docs/model.md): Gear's corrector turns the viscous slip mode into a period-2
#: limit cycle for dt > 0.16 tau_s, which chatters at the Coulomb cap and dissipates spurious
#: energy; dt <= tau_s / 8 keeps a margin.
MIN_STEPS_PER_DAMPING_TIME = 8


class ParameterError(ValueError):
    """An input outside its allowed range; the message is one line, ready for a user."""


def _message(owner: str, name: str, requirement: str, value: Any) -> str:
    return f"The {name!r} parameter of {owner} must be {requirement}. Got {value!r} instead."


def check_real(owner, name, value, lo=None, hi=None, lo_open=False, hi_open=False):
    """Return `value` as a float, or raise ParameterError if it is not a finite real in range.

    The range is written as in mathematics: "(0, 1]" for lo=0 open, hi=1 closed.
    """
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    if lo is None:
        left = "("
    if hi is None:
        right = ")"
    requirement = f"a float in the range {left}{lo_s}, {hi_s}{right}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:  # numpy scalars
            import numpy as np

            if isinstance(value, (np.integer, np.floating)) and not isinstance(value, np.bool_):
                value = float(value)
            else:
                raise ParameterError(_message(owner, name, requirement, value))
        except ImportError:  # pragma: no cover
            raise ParameterError(_message(owner, name, requirement, value)) from None
    x = float(value)
    bad = not math.isfinite(x)
    if not bad and lo is not None:
        bad = x <= lo if lo_open else x < lo
    if not bad and hi is not None:
        bad = x >= hi if hi_open else x > hi
    if bad:
        raise ParameterError(_message(owner, name, requirement, value))
    return x


def check_int(owner, name, value, lo=None, hi=None):
    """Return `value` as an int, or raise ParameterError if it is not an integer in [lo, hi]."""
    lo_s = "-inf" if lo is None else str(lo)
    hi_s = "inf" if hi is None else str(hi)
    requirement = f"an int in the range [{lo_s}, {hi_s}]"
    ok = isinstance(value, int) and not isinstance(value, bool)
    if not ok:
        try:
            import numpy as np

            ok = isinstance(value, np.integer)
        except ImportError:  # pragma: no cover
            ok = False
    if not ok and isinstance(value, float) and value.is_integer():
        ok = True
    if not ok:
        raise ParameterError(_message(owner, name, requirement, value))
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ParameterError(_message(owner, name, requirement, value))
    return v


def check_choice(owner, name, value, choices):
    if value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ParameterError(_message(owner, name, f"one of {allowed}", value))
    return value


@dataclass(frozen=True)
class Scenario:
    """One ball on a bumpy inclined line: model parameters and run controls (SI units).

    Model (paper, section II)
    -------------------------
    phi : float, default 2.25
        Size ratio Phi = R/r of the moving ball to the line balls, in (0, inf).  R = phi * r.
    sin_theta : float, default 0.08
        Sine of the inclination theta of the line, in [0, 1).  Gravity in the line's frame is
        (g sin(theta), -g cos(theta)); x points downhill along the line.
    r : float, default 5e-3
        Radius of the fixed line balls, m, in (0, inf).
    e_n : float, default 0.7
        Normal coefficient of restitution, in (0, 1].  It fixes the normal damping gamma_n
        (paper, text after eq. (4)); see `gamma_n`.
    mu : float, default 0.13
        Coulomb friction coefficient, in [0, inf) (paper, eq. (5)).
    k_n : float, default 2e6
        Normal spring constant k_n, N/m, in (0, inf) (paper, eq. (4)).
    gamma_s : float, default 100.0
        Tangential damping gamma_s, kg/s, in (0, inf) (paper, eq. (5)): the regularisation of
        Coulomb friction at small slip velocity.
    rho : float, default 7800.0
        Density of the moving ball, kg/m^3, in (0, inf).  M = 4/3 pi R^3 rho (paper, sec. II).
    epsilon : float, default 0.0
        Regular spacing: neighbouring line-ball centres are 2 r (1 + epsilon) apart, i.e. the
        gap is 2 epsilon r (paper, sec. II and Fig. 1).  In [0, phi): a wider gap would let
        the ball fall through the line.  Ignored when `epsilon_max` is given.
    epsilon_max : float or None, default None
        Disordered line: each gap's epsilon is drawn independently and uniformly from
        [0, epsilon_max] with ``numpy.random.default_rng(seed)``.  In [0, phi).
    seed : int, default 0
        Seed of the disordered line, in [0, 2**63 - 1].
    g : float, default 9.81
        Gravitational acceleration, m/s^2, in [0, inf) (0 for collision tests).
    inertia : {"sphere", "disc"}, default "sphere"
        Moment of inertia of the moving ball: a sphere's J = 2/5 M R^2 (the paper's theory,
        eq. (ekin)) or a disc's J = 1/2 M R^2.  The mass is M = 4/3 pi R^3 rho in both cases.

    Launch (paper, sec. III.A: "a rather high v_x and quite low v_y")
    -----------------------------------------------------------------
    start : {"top", "valley"}, default "top"
        Where the ball starts, just in contact (zero overlap): on top of line ball 0, or in
        the valley between line balls 0 and 1, touching both.
    vx0, vy0 : float, default 0.3, 0.0
        Initial velocity along and normal to the line, m/s.
    omega0 : float, default 0.0
        Initial angular velocity about z, rad/s (right-handed: rolling downhill is omega < 0).

    Integration
    -----------
    integrator : {"gear", "verlet", "hybrid"}, default "gear"
        "gear": the paper's constant-timestep fifth-order Gear predictor-corrector
        (Allen & Tildesley), forces from predicted positions and velocities.
        "verlet": velocity Verlet with half-step velocities in the force, for cross-checks.
    dt : float or None, default None
        Timestep, s.  None derives it: min(t_c / 50, tau_s / 10, tau_n / 10), with t_c the
        collision time, tau_s = 1 / (gamma_s (1/M + R^2/J)) the decay time of slip under the
        tangential damping and tau_n = M / gamma_n that of the normal dashpot.  A dt above
        min(t_c / 10, tau_s / 8, tau_n / 8) is refused: Gear's corrector is unstable on the
        slip mode beyond dt = 0.16 tau_s (measured; docs/model.md).

    Run controls and measurement
    ----------------------------
    line_balls : int, default 200
        Stop when the ball has passed this many line balls (reached the top of line ball
        `line_balls`), in [1, 10**8].
    max_time : float, default 300.0
        Stop after this much simulated time, s, in (0, inf).
    window : int, default 500
        Number of timesteps averaged into one window of v_x, v_y and omega (the paper's 500).
    transient_line_balls : int, default 20
        Windows before the ball has passed this many line balls are the transient and are not
        used for the steady-state means (at most half of `line_balls` is discarded).
    rest_speed : float, default 1e-3
        The ball is at rest (regime A) once |v| and |omega| R stay below this, m/s, ...
    rest_time : float, default 0.05
        ... for this long, s.
    runaway_flight : float, default 3.0
        A single flight longer than this many line-ball pitches 2 r (1 + epsilon) is a runaway
        (regime C: the "jumps of a few ball diameters" of sec. III.A).
    drift_tol : float, default 0.05
        A run that neither stops nor runs away is steady unless the mean windowed v_x of the
        last third of its steady part differs from that of the first third by more than this
        fraction of v̄ and by more than 3 standard errors (batch means); if it grows so, it is
        accelerating (regime C).
    """

    phi: float = 2.25
    sin_theta: float = 0.08
    r: float = 5e-3
    e_n: float = 0.7
    mu: float = 0.13
    k_n: float = 2e6
    gamma_s: float = 100.0
    rho: float = 7800.0
    epsilon: float = 0.0
    epsilon_max: float | None = None
    seed: int = 0
    g: float = G_EARTH
    inertia: str = "sphere"
    start: str = "top"
    vx0: float = 0.3
    vy0: float = 0.0
    omega0: float = 0.0
    integrator: str = "gear"
    dt: float | None = None
    line_balls: int = 200
    max_time: float = 300.0
    window: int = 500
    transient_line_balls: int = 20
    rest_speed: float = 1e-3
    rest_time: float = 0.05
    runaway_flight: float = 3.0
    drift_tol: float = 0.05

    def __post_init__(self) -> None:
        own = "Scenario"
        s = object.__setattr__
        s(self, "phi", check_real(own, "phi", self.phi, 0, None, lo_open=True))
        s(self, "sin_theta", check_real(own, "sin_theta", self.sin_theta, 0, 1, hi_open=True))
        s(self, "r", check_real(own, "r", self.r, 0, None, lo_open=True))
        s(self, "e_n", check_real(own, "e_n", self.e_n, 0, 1, lo_open=True))
        s(self, "mu", check_real(own, "mu", self.mu, 0, None))
        s(self, "k_n", check_real(own, "k_n", self.k_n, 0, None, lo_open=True))
        s(self, "gamma_s", check_real(own, "gamma_s", self.gamma_s, 0, None, lo_open=True))
        s(self, "rho", check_real(own, "rho", self.rho, 0, None, lo_open=True))
        s(self, "epsilon", check_real(own, "epsilon", self.epsilon, 0, self.phi, hi_open=True))
        if self.epsilon_max is not None:
            s(self, "epsilon_max",
              check_real(own, "epsilon_max", self.epsilon_max, 0, self.phi, hi_open=True))
        s(self, "seed", check_int(own, "seed", self.seed, 0, 2**63 - 1))
        s(self, "g", check_real(own, "g", self.g, 0, None))
        check_choice(own, "inertia", self.inertia, INERTIAS)
        check_choice(own, "start", self.start, STARTS)
        for name in ("vx0", "vy0", "omega0"):
            s(self, name, check_real(own, name, getattr(self, name)))
        check_choice(own, "integrator", self.integrator, INTEGRATORS)
        s(self, "line_balls", check_int(own, "line_balls", self.line_balls, 1, 10**8))
        s(self, "max_time", check_real(own, "max_time", self.max_time, 0, None, lo_open=True))
        s(self, "window", check_int(own, "window", self.window, 1, 10**9))
        s(self, "transient_line_balls",
          check_int(own, "transient_line_balls", self.transient_line_balls, 0, 10**8))
        s(self, "rest_speed", check_real(own, "rest_speed", self.rest_speed, 0, None, lo_open=True))
        s(self, "rest_time", check_real(own, "rest_time", self.rest_time, 0, None, lo_open=True))
        s(self, "runaway_flight",
          check_real(own, "runaway_flight", self.runaway_flight, 0, None, lo_open=True))
        s(self, "drift_tol", check_real(own, "drift_tol", self.drift_tol, 0, None, lo_open=True))
        if self.dt is not None:
            limit = self.dt_max
            try:
                s(self, "dt", check_real(own, "dt", self.dt, 0, limit, lo_open=True))
            except ParameterError as exc:
                raise ParameterError(
                    f"{exc} The limit min(t_c/10, tau_s/8, tau_n/8) resolves the collision "
                    f"time t_c = {self.collision_time:.4g} s and the damping times "
                    f"tau_s = {self.slip_time:.4g} s, tau_n = {self.normal_damping_time:.4g} s."
                ) from None

    # ---------------------------------------------------------------- derived quantities
    @property
    def R(self) -> float:
        """Radius of the moving ball, m: R = phi * r."""
        return self.phi * self.r

    @property
    def mass(self) -> float:
        """Mass of the moving ball, kg: M = 4/3 pi R^3 rho (paper, sec. II)."""
        return 4.0 / 3.0 * math.pi * self.R**3 * self.rho

    @property
    def moment_of_inertia(self) -> float:
        """J, kg m^2: 2/5 M R^2 for a sphere (default), 1/2 M R^2 for a disc."""
        factor = 0.4 if self.inertia == "sphere" else 0.5
        return factor * self.mass * self.R**2

    @property
    def omega_n(self) -> float:
        """Undamped contact frequency omega_0 = sqrt(k_n / M), rad/s (hit on a fixed ball)."""
        return math.sqrt(self.k_n / self.mass)

    @property
    def beta(self) -> float:
        """Damping rate beta = -ln(e_n) omega_0 / sqrt(pi^2 + ln^2 e_n), 1/s."""
        ln = math.log(self.e_n)
        return -ln * self.omega_n / math.sqrt(math.pi**2 + ln**2)

    @property
    def gamma_n(self) -> float:
        """Normal damping gamma_n = 2 M beta, kg/s.

        Mass convention (as MercuryDPM's setCollisionTimeAndRestitutionCoefficient states its
        own): the line balls are fixed, so the effective mass of a collision is the moving
        ball's mass M.  With this gamma_n a linear spring-dashpot contact that ends at zero
        overlap (force not clipped) returns the normal velocity times exactly e_n.
        """
        return 2.0 * self.mass * self.beta

    @property
    def collision_time(self) -> float:
        """Duration of a binary collision t_c = pi / sqrt(omega_0^2 - beta^2), s.

        The paper (sec. II) says k_n = 2e6 N/m gives t_c "of the order of 1e-5 s"; with its
        masses (R = phi * 5 mm, steel) t_c is 2.5e-4 s at phi = 1.5 and above: see docs/model.md.
        """
        return math.pi / math.sqrt(self.omega_n**2 - self.beta**2)

    @property
    def slip_time(self) -> float:
        """Decay time of slip under the tangential damping, tau_s = 1/(gamma_s (1/M + R^2/J)), s.

        For a sphere tau_s = 2 M / (7 gamma_s).  It is shorter than t_c for small balls
        (r = 0.5 mm at phi = 2.25: tau_s = 1.3e-7 s against t_c = 1.5e-5 s).
        """
        rate = self.gamma_s * (1.0 / self.mass + self.R**2 / self.moment_of_inertia)
        return 1.0 / rate

    @property
    def normal_damping_time(self) -> float:
        """Decay time of the normal dashpot, tau_n = M / gamma_n, s (inf for e_n = 1).

        It rules the timestep only for very small e_n, where the contact is nearly critically
        damped and t_c grows without bound.
        """
        return self.mass / self.gamma_n if self.gamma_n > 0 else math.inf

    @property
    def dt_default(self) -> float:
        """The derived timestep, s: min(t_c / 50, tau_s / 10, tau_n / 10)."""
        return min(self.collision_time / STEPS_PER_COLLISION,
                   self.slip_time / STEPS_PER_DAMPING_TIME,
                   self.normal_damping_time / STEPS_PER_DAMPING_TIME)

    @property
    def dt_max(self) -> float:
        """The largest timestep accepted, s: min(t_c / 10, tau_s / 8, tau_n / 8)."""
        return min(self.collision_time / MIN_STEPS_PER_COLLISION,
                   self.slip_time / MIN_STEPS_PER_DAMPING_TIME,
                   self.normal_damping_time / MIN_STEPS_PER_DAMPING_TIME)

    @property
    def timestep(self) -> float:
        """The timestep the run uses, s: `dt` if given, else `dt_default`."""
        return self.dt if self.dt is not None else self.dt_default

    @property
    def disordered(self) -> bool:
        return self.epsilon_max is not None

    @property
    def mean_epsilon(self) -> float:
        """epsilon of the regular line, or epsilon_max / 2 for the disordered one."""
        return self.epsilon_max / 2.0 if self.disordered else self.epsilon

    @property
    def pitch(self) -> float:
        """Mean distance between neighbouring line-ball centres, 2 r (1 + mean epsilon), m."""
        return 2.0 * self.r * (1.0 + self.mean_epsilon)

    @property
    def gamma_max(self) -> float:
        """The geometric maximal impact angle arcsin((1 + eps)/(1 + phi)) at the mean epsilon, rad."""
        return math.asin((1.0 + self.mean_epsilon) / (1.0 + self.phi))

    @property
    def theta_deg(self) -> float:
        """Inclination in degrees."""
        return math.degrees(math.asin(self.sin_theta))

    @classmethod
    def from_theta_deg(cls, theta_deg: float, **kwargs) -> "Scenario":
        """Build a Scenario from the inclination in degrees, in [0, 90)."""
        theta = check_real("Scenario", "theta_deg", theta_deg, 0, 90, hi_open=True)
        return cls(sin_theta=math.sin(math.radians(theta)), **kwargs)

    def derived(self) -> dict[str, float]:
        """The derived quantities a summary reports, SI units."""
        return {
            "R": self.R,
            "mass": self.mass,
            "moment_of_inertia": self.moment_of_inertia,
            "gamma_n": self.gamma_n,
            "collision_time": self.collision_time,
            "slip_time": self.slip_time,
            "dt": self.timestep,
            "gamma_max_deg": math.degrees(self.gamma_max),
        }

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (JSON-ready); `Scenario(**d)` rebuilds it."""
        return dataclasses.asdict(self)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Scenario":
        """Build from a dict, refusing unknown keys with a one-line message."""
        names = set(cls.field_names())
        for key in d:
            if key not in names:
                raise ParameterError(
                    f"Unknown Scenario parameter {key!r}; known parameters: {', '.join(sorted(names))}."
                )
        return cls(**d)

