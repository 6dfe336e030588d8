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
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Scenario", "PlaneGeometry", "ParameterError", "G_EARTH", "INTEGRATORS", "INERTIAS", "MAX_STEPS",
           "MAX_LINE_BALLS", "check_real", "check_int", "check_choice", "check_spacing",
           "valley_damping_rates", "GEOMETRIES", "LATTICES", "PLANE_FIELDS", "RSA_JAMMING",
           "COVERAGE_MAX_FRACTION", "PACKINGS", "DENSE_MAX", "TILE_LENGTH_DIAMETERS",
           "TILE_WIDTH_DIAMETERS",
           "DEFAULT_Y0", "pocket_damping_rate", "pocket_normals"]

G_EARTH = 9.81
"""Gravitational acceleration used by the paper, m/s^2."""

INTEGRATORS = ("gear", "verlet", "hybrid", "event")
#: The event-driven integrator's own fields, and event_speed's default, m/s (docs/event.md).
EVENT_FIELDS, EVENT_SPEED_DEFAULT = ("event_speed", "beta0"), 0.1
#: What the ball moves on: the paper's line of balls (2D), or a plane of spheres (3D,
#: docs/plane.md).
GEOMETRIES = ("line", "plane")
#: The lattices of a plane (``lattice=None`` with a ``coverage``: the disordered plane).
LATTICES = ("square", "triangular")
#: The fields that describe the plane only; on the line they must be None.
PLANE_FIELDS = ("lattice", "alpha_deg", "coverage", "y0", "vz0", "runaway_hop", "tile_length",
                "tile_width", "packing")
#: How the disordered plane is made (docs/plane.md): random sequential addition (the
#: default, sparse) or the dense relaxed packing.
PACKINGS = ("rsa", "dense")
#: The dense plane is refused above this fraction of the plane covered by disks of the
#: minimum distance's diameter: the relaxation reaches 0.86 on the default tile (seed 0) and
#: slows down sharply beyond (docs/plane.md, "The dense plane").
DENSE_MAX = 0.85
#: Jamming coverage of random sequential addition of disks (Hinrichsen, Feder & Jossang,
#: J. Stat. Phys. 44, 793 (1986)), as a fraction of the plane covered by disks of diameter
#: equal to the exclusion distance.
RSA_JAMMING = 0.5470735
#: The disordered plane is refused above this fraction of the jamming coverage: RSA
#: approaches jamming as t^(-1/2) in the number of candidates (docs/plane.md).
COVERAGE_MAX_FRACTION = 0.97
#: Default disordered tile, in sphere diameters 2r: long down the slope, narrow across it
#: (docs/plane.md, "The tile").
TILE_LENGTH_DIAMETERS = 1024
TILE_WIDTH_DIAMETERS = 64
#: Default lateral offset of the launch on the plane, m (docs/plane.md, "The launch").
DEFAULT_Y0 = 5e-4
#: Pocket angles sampled for the disordered plane's effective damping time.
_POCKET_SAMPLES = 9
INERTIAS = ("sphere", "disc")
STARTS = ("top", "valley")

#: The default timestep resolves the collision time t_c by this many steps ...
STEPS_PER_COLLISION = 50
#: ... and the effective damping time tau_eff (the fastest damped mode of two simultaneous
#: contacts in a valley, which is never slower than one contact's) by this many.
STEPS_PER_DAMPING_TIME = 10
#: A user-given dt is refused beyond t_c / MIN_STEPS_PER_COLLISION ...
MIN_STEPS_PER_COLLISION = 10
#: ... or beyond tau_eff / MIN_STEPS_PER_DAMPING_TIME.
MIN_STEPS_PER_DAMPING_TIME = 8
#: Measured (docs/model.md, "The timestep"): Gear's corrector turns a viscous mode of damping
#: time tau into a period-2 limit cycle for dt > 0.16 tau (one contact's slip mode, and the
#: two-contact valley modes alike).  The default sits at 0.10, the largest dt accepted at 0.125.
GEAR_STABILITY_LIMIT = 0.16
#: The most timesteps a run may ask for: max_time / dt.  1e11 steps are about an hour of one
#: core (35 ns a step); a scenario beyond it is refused at construction (docs/model.md).
MAX_STEPS = 1e11
#: The longest line, in line balls: the line's arrays cost 16 bytes a ball during the run (about
#: 50 while it is built), so 10**7 line balls stay under 0.5 GB.
MAX_LINE_BALLS = 10**7
#: The ball's weight may press it at most this fraction of r into a line ball (M g / k_n):
#: a softer contact lets the ball pass through the line.
MAX_STATIC_OVERLAP = 0.1
#: Valley angles sampled for a disordered line's effective damping time (its gaps vary).
_VALLEY_SAMPLES = 9


class ParameterError(ValueError):
    """An input outside its allowed range, or of the wrong type; the message is one line,
    ready for a user.

    The package's one exception family for bad input: every public function and constructor
    raises it (or a subclass: `bumpyline.store.StoreError`,
    `bumpyline.dynamics.OrbitError`), a wrong type included (not a TypeError, AttributeError
    or SystemExit), with the message "The '<parameter>' parameter of <owner> must be <requirement>. Got <value>
    instead." (unknown keys: "Unknown <owner> parameter '<key>'; known parameters: ...").
    """


def refuse_unknown_keywords(cls):
    """Class decorator for a dataclass: an unknown or extra argument to its constructor is a
    ParameterError ("Unknown <class> parameter ..."), not Python's TypeError."""
    init = cls.__init__
    names = [f.name for f in dataclasses.fields(cls) if f.init]

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        unknown = [k for k in kwargs if k not in names]
        if unknown:
            raise ParameterError(f"Unknown {cls.__name__} parameter {unknown[0]!r}; known "
                                 f"parameters: {', '.join(sorted(names))}.")
        if len(args) > len(names):
            raise ParameterError(f"{cls.__name__} takes at most {len(names)} arguments "
                                 f"({', '.join(names)}). Got {len(args)} instead.")
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    return cls


def _message(owner: str, name: str, requirement: str, value: Any) -> str:
    return f"The {name!r} parameter of {owner} must be {requirement}. Got {value!r} instead."


#: The one message format of a ParameterError, for the package's other modules.
parameter_message = _message


def _range_text(lo, hi, lo_open, hi_open) -> str:
    """The range of `check_real` as in mathematics ("(0, 1]"), for its message."""
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    return (f"a float in the range {left}{'-inf' if lo is None else f'{lo:g}'}, "
            f"{'inf' if hi is None else f'{hi:g}'}{right}")


def check_real(owner, name, value, lo=None, hi=None, lo_open=False, hi_open=False):
    """Return `value` as a float, or raise ParameterError if it is not a finite real in range.

    The range is written as in mathematics: "(0, 1]" for lo=0 open, hi=1 closed.
    """
    def refused():  # the message is made only for a refused value
        return ParameterError(_message(owner, name, _range_text(lo, hi, lo_open, hi_open), value))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:  # numpy scalars
            import numpy as np

            if isinstance(value, (np.integer, np.floating)) and not isinstance(value, np.bool_):
                value = float(value)
            else:
                raise refused()
        except ImportError:  # pragma: no cover
            raise refused() from None
    try:
        x = float(value)
    except OverflowError:  # an int beyond the floats (10**400)
        raise refused() from None
    bad = not math.isfinite(x)
    if not bad and lo is not None:
        bad = x <= lo if lo_open else x < lo
    if not bad and hi is not None:
        bad = x >= hi if hi_open else x > hi
    if bad:
        raise refused()
    return x + 0.0  # -0.0 is 0.0: a signed zero passes "x >= 0" yet numpy's ranges refuse it


def check_int(owner, name, value, lo=None, hi=None):
    """Return `value` as an int, or raise ParameterError if it is not an integer in [lo, hi]."""
    def requirement():
        return f"an int in the range [{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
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
        raise ParameterError(_message(owner, name, requirement(), value))
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ParameterError(_message(owner, name, requirement(), value))
    return v


def check_choice(owner, name, value, choices):
    if value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ParameterError(_message(owner, name, f"one of {allowed}", value))
    return value


def check_spacing(owner: str, phi: float, epsilon: float, name: str = "epsilon") -> None:
    """Refuse a gap the ball falls through: the valley needs (1 + epsilon) / (1 + phi) < 1.

    `phi` and `epsilon` are already checked finite reals (phi > 0, epsilon >= 0).  The message
    names the parameter at fault: `phi` when it is so small that 1 + phi rounds to 1 (then no
    epsilon could do), else `epsilon` (named `name`), with its allowed range [0, phi).
    """
    if 1.0 + phi == 1.0:
        raise ParameterError(_message(
            owner, "phi", "a float large enough that 1 + phi > 1 in double precision "
            "(phi > 1.1e-16), else the ball is too small for any valley", phi))
    if not (1.0 + epsilon) / (1.0 + phi) < 1.0:
        raise ParameterError(_message(
            owner, name, f"a float in the range [0, phi) = [0, {phi:g}) so that "
            f"(1+{name})/(1+phi) < 1 (else the ball falls through the gap)", epsilon))


def valley_damping_rates(gamma_n: float, gamma_s: float, mass: float, rot_mass: float,
                         sin_gamma: float) -> tuple[float, float]:
    """Damping rates (1/s) of a ball held by two line balls at +-gamma (a valley).

    The dashpots of the two contacts act on (v_x, v_y, omega R) with the damping matrix
    C = sum_i [gamma_n n_i n_i^T + gamma_s a_i a_i^T], n_i = (+-sin gamma, cos gamma),
    a_i = (s_i, 1), s_i = (cos gamma, -+sin gamma), and masses (M, M, J / R^2 = `rot_mass`).
    The mirror symmetry of a valley splits it into the vertical mode, rate
    (2 gamma_n cos^2 gamma + 2 gamma_s sin^2 gamma) / M, and a 2x2 block coupling v_x and
    omega R, whose larger eigenvalue is the second rate returned.  One contact alone has the
    rates 1/tau_n = gamma_n / M and 1/tau_s = gamma_s (1/M + R^2/J); two contacts give at most
    twice the larger (docs/model.md, "The timestep").
    """
    sg = sin_gamma
    cg2 = max(1.0 - sg * sg, 0.0)
    vertical = (2.0 * gamma_n * cg2 + 2.0 * gamma_s * sg * sg) / mass
    a = (2.0 * gamma_n * sg * sg + 2.0 * gamma_s * cg2) / mass
    c = 2.0 * gamma_s / rot_mass
    b = 2.0 * gamma_s * math.sqrt(cg2) / math.sqrt(mass * rot_mass)
    antisymmetric = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)
    return vertical, antisymmetric


def pocket_normals(contacts: int, sin_gamma: float):
    """Unit normals (n_c, 3) of `contacts` plane spheres touching a ball at rest in a
    symmetric pocket: from each sphere's centre to the ball's, at the angle gamma from the
    plane's normal z, at azimuths 2 pi k / n_c."""
    import numpy as np

    sg = min(max(sin_gamma, 0.0), 1.0)
    cg = math.sqrt(max(1.0 - sg * sg, 0.0))
    a = 2.0 * np.pi * np.arange(contacts) / contacts
    # the ball is above the hole: n points from a sphere on the rim towards the hole's axis
    return np.column_stack((-sg * np.cos(a), -sg * np.sin(a), np.full(contacts, cg)))


def pocket_damping_rate(gamma_n: float, gamma_s: float, mass: float, inertia: float, R: float,
                        normals) -> float:
    """The largest damping rate (1/s) of a ball (3D) held by contacts with unit normals
    `normals` (n_c x 3, from each sphere's centre to the ball's).

    Each contact's dashpots act on the generalised velocity (v, omega): the normal one,
    gamma_n (n.v) n, and the tangential one, gamma_s times the slip v + omega x (-R n)
    without its normal part, with torque (-R n) x F_t (docs/plane.md, "The timestep").  With
    S the cross-product matrix of n and P = I - n n^T, the damping matrix of one contact is
    [[gamma_n n n^T + gamma_s P, gamma_s R S], [-gamma_s R S, gamma_s R^2 P]]; the contacts'
    matrices add, and the rates are the eigenvalues of M^-1/2 C M^-1/2 with the masses
    (M, M, M, J, J, J).  One contact alone gives max(gamma_n / M, gamma_s (1/M + R^2/J)).
    """
    import numpy as np

    C = np.zeros((6, 6))
    for n in np.asarray(normals, dtype=float):
        n = n / np.linalg.norm(n)
        S = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
        P = np.eye(3) - np.outer(n, n)
        C[:3, :3] += gamma_n * np.outer(n, n) + gamma_s * P
        C[:3, 3:] += gamma_s * R * S
        C[3:, :3] -= gamma_s * R * S
        C[3:, 3:] += gamma_s * R * R * P
    w = 1.0 / np.sqrt(np.array([mass] * 3 + [inertia] * 3))
    return float(np.linalg.eigvalsh(w[:, None] * C * w[None, :]).max())


def _safe(fn) -> float:
    """fn() as a float: inf where the arithmetic overflows, NaN where it is undefined."""
    try:
        return float(fn())
    except OverflowError:
        return math.inf
    except (ValueError, ZeroDivisionError):
        return math.nan


@dataclass(frozen=True)
class PlaneGeometry:
    """The plane of a plane scenario, its own fields grouped and resolved (`Scenario.plane`;
    docs/plane.md).  A line scenario has none: its plane fields must be None.

    Attributes
    ----------
    kind : str
        "square", "triangular" or "disordered".
    lattice : str or None
        The lattice (None on the disordered plane).
    alpha_deg : float
        The lattice's rotation, degrees (0 on the disordered plane).
    coverage : float or None
        The disordered plane's coverage (None on a lattice).
    packing : str or None
        How the disordered plane is made: "rsa" (random sequential addition) or "dense" (the
        soft-disc quench; docs/plane.md, "The dense plane"); None on a lattice.
    y0 : float
        The launch's lateral offset, m.
    vz0 : float
        The launch velocity along the plane's normal, m/s.
    runaway_hop : float
        A flight higher than this many R above R + r is a runaway.
    tile_size : (float, float) or None
        The disordered plane's tile, (length, width), m; None on a lattice (a whole number of
        its cells).
    """

    kind: str
    lattice: str | None
    alpha_deg: float
    coverage: float | None
    packing: str | None
    y0: float
    vz0: float
    runaway_hop: float
    tile_size: tuple | None


@refuse_unknown_keywords
@dataclass(frozen=True, repr=False)
class Scenario:
    """One ball on a bumpy inclined line: model parameters and run controls (SI units).

    A Scenario holds only what changes the run's trajectory and record.  How a record is
    analysed (the transient, the drift test, the regime thresholds) is chosen apart, with
    `bumpyline.analysis.AnalysisSettings`, so that a new analysis never reruns a simulation.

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
        Normal spring constant k_n, N/m, in (0, inf) (paper, eq. (4)).  The ball's weight may
        press it at most 0.1 r into a line ball (M g / k_n <= 0.1 r), else it would pass
        through the line.
    gamma_s : float, default 100.0
        Tangential damping gamma_s, kg/s, in (0, inf) (paper, eq. (5)): the regularisation of
        Coulomb friction at small slip velocity.
    rho : float, default 7800.0
        Density of the moving ball, kg/m^3, in (0, inf).  M = 4/3 pi R^3 rho (paper, sec. II).
    epsilon : float, default 0.0
        Regular spacing: neighbouring line-ball centres are 2 r (1 + epsilon) apart, i.e. the
        gap is 2 epsilon r (paper, sec. II and Fig. 1).  In [0, phi): a wider gap would let
        the ball fall through the line.  Must be 0 when `epsilon_max` is given.
    epsilon_max : float or None, default None
        Disordered line: each gap's epsilon is drawn independently and uniformly from
        [0, epsilon_max] with ``numpy.random.default_rng(seed)``.  In [0, phi).
    seed : int, default 0
        Seed of the disordered line, in [0, 2**63 - 1].  A regular line has no use for it:
        it is then left out of the store key (`trajectory_dict`).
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
        Initial velocity along and normal to the line, m/s.  Its magnitude may be at most
        r / dt (the ball moves at most r in a step: 736 m/s at the paper's point).
    omega0 : float, default 0.0
        Initial angular velocity about z, rad/s (right-handed: rolling downhill is omega < 0).
    lift0 : float, default 0.0
        Initial height of the centre above just-contact on top of line ball 0, m (negative: an
        overlap, the ball pressing into line ball 0).  Only with ``start="top"``; in
        [-0.1 r, 10 (R + r)].  With `vx0`, `vy0` and `omega0` it starts a run from any point of the
        section (the state above a line-ball top, `bumpyline.dynamics`).  Left out of the
        store key when 0.

    Integration
    -----------
    integrator : {"gear", "verlet", "hybrid"}, default "gear"
        "gear": the paper's constant-timestep fifth-order Gear predictor-corrector
        (Allen & Tildesley), forces from predicted positions and velocities.
        "verlet": velocity Verlet with half-step velocities in the force, for cross-checks.
        "hybrid": Gear in contact, free flights in closed form (docs/hybrid.md).
        "event": event-driven, the hybrid with instantaneous collisions (docs/event.md).
    dt : float or None, default None
        Timestep, s.  None derives it: min(t_c / 50, tau_eff / 10), with t_c the collision
        time and tau_eff the effective damping time, that of the fastest damped mode of two
        simultaneous contacts in a valley (`effective_damping_time`; about half the damping
        times tau_n and tau_s of one contact).  A dt above min(t_c / 10, tau_eff / 8) is
        refused: Gear's corrector is unstable beyond dt = 0.16 tau_eff (measured;
        docs/model.md).

    Run controls (they decide when the run stops, so they change its record)
    -------------------------------------------------------------------------
    line_balls : int, default 200
        Stop when the ball has passed this many line balls (reached the top of line ball
        `line_balls`), in [1, 10**7].
    max_time : float, default 300.0
        Stop after this much simulated time, s, in (0, inf).  max_time / dt may not exceed
        `MAX_STEPS` (1e11) timesteps.
    window : int, default 500
        Number of timesteps averaged into one window of v_x, v_y and omega (the paper's 500).
    rest_speed : float, default 1e-3
        The run stops at rest (regime A) once |v| and |omega| R stay below this, m/s, ...
    rest_time : float, default 0.05
        ... for this long, s.
    runaway_flight : float, default 10.0
        The run stops as a runaway (regime C) at a single flight longer than this many
        line-ball pitches 2 r (1 + epsilon) (the "jumps of a few ball diameters" of sec. III.A)
        *and* longer than any flight a ball could make whose speed never exceeded
        `runaway_speedup` times its launch speed, in (0, inf).  docs/model.md, "The runaway
        stop".
    runaway_speedup : float, default 2.0
        ... so that a fast launch is never stopped while it brakes: a flight that fires the
        stop needs a lift-off speed above this multiple of the launch speed
        (`bumpyline.engine.runaway_length`), in [1, inf).

    The event-driven integrator (integrator="event" only, None otherwise; docs/event.md)
    event_speed : float or None, default None (0.1)
        An approach |v . n| faster than this, m/s, in [0, inf) ((0, inf) if e_n < 1), is an
        instantaneous collision (v_n' = -e_n v_n); a slower one a soft contact (eq. (fnorm)).
    beta0 : float or None, default None (-exp(-t_c / tau_s), the soft model's)
        Walton's tangential restitution, in [-1, 1]: the contact point's slip leaves as -beta0
        times itself, or slides with the impulse mu M (1 + e_n) |v_n| if that is smaller.

    The plane (3D: Dippel, Batrouni & Wolf, PRE 56, 3645 (1997); docs/plane.md)
    ----------------------------------------------------------------------------
    geometry : {"line", "plane"}, default "line"
        "line": the paper's 2D line of balls.  "plane": a sphere of radius R on an inclined
        plane of fixed spheres of radius r with centres at z = 0, in the plane's frame x down
        the slope, y across it, z along its normal (gravity g (sin theta, 0, -cos theta)).
        The material, the contact law (with vectors), the integrators "gear" and "hybrid" and
        the run controls are the line's; on the plane ``line_balls`` and ``runaway_flight``
        count spacings 2 r (1 + epsilon) along x, ``vy0`` is the lateral launch velocity,
        ``vz0`` the normal one, ``omega0`` a vector, and ``epsilon`` the gap of a lattice or
        the minimum gap of the disordered plane.  The fields below must be None on the line;
        None on the plane gives the default written.  Not on the plane: ``epsilon_max``,
        ``start="valley"``, ``inertia="disc"``, ``integrator="verlet"``.
    lattice : {"square", "triangular"} or None, default None
        A lattice plane, nearest centres 2 r (1 + epsilon) apart; None: the triangular one,
        or the disordered plane when `coverage` is given.  A gap the ball falls through
        (the lattice's deepest hole, of radius a/sqrt(2) or a/sqrt(3), reaching R + r) is
        refused.
    alpha_deg : float or None, default None (0)
        Rotation of the lattice, degrees, in [0, 90): 0 puts a lattice vector along the
        slope x (the triangular lattice's rows then run down the slope).  Lattice only.
    coverage : float or None, default None
        The disordered plane: N = round(coverage A / (pi r^2)) spheres in a periodic tile of
        area A, drawn with ``numpy.random.default_rng(seed)``, centres at least 2 r (1 +
        epsilon) apart, so that this fraction of the plane is covered by their equatorial
        disks; `packing` says how they are placed.  In (0, 0.97 x 0.547 / (1 + epsilon)^2]
        for packing "rsa" (RSA jams at 0.547 / (1 + epsilon)^2), (0, 0.85 / (1 +
        epsilon)^2] for "dense".  Not with a lattice.  A realisation with a hole the ball
        falls through is refused when the run starts (the hole needs the realisation).
    packing : {"rsa", "dense"} or None, default None ("rsa", or "dense" beyond RSA's reach)
        How the disordered plane is made (docs/plane.md): "rsa", random sequential addition
        (sparse: it jams at a coverage of 0.547); "dense", uniform random centres relaxed
        apart as soft discs with FIRE (a dense random monolayer, up to 0.85).  Only with a
        coverage.
    y0 : float or None, default None (5e-4)
        Lateral offset of the launch from the top of plane sphere 0, m, in (-r (1 + epsilon),
        r (1 + epsilon)).  The ball starts just in contact, at z = sqrt((R + r)^2 - y0^2).
        Exactly on top (y0 = 0) the lateral forces vanish by symmetry on a lattice at
        alpha = 0 and the ball stays on its row: the 2D line.
    vz0 : float or None, default None (0)
        Launch velocity along the plane's normal, m/s.
    runaway_hop : float or None, default None (1)
        The run stops (regime C) at a flight whose centre rises more than this many R above
        R + r, the height on top of a plane sphere: in 3D a runaway shows first as high hops
        while v_x is still modest.  In (0, inf).
    tile_length, tile_width : float or None, default None (1024 and 64 sphere diameters)
        The disordered plane's periodic tile along x and y, m, at least 8 (R + r) each.  A
        lattice's tile is a whole number of its cells, which repeats it exactly (no field).
    section : bool, default False
        Record the section (the state each time the centre passes above a line-ball top,
        `Run.section`) in the run's record, also when the run is computed by a sweep.  Left
        out of the store key when False.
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
    lift0: float = 0.0
    integrator: str = "gear"
    dt: float | None = None
    line_balls: int = 200
    max_time: float = 300.0
    window: int = 500
    rest_speed: float = 1e-3
    rest_time: float = 0.05
    runaway_flight: float = 10.0
    runaway_speedup: float = 2.0
    geometry: str = "line"
    lattice: str | None = None
    alpha_deg: float | None = None
    coverage: float | None = None
    y0: float | None = None
    vz0: float | None = None
    runaway_hop: float | None = None
    tile_length: float | None = None
    tile_width: float | None = None
    section: bool = False
    packing: str | None = None
    event_speed: float | None = None
    beta0: float | None = None

    def __post_init__(self) -> None:
        own = "Scenario"
        s = object.__setattr__
        check_choice(own, "geometry", self.geometry, GEOMETRIES)
        if self.geometry == "line":
            for name in PLANE_FIELDS:
                if getattr(self, name) is not None:
                    raise ParameterError(_message(
                        own, name, "None with geometry='line' (it describes the plane: give "
                        "geometry='plane')", getattr(self, name)))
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
            if self.epsilon != 0.0:
                raise ParameterError(_message(
                    own, "epsilon", "0 when 'epsilon_max' is given (a disordered line draws "
                    "every gap from [0, epsilon_max])", self.epsilon))
        if self.geometry == "line":
            check_spacing(own, self.phi, self.epsilon if self.epsilon_max is None
                          else self.epsilon_max, "epsilon" if self.epsilon_max is None
                          else "epsilon_max")
        s(self, "seed", check_int(own, "seed", self.seed, 0, 2**63 - 1))
        s(self, "g", check_real(own, "g", self.g, 0, None))
        check_choice(own, "inertia", self.inertia, INERTIAS)
        check_choice(own, "start", self.start, STARTS)
        for name in ("vx0", "vy0") + (("omega0",) if self.geometry == "line" else ()):
            s(self, name, check_real(own, name, getattr(self, name)))
        s(self, "lift0", check_real(own, "lift0", self.lift0, -MAX_STATIC_OVERLAP * self.r,
                                    10.0 * (self.R + self.r)))
        if self.lift0 != 0.0 and self.start != "top":
            raise ParameterError(_message(own, "lift0", "0 unless start is 'top' (it is the "
                                          "height above line ball 0's top)", self.lift0))
        if not isinstance(self.section, (bool,)):
            import numpy as np

            if not isinstance(self.section, np.bool_):
                raise ParameterError(_message(own, "section", "a bool", self.section))
            s(self, "section", bool(self.section))
        check_choice(own, "integrator", self.integrator, INTEGRATORS)
        for name, lo, hi, lo_open in (("event_speed", 0, None, self.e_n < 1), ("beta0", -1, 1, 0)):
            if (v := getattr(self, name)) is not None and self.integrator != "event":
                raise ParameterError(_message(own, name, f"None with integrator="
                                              f"{self.integrator!r} (only 'event' has it)", v))
            if v is not None:  # event_speed 0 with e_n < 1: inelastic collapse in a valley
                s(self, name, check_real(own, name, v, lo, hi, lo_open))
        if self.geometry == "plane":
            self._check_plane()
        s(self, "line_balls", check_int(own, "line_balls", self.line_balls, 1, MAX_LINE_BALLS))
        s(self, "max_time", check_real(own, "max_time", self.max_time, 0, None, lo_open=True))
        s(self, "window", check_int(own, "window", self.window, 1, 10**9))
        s(self, "rest_speed", check_real(own, "rest_speed", self.rest_speed, 0, None, lo_open=True))
        s(self, "rest_time", check_real(own, "rest_time", self.rest_time, 0, None, lo_open=True))
        s(self, "runaway_flight",
          check_real(own, "runaway_flight", self.runaway_flight, 0, None, lo_open=True))
        s(self, "runaway_speedup", check_real(own, "runaway_speedup", self.runaway_speedup, 1,
                                              None))
        if self.dt is not None:
            s(self, "dt", check_real(own, "dt", self.dt, 0, None, lo_open=True))
        self._check_derived()
        if self.dt is not None:
            limit = self.dt_max
            try:
                check_real(own, "dt", self.dt, 0, limit, lo_open=True)
            except ParameterError as exc:
                raise ParameterError(
                    f"{exc} The limit min(t_c/10, tau_eff/8) resolves the collision time "
                    f"t_c = {self.collision_time:.4g} s and the effective damping time "
                    f"tau_eff = {self.effective_damping_time:.4g} s of {self.contacts_at_rest} contacts "
                    f"(docs/model.md, \"The timestep\")."
                ) from None
        speed = math.hypot(self.vx0, self.vy0, self.vz0 or 0.0)
        if speed * self.timestep > self.r:
            what = "|(vx0, vy0)|" if self.geometry == "line" else "|(vx0, vy0, vz0)|"
            raise ParameterError(
                f"The launch speed {what} = {speed:.4g} m/s of Scenario moves the ball "
                f"more than r = {self.r:g} m in one timestep ({self.dt_reason}): no contact "
                f"could be resolved; it must be at most r / dt = {self.r / self.timestep:.4g} m/s.")
        self._check_budget()

    def _check_plane(self) -> None:
        """The plane's own fields (geometry="plane"), after the material's."""
        own = "Scenario"
        s = object.__setattr__
        if self.epsilon_max is not None:
            raise ParameterError(_message(own, "epsilon_max", "None on the plane (the "
                                          "disordered plane is lattice=None with a coverage)",
                                          self.epsilon_max))
        if self.start != "top":
            raise ParameterError(_message(own, "start", "'top' on the plane (the launch is "
                                          "just in contact above plane sphere 0)", self.start))
        if self.inertia != "sphere":
            raise ParameterError(_message(own, "inertia", "'sphere' on the plane (a disc's "
                                          "inertia is not isotropic)", self.inertia))
        check_choice(own, "integrator", self.integrator, ("gear", "hybrid", "event"))
        if self.lift0 != 0.0:
            raise ParameterError(_message(own, "lift0", "0 on the plane (a launch from a "
                                          "section state is the line's)", self.lift0))
        if self.section:
            raise ParameterError(_message(own, "section", "False on the plane (the section "
                                          "is the line's)", self.section))
        if self.packing is not None:
            check_choice(own, "packing", self.packing, PACKINGS)
            if self.coverage is None:
                raise ParameterError(_message(
                    own, "packing", "None without a coverage (it says how the disordered "
                    "plane, lattice=None with a coverage, is made)", self.packing))
        if self.lattice is not None:
            check_choice(own, "lattice", self.lattice, LATTICES)
            if self.coverage is not None:
                raise ParameterError(_message(
                    own, "coverage", f"None with a lattice (lattice={self.lattice!r}; the "
                    "disordered plane is lattice=None with a coverage)", self.coverage))
        reach = (1.0 + self.phi) * self.r
        if self.coverage is None:  # a lattice
            a = self.pitch
            if self.alpha_deg is not None:
                s(self, "alpha_deg",
                  check_real(own, "alpha_deg", self.alpha_deg, 0, 90, hi_open=True))
            root = math.sqrt(2.0) if self.plane_kind == "square" else math.sqrt(3.0)
            if a / root >= reach:
                eps_max = reach * root / (2.0 * self.r) - 1.0
                if eps_max <= 0.0:  # no gap will do: the sphere is too small for the lattice
                    raise ParameterError(_message(
                        own, "phi", f"a float above {2.0 / root - 1.0:.6g} on the "
                        f"{self.plane_kind} lattice (a smaller sphere falls through the "
                        "lattice's hole even at epsilon = 0)", self.phi))
                raise ParameterError(_message(
                    own, "epsilon", f"a float in the range [0, {eps_max:.6g}) for phi = "
                    f"{self.phi:g} on the {self.plane_kind} lattice (a wider gap opens a hole "
                    f"the ball falls through)", self.epsilon))
            for name in ("tile_length", "tile_width"):
                if getattr(self, name) is not None:
                    raise ParameterError(_message(
                        own, name, "None on a lattice (its tile is a whole number of the "
                        "lattice's cells, which repeats it exactly)", getattr(self, name)))
        else:
            cmax = COVERAGE_MAX_FRACTION * RSA_JAMMING / (1.0 + self.epsilon) ** 2
            dmax = DENSE_MAX / (1.0 + self.epsilon) ** 2
            c = check_real(own, "coverage", self.coverage, 0, None, lo_open=True)
            if self.plane_packing == "rsa" and c > cmax:
                raise ParameterError(_message(
                    own, "coverage", f"a float in the range (0, {cmax:.4g}] for packing 'rsa' "
                    f"(random sequential addition jams at {cmax / COVERAGE_MAX_FRACTION:.4g}; "
                    f"packing 'dense' reaches {dmax:.4g})", c))
            if self.plane_packing == "dense" and c > dmax:
                raise ParameterError(_message(own, "coverage", f"a float in the range (0, "
                    f"{dmax:.4g}] for packing 'dense' (its relaxation slows down sharply "
                    f"towards jamming beyond {DENSE_MAX:g} / (1 + epsilon)^2)", c))
            s(self, "coverage", c)
            if self.alpha_deg is not None:
                a = check_real(own, "alpha_deg", self.alpha_deg, 0, 90, hi_open=True)
                if a != 0.0:
                    raise ParameterError(_message(own, "alpha_deg", "None or 0 on the "
                                                  "disordered plane (it is isotropic)", a))
                s(self, "alpha_deg", a)
            for name in ("tile_length", "tile_width"):
                v = getattr(self, name)
                if v is not None:
                    s(self, name, check_real(own, name, v, 8.0 * reach, None))
        if self.y0 is not None:
            lim = self.r * (1.0 + self.epsilon)
            s(self, "y0", check_real(own, "y0", self.y0, -lim, lim, lo_open=True,
                                     hi_open=True))
        if self.vz0 is not None:
            s(self, "vz0", check_real(own, "vz0", self.vz0))
        if self.runaway_hop is not None:
            s(self, "runaway_hop",
              check_real(own, "runaway_hop", self.runaway_hop, 0, None, lo_open=True))
        om = self.omega0
        if isinstance(om, (int, float)) and not isinstance(om, bool) and om == 0:
            om = (0.0, 0.0, 0.0)
        import numpy as np

        # a sequence of three: a dict or a set is not one (a dict's keys would be taken)
        if not isinstance(om, (tuple, list, np.ndarray)) or len(om) != 3:
            raise ParameterError(_message(own, "omega0", "a tuple of 3 floats (omega_x, "
                                          "omega_y, omega_z) in rad/s on the plane", om))
        s(self, "omega0", tuple(check_real(own, "omega0", w) for w in om))

    def __repr__(self) -> str:
        """The constructor call; the plane's fields only where they are given."""
        parts = [f"{f.name}={getattr(self, f.name)!r}" for f in dataclasses.fields(self)
                 if not (f.name in PLANE_FIELDS and getattr(self, f.name) is None)
                 and not (f.name == "geometry" and self.geometry == "line")]
        return f"Scenario({', '.join(parts)})"

    # ---------------------------------------------------------------- validation of derived
    def _check_derived(self) -> None:
        """Every derived quantity finite and positive, every energy scale finite, the contact
        stiff enough to carry the ball; else one line naming the quantity and its inputs."""
        def fmt(**kw):
            return ", ".join(f"{k} = {v:.4g}" for k, v in kw.items())

        R = _safe(lambda: self.phi * self.r)
        M = _safe(lambda: self.mass)
        J = _safe(lambda: self.moment_of_inertia)
        # (label, value, inputs as a function: formatted only for the message)
        positive = (
            ("radius R = phi r of the ball (m)", R, lambda: fmt(phi=self.phi, r=self.r)),
            ("mass M = 4/3 pi R^3 rho (kg)", M, lambda: fmt(R=R, rho=self.rho)),
            ("moment of inertia J (kg m^2)", J, lambda: fmt(M=M, R=R)),
            ("collision time t_c (s)", lambda: self.collision_time,
             lambda: fmt(k_n=self.k_n, M=M, e_n=self.e_n)),
            ("slip time tau_s (s)", lambda: self.slip_time,
             lambda: fmt(gamma_s=self.gamma_s, M=M, J=J, R=R)),
            ("effective damping time tau_eff (s)", lambda: self.effective_damping_time,
             lambda: fmt(k_n=self.k_n, e_n=self.e_n, gamma_s=self.gamma_s, M=M)),
            ("default timestep dt (s)", lambda: self.dt_default,
             lambda: fmt(k_n=self.k_n, e_n=self.e_n, gamma_s=self.gamma_s, M=M)))
        for label, value, inputs in positive:
            v = _safe(value) if callable(value) else value
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(
                    f"The derived {label} of Scenario must be a finite positive number; got "
                    f"{v:.4g} from {inputs()}.")
        reach = R + self.r
        finite = (
            ("launch kinetic energy 0.5 M (vx0^2 + vy0^2) (J)",
             lambda: 0.5 * M * (self.vx0**2 + self.vy0**2),
             lambda: fmt(M=M, vx0=self.vx0, vy0=self.vy0)),
            ("launch rotational energy 0.5 J omega0^2 (J)",
             lambda: 0.5 * J * self.omega0_squared,
             lambda: fmt(J=J, omega0=self.omega0)),
            ("potential energy scale M g (R + r) (J)", lambda: M * self.g * reach,
             lambda: fmt(M=M, g=self.g, R=R, r=self.r)),
            ("elastic energy scale k_n (R + r)^2 (J)", lambda: self.k_n * reach**2,
             lambda: fmt(k_n=self.k_n, R=R, r=self.r)),
            ("normal damping gamma_n (kg/s)", lambda: self.gamma_n,
             lambda: fmt(M=M, k_n=self.k_n, e_n=self.e_n)),
            ("length of the line (m)", lambda: self.pitch * (self.line_balls + 60 + self.phi),
             lambda: fmt(r=self.r, line_balls=self.line_balls)))
        for label, value, inputs in finite:
            v = _safe(value)
            if not math.isfinite(v):
                raise ParameterError(
                    f"The derived {label} of Scenario must be finite; got {v:.4g} from "
                    f"{inputs()}.")
        sink = M * self.g / self.k_n
        if sink > MAX_STATIC_OVERLAP * self.r:
            raise ParameterError(
                f"The 'k_n' parameter of Scenario is too soft for this load: the ball's "
                f"weight would press it M g / k_n = {sink:.4g} m into a line ball, more than "
                f"{MAX_STATIC_OVERLAP:g} r = {MAX_STATIC_OVERLAP * self.r:.4g} m (it would pass "
                f"through the line). Got k_n = {self.k_n!r} N/m with M = {M:.4g} kg.")

    def _check_budget(self) -> None:
        """At most MAX_STEPS timesteps: max_time / dt, whatever the line length."""
        steps = self.max_time / self.timestep
        if steps > MAX_STEPS:
            raise ParameterError(
                f"The scenario could take up to max_time / dt = {steps:.3g} timesteps, more than "
                f"the budget of {MAX_STEPS:.3g} (docs/model.md, \"Run budget\"): {self.dt_reason}; "
                f"lower max_time = {self.max_time:g} s or "
                + ("raise dt." if self.dt is not None else "change the parameter that sets dt."))

    # ---------------------------------------------------------------- derived quantities
    @property
    def R(self) -> float:
        """Radius of the moving ball, m: R = phi * r."""
        return self.phi * self.r

    @functools.cached_property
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
        """Decay time of slip under one contact's tangential damping,
        tau_s = 1/(gamma_s (1/M + R^2/J)), s.

        For a sphere tau_s = 2 M / (7 gamma_s).  It is shorter than t_c for small balls
        (r = 0.5 mm at phi = 2.25: tau_s = 1.3e-7 s against t_c = 1.5e-5 s).
        """
        rate = self.gamma_s * (1.0 / self.mass + self.R**2 / self.moment_of_inertia)
        return 1.0 / rate

    @property
    def event_rule(self) -> tuple[float, float]:
        """(event_speed (m/s), beta0) with their defaults: beta0 = -exp(-t_c / tau_s), the
        slip the soft model's viscous tangential force leaves after t_c (docs/event.md)."""
        b = -math.exp(-self.collision_time / self.slip_time) if self.beta0 is None else self.beta0
        return (EVENT_SPEED_DEFAULT if self.event_speed is None else self.event_speed), b

    @property
    def normal_damping_time(self) -> float:
        """Decay time of one contact's normal dashpot, tau_n = M / gamma_n, s (inf for e_n = 1).
        """
        return self.mass / self.gamma_n if self.gamma_n > 0 else math.inf

    @property
    def valley_angles(self) -> tuple[float, ...]:
        """sin(gamma) of the valleys of this line, where the ball touches two line balls at
        +-gamma: (1 + eps) / (1 + phi) for the regular line, a sample of eps in
        [0, epsilon_max] for the disordered one."""
        if self.epsilon_max is None:
            return ((1.0 + self.epsilon) / (1.0 + self.phi),)
        n = _VALLEY_SAMPLES
        return tuple((1.0 + self.epsilon_max * k / (n - 1)) / (1.0 + self.phi)
                     for k in range(n))

    @functools.cached_property
    def effective_damping_time(self) -> float:
        """tau_eff, s: the damping time of the fastest damped mode of the ball, which is that of
        two simultaneous contacts in a valley (docs/model.md, "The timestep").

        1 / tau_eff is the largest of the rates of `valley_damping_rates` over the line's
        valleys, and never smaller than one contact's 1/tau_n and 1/tau_s.  It is 1.9-2.1
        times shorter than min(tau_n, tau_s) for the paper's parameters (Phi = 1.5-4).

        On the plane it is the fastest damped mode of the contacts of a ball at rest in the
        deepest pocket (`pocket_damping_rate`): 3 contacts at the centre of a triangle of the
        triangular lattice, 4 at the centre of a square of the square lattice; on the
        disordered plane 4 contacts of a symmetric pocket, the fastest over pocket widths
        from a/2 to R + r (a generic pocket has 3: the fourth is a margin of safety).
        docs/plane.md, "The timestep".
        """
        if self.geometry == "plane":
            return self._pocket_damping_time()
        rot = self.moment_of_inertia / self.R**2
        rate = max(1.0 / self.slip_time, 1.0 / self.normal_damping_time)
        for sg in self.valley_angles:
            rate = max(rate, *valley_damping_rates(self.gamma_n, self.gamma_s, self.mass, rot, sg))
        return 1.0 / rate

    def _pocket_damping_time(self) -> float:
        reach = self.R + self.r
        rate = max(1.0 / self.slip_time, 1.0 / self.normal_damping_time)
        if self.plane_kind == "disordered":
            lo = min(0.5 * self.pitch / reach, 1.0)
            sines = [lo + (0.999 - lo) * k / (_POCKET_SAMPLES - 1)
                     for k in range(_POCKET_SAMPLES)]
        else:
            sines = [self.hole_radius / reach]
        for sg in sines:
            rate = max(rate, pocket_damping_rate(
                self.gamma_n, self.gamma_s, self.mass, self.moment_of_inertia, self.R,
                pocket_normals(self.contacts_at_rest, sg)))
        return 1.0 / rate

    # ---------------------------------------------------------------- the plane
    @property
    def plane(self) -> PlaneGeometry | None:
        """The plane's fields grouped, at their resolved values (`PlaneGeometry`); None on the
        line.  The constructor, `to_dict` and the store's keys keep them flat (``Scenario(...,
        geometry="plane", lattice=...)``), so this is a view, not a field."""
        kind = self.plane_kind
        if kind is None:
            return None
        return PlaneGeometry(
            kind=kind, lattice=None if kind == "disordered" else kind,
            alpha_deg=0.0 if self.alpha_deg is None else float(self.alpha_deg),
            coverage=self.coverage, packing=self.plane_packing, y0=self.launch_y0, vz0=self.launch_vz0,
            runaway_hop=self.hop_limit, tile_size=self.tile_size)

    @property
    def plane_kind(self) -> str | None:
        """On the plane: "square", "triangular" or "disordered"; None on the line."""
        if self.geometry != "plane":
            return None
        if self.coverage is not None:
            return "disordered"
        return self.lattice or "triangular"

    @property
    def plane_packing(self) -> str | None:
        """On the disordered plane: `packing`, or for None "rsa" up to the coverage RSA
        reaches (`COVERAGE_MAX_FRACTION` of its jamming) and "dense" above it; else None."""
        if self.plane_kind != "disordered":
            return None
        rsa_max = COVERAGE_MAX_FRACTION * RSA_JAMMING / (1.0 + self.epsilon) ** 2
        return self.packing or ("rsa" if self.coverage <= rsa_max else "dense")

    @property
    def hole_radius(self) -> float:
        """Radius of a lattice's deepest hole, m: a / sqrt(2) (square), a / sqrt(3)
        (triangular), a = 2 r (1 + epsilon); NaN on the disordered plane (it needs the
        realisation: `bumpyline.plane.Tile.hole_radius`) and on the line."""
        kind = self.plane_kind
        if kind == "square":
            return self.pitch / math.sqrt(2.0)
        if kind == "triangular":
            return self.pitch / math.sqrt(3.0)
        return math.nan

    @property
    def contacts_at_rest(self) -> int:
        """The most contacts of a ball at rest: 2 in a valley of the line; on the plane 3 on
        the triangular lattice, 4 on the square one and 4 (a margin) on the disordered one."""
        return {"triangular": 3, "square": 4, "disordered": 4}.get(self.plane_kind, 2)

    @property
    def launch_y0(self) -> float:
        """The launch's lateral offset on the plane, m (`y0`, default 5e-4); 0 on the line."""
        if self.geometry != "plane":
            return 0.0
        return DEFAULT_Y0 if self.y0 is None else self.y0

    @property
    def launch_vz0(self) -> float:
        """The launch velocity along the plane's normal, m/s (`vz0`, default 0)."""
        return 0.0 if self.vz0 is None else self.vz0

    @property
    def launch_omega0(self) -> tuple[float, float, float]:
        """The launch angular velocity as a vector, rad/s: `omega0` on the plane, (0, 0,
        omega0) on the line (about z, the line's normal to its plane)."""
        if self.geometry == "plane":
            return tuple(self.omega0)
        return (0.0, 0.0, float(self.omega0))

    @property
    def omega0_squared(self) -> float:
        """|omega0|^2, rad^2/s^2."""
        return float(sum(w * w for w in self.launch_omega0))

    @property
    def hop_limit(self) -> float:
        """`runaway_hop` (default 1) in R: on the plane a flight higher than this many R above
        R + r is a runaway."""
        return 1.0 if self.runaway_hop is None else self.runaway_hop

    @property
    def tile_size(self) -> tuple[float, float] | None:
        """(length, width) of the disordered plane's tile, m (default 1024 x 64 sphere
        diameters); None for a lattice and the line."""
        if self.plane_kind != "disordered":
            return None
        d = 2.0 * self.r
        return (TILE_LENGTH_DIAMETERS * d if self.tile_length is None else self.tile_length,
                TILE_WIDTH_DIAMETERS * d if self.tile_width is None else self.tile_width)

    @property
    def dt_default(self) -> float:
        """The derived timestep, s: min(t_c / 50, tau_eff / 10)."""
        return min(self.collision_time / STEPS_PER_COLLISION,
                   self.effective_damping_time / STEPS_PER_DAMPING_TIME)

    @property
    def dt_max(self) -> float:
        """The largest timestep accepted, s: min(t_c / 10, tau_eff / 8)."""
        return min(self.collision_time / MIN_STEPS_PER_COLLISION,
                   self.effective_damping_time / MIN_STEPS_PER_DAMPING_TIME)

    @property
    def dt_reason(self) -> str:
        """What sets the timestep, in words (for messages)."""
        if self.dt is not None:
            return f"dt = {self.dt:.4g} s is given"
        if self.collision_time / STEPS_PER_COLLISION <= \
                self.effective_damping_time / STEPS_PER_DAMPING_TIME:
            return (f"dt = t_c/{STEPS_PER_COLLISION} = {self.dt_default:.4g} s, set by the "
                    f"collision time (k_n = {self.k_n:g} N/m, M = {self.mass:.4g} kg)")
        return (f"dt = tau_eff/{STEPS_PER_DAMPING_TIME} = {self.dt_default:.4g} s, set by the "
                f"damping (gamma_s = {self.gamma_s:g} kg/s, e_n = {self.e_n:g}, "
                f"M = {self.mass:.4g} kg)")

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
    def launch_speed(self) -> float:
        """The launch's kinetic energy as a speed, m/s: sqrt(vx0^2 + vy0^2 + (J/M) omega0^2)
        (the spin can turn into speed).  A ball slower than this is braking from its launch."""
        return math.sqrt(self.vx0 ** 2 + self.vy0 ** 2
                         + self.moment_of_inertia / self.mass * self.omega0 ** 2)

    @property
    def gamma_max(self) -> float:
        """The geometric maximal impact angle arcsin((1 + eps)/(1 + phi)) at the mean epsilon,
        rad.  On a lattice plane: the angle from the normal of the contacts of a ball in the
        deepest hole, arcsin(hole_radius / (R + r)); NaN on the disordered plane."""
        if self.geometry == "plane":
            return math.asin(min(self.hole_radius / (self.R + self.r), 1.0)) \
                if self.plane_kind != "disordered" else math.nan
        return math.asin((1.0 + self.mean_epsilon) / (1.0 + self.phi))

    @property
    def theta_deg(self) -> float:
        """Inclination in degrees."""
        return math.degrees(math.asin(self.sin_theta))

    @classmethod
    def from_theta_deg(cls, theta_deg: float, **kwargs) -> Scenario:
        """Build a Scenario from the inclination in degrees, in [0, 90) with sin(theta) < 1."""
        theta = check_real("Scenario", "theta_deg", theta_deg, 0, 90, hi_open=True)
        sin_theta = math.sin(math.radians(theta))
        if not sin_theta < 1.0:
            raise ParameterError(_message(
                "Scenario", "theta_deg", "a float in the range [0, 90) whose sine is below 1 in "
                "double precision (theta_deg <= 89.9999993)", theta_deg))
        return cls(sin_theta=sin_theta, **kwargs)

    def derived(self) -> dict[str, float]:
        """The derived quantities a summary reports, SI units."""
        return {
            "R": self.R,
            "mass": self.mass,
            "moment_of_inertia": self.moment_of_inertia,
            "gamma_n": self.gamma_n,
            "collision_time": self.collision_time,
            "slip_time": self.slip_time,
            "effective_damping_time": self.effective_damping_time,
            "dt": self.timestep,
            "gamma_max_deg": math.degrees(self.gamma_max),
        }

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (JSON-ready: the plane's omega0 as a list);
        `Scenario(**d)` rebuilds it.  On the line, `geometry` and the plane's fields (all at
        their line values, None) are left out, so a line's dict, as a store keeps it, is the
        2D one."""
        d = dataclasses.asdict(self)
        if self.geometry == "line":
            for name in ("geometry",) + PLANE_FIELDS:
                d.pop(name)
        for name in EVENT_FIELDS if self.integrator != "event" else ():  # older runs' keys
            d.pop(name)
        if isinstance(d["omega0"], tuple):
            d["omega0"] = list(d["omega0"])
        return d

    def trajectory_dict(self) -> dict[str, Any]:
        """The fields that decide the run's trajectory and record: what the store keys on.

        `to_dict()`, normalised so that scenarios that run identically are equal: the timestep
        is resolved (dt = None and dt = dt_default are one run), a regular line (or a
        disordered one with epsilon_max = 0, whose gaps are all 0) drops `seed` and has
        epsilon_max None, and -0.0 is 0.0.
        """
        d = self.to_dict()
        d["dt"] = self.timestep
        if self.integrator == "event":  # defaults resolved: None and the default are one run
            d["event_speed"], d["beta0"] = self.event_rule
        if self.geometry == "plane":
            return self._plane_trajectory_dict(d)
        for name in ("geometry",) + PLANE_FIELDS:  # the line's key is the 2D key
            d.pop(name, None)
        if self.epsilon_max is None or self.epsilon_max == 0.0:
            d["epsilon_max"] = None
            d.pop("seed")
        # run controls added later: their default leaves the keys of older runs unchanged
        if d["lift0"] == 0.0:
            d.pop("lift0")
        if not d["section"]:
            d.pop("section")
        for k, v in d.items():
            if isinstance(v, float):
                d[k] = v + 0.0  # -0.0 -> 0.0
        return d

    def _plane_trajectory_dict(self, d: dict[str, Any]) -> dict[str, Any]:
        """The plane's key: defaults resolved (None and the default value are one run), and
        only the fields of its kind of plane (a lattice's has no seed, coverage or tile, the
        disordered plane's no lattice or alpha); no line-only field."""
        kind = self.plane_kind
        d["lattice"] = None if kind == "disordered" else kind
        d["y0"] = self.launch_y0
        d["vz0"] = self.launch_vz0
        d["runaway_hop"] = self.hop_limit
        d["omega0"] = [w + 0.0 for w in self.launch_omega0]
        for name in ("epsilon_max", "start", "inertia", "lift0", "section"):  # fixed on the plane
            d.pop(name)
        if kind == "disordered":
            d["tile_length"], d["tile_width"] = self.tile_size
            d.pop("alpha_deg")
            if self.plane_packing == "rsa":  # the key of a plane made before the dense one
                d.pop("packing")
            else:
                d["packing"] = self.plane_packing
        else:
            d["alpha_deg"] = 0.0 if self.alpha_deg is None else self.alpha_deg
            for name in ("seed", "coverage", "tile_length", "tile_width", "packing"):
                d.pop(name)
        for k, v in d.items():
            if isinstance(v, float):
                d[k] = v + 0.0
        return d

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        """Build from a dict, refusing unknown keys with a one-line message."""
        if not isinstance(d, Mapping):
            raise ParameterError(_message("Scenario.from_dict", "d", "a dict of Scenario "
                                          "fields", d))
        names = set(cls.field_names())
        for key in d:
            if key not in names:
                raise ParameterError(
                    f"Unknown Scenario parameter {key!r}; known parameters: {', '.join(sorted(names))}."
                )
        return cls(**d)
