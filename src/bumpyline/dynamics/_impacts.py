"""The bouncing regime with instantaneous collisions, as a map from impact to impact: steady
state or growth, the v(x) law, and the Lyapunov exponent by tangent dynamics
(docs/dynamics.md, "The bouncing regime, event-driven").

The rigid ball of the event-driven integrator (docs/event.md) in the bouncing regime collides
only in fast, instantaneous collisions: its motion is a sequence of exact parabolas (constant
omega) joined by the collision of `bumpyline._kernel_physics.collision_impulse` (e_n,
Walton's sticking or sliding rule with beta0 and mu).  On a regular line every line ball is
alike, so the state just after an impact, s = (xi, y, v_x, v_y, omega) with xi = x - x_k the
position relative to the line ball k that was hit, fixes the motion to the next impact: the
*impact map* s -> s', `ImpactMap.step`.  It is smooth between grazing events (a flight that
touches a line ball's circle tangentially, where the line ball hit changes), and its flight
time depends on s (the saltation of the impact time is in the map: the next impact is found
anew from each state).

The map is that of the event integrator's kernel, written here in numpy on scalars so that
it can be differenced: the same collision, the same flight (the first entering root of the
quartic |p(t) - c_k|^2 = (R + r)^2), xi kept relative to the line ball hit so that no
precision is lost over long runs.  A test compares its impacts with the kernel's
(tests/test_impacts.py).  An approach slower than the event integrator's `event_speed`, where
the kernel would start a soft contact, is counted (`slow`), not modelled.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._json import jsonable
from ..scenario import ParameterError, Scenario, check_int, check_real
from ._section import OrbitError

#: The relative step of the impact map's finite-difference Jacobian (in the range 1e-9 to
#: 1e-8 where the exponents agree; at 1e-7 the map is no longer linear over the step: docs/dynamics.md, "The bouncing regime, event-driven").
IMPACT_FD_STEP = 1e-8


@dataclass(frozen=True)
class ImpactMap:
    """The rigid ball's map from one impact to the next on a regular line (SI units).

    Build it with `ImpactMap.from_scenario`.  `reach` = R + r (m), `pitch` (m), `gx` = g sin
    theta and `gy` = -g cos theta (m/s^2), the collision's `e_n`, `beta0`, `mu`, 1/M
    (`inv_m`, 1/kg), 1/J (`inv_j`, 1/(kg m^2)), the ball's radius `R` (m) and the event
    integrator's threshold `event_speed` (m/s).
    """

    reach: float
    pitch: float
    gx: float
    gy: float
    e_n: float
    beta0: float
    mu: float
    inv_m: float
    inv_j: float
    R: float
    event_speed: float

    @classmethod
    def from_scenario(cls, s: Scenario) -> ImpactMap:
        """The map of a scenario on the regular line (any integrator: the collision's beta0
        and event_speed are `Scenario.event_rule`'s, resolved as for integrator='event')."""
        if s.geometry != "line" or s.epsilon_max is not None:
            raise ParameterError(f"The 'geometry' parameter of ImpactMap must be a regular line "
                                 f"(geometry='line', no epsilon_max). Got {s.geometry!r} "
                                 f"(epsilon_max={s.epsilon_max!r}) instead.")
        beta0 = s.beta0 if s.beta0 is not None else -math.exp(-s.collision_time / s.slip_time)
        speed = 0.1 if s.event_speed is None else s.event_speed
        return cls(reach=s.R + s.r, pitch=s.pitch, gx=s.g * s.sin_theta,
                   gy=-s.g * math.sqrt(1.0 - s.sin_theta ** 2), e_n=s.e_n, beta0=beta0,
                   mu=s.mu, inv_m=1.0 / s.mass, inv_j=1.0 / s.moment_of_inertia, R=s.R,
                   event_speed=speed)

    @property
    def valley_height(self) -> float:
        """Height of the centre touching two neighbours in a valley, m: below it the ball
        must touch a line ball, so every flight ends above it."""
        return math.sqrt(self.reach ** 2 - (0.5 * self.pitch) ** 2)

    def flight(self, s) -> tuple[float, int]:
        """(t, j): the time of the next contact from state s and the line ball hit, j pitches
        from the current one (the first entering root of the quartic over the line balls in
        reach where the centre is below R + r)."""
        xi, y, vx, vy, _ = s
        a, p, gx, gy = self.reach, self.pitch, self.gx, self.gy
        # the ball must touch a line ball before its centre sinks below the valley height
        t_end = _last_root(0.5 * gy, vy, y - (1.0 - 1e-9) * self.valley_height)
        if not t_end > 0:
            raise OrbitError("A flight that starts below the valley height: not a state "
                             "of the map.")
        disc = vy * vy - 2.0 * gy * (y - a)
        spans = [(0.0, t_end)]
        if disc > 0:  # y > a between the roots r1 < r2
            q = math.sqrt(disc)
            r1, r2 = sorted(((-vy + q) / gy, (-vy - q) / gy))
            spans = [(lo, hi) for lo, hi in ((0.0, min(r1, t_end)), (max(r2, 0.0), t_end))
                     if hi > lo]
        best_t, best_j = math.inf, 0
        for lo, hi in spans:
            ts = [lo, hi]
            tx = -vx / gx if gx != 0 else -1.0
            if lo < tx < hi:
                ts.append(tx)
            xs = [xi + vx * t + 0.5 * gx * t * t for t in ts]
            # the quartic about the span's start, where the ball is within reach of the line
            # balls it may hit: about t = 0, a line ball kilometres away would make its
            # coefficients cancel (|p - c|^2 ~ 1e7 m^2 against (R + r)^2 ~ 3e-4 m^2)
            x_lo, y_lo = xs[0], y + vy * lo + 0.5 * gy * lo * lo
            vx_lo, vy_lo = vx + gx * lo, vy + gy * lo
            for j in range(math.ceil((min(xs) - a) / p), math.floor((max(xs) + a) / p) + 1):
                # a span that starts at the fall through y = a may start on a line ball's
                # top (tau = 0); the first span starts on the circle just left (exit root)
                t = lo + _entering_root(x_lo - j * p, y_lo, vx_lo, vy_lo, gx, gy, a,
                                        (hi - lo) * (1 + 1e-12) + 1e-15,
                                        -1e-12 * (hi - lo) if lo > 0 else 0.0)
                if t < best_t:
                    best_t, best_j = t, j
        if not math.isfinite(best_t):
            raise OrbitError("No contact found in a flight: not a state of the map.")
        return best_t, best_j

    def collide(self, dx, y, vx, vy, w):
        """The collision at relative position (dx, y) from the line ball's centre: the
        velocities after it (vx, vy, omega), and (v_n, v_t, sticking) before it."""
        d = math.hypot(dx, y)
        nx, ny = dx / d, y / d
        vn = vx * nx + vy * ny
        vt = vx * ny - vy * nx
        vs = vt + w * self.R
        inv_m, inv_j, R = self.inv_m, self.inv_j, self.R
        jn = (1.0 + self.e_n) * (-vn) / inv_m
        m_t = 1.0 / (inv_m + R * R * inv_j)
        stick = m_t * (1.0 + self.beta0)
        c = -stick if stick * abs(vs) <= self.mu * jn else -self.mu * jn / abs(vs)
        jt = c * vs
        return ((vx + (jn * nx + jt * ny) * inv_m, vy + (jn * ny - jt * nx) * inv_m,
                 w + R * jt * inv_j), (vn, vt, c == -stick))

    def step(self, s) -> tuple[np.ndarray, int, float, dict]:
        """One impact: (s', j, t, info) with s' the state after the next collision (xi
        relative to the line ball hit), j the pitches advanced, t the flight time and info
        the collision's ``v_n``, ``v_t``, ``gamma`` (the impact angle, rad: n = (sin gamma,
        cos gamma)), ``sticking`` and ``slow`` (an approach slower than event_speed)."""
        xi, y, vx, vy, w = (float(v) for v in s)
        t, j = self.flight(s)
        dx = xi + vx * t + 0.5 * self.gx * t * t - j * self.pitch
        y1 = y + vy * t + 0.5 * self.gy * t * t
        vx1, vy1 = vx + self.gx * t, vy + self.gy * t
        (vx2, vy2, w2), (vn, vt, sticking) = self.collide(dx, y1, vx1, vy1, w)
        info = {"v_n": vn, "v_t": vt, "gamma": math.atan2(dx, y1), "sticking": sticking,
                "slow": -vn <= self.event_speed}
        return np.array([dx, y1, vx2, vy2, w2]), j, t, info

    def scales(self, s) -> np.ndarray:
        """The co-moving scales of a state's components: (pitch, pitch, |v|, |v|, |v| / R)."""
        v = math.hypot(s[2], s[3])
        return np.array([self.pitch, self.pitch, v, v, v / self.R])

    def jacobian(self, s, h: float = IMPACT_FD_STEP, one_sided: bool = False) -> np.ndarray:
        """The 5 x 5 Jacobian of `step` at s in the co-moving variables s / scales(s) (each
        column a centred difference of relative step h).  Raises OrbitError if the two sides
        hit different line balls (a grazing event within the step), unless `one_sided`: then
        such a column is the one-sided difference on the side that hits the base state's
        line ball (the derivative of the branch the trajectory is on; error O(h))."""
        s = np.asarray(s, dtype=float)
        s1, j, _, _ = self.step(s)
        sc_in, sc_out = self.scales(s), self.scales(s1)
        jac = np.empty((5, 5))
        for i in range(5):
            e = np.zeros(5)
            e[i] = h * sc_in[i]
            sp, jp, _, _ = self.step(s + e)
            sm, jm, _, _ = self.step(s - e)
            if jp == j and jm == j:
                jac[:, i] = (sp - sm) / (2.0 * h) / sc_out
            elif one_sided and (jp == j or jm == j):
                jac[:, i] = ((sp - s1) if jp == j else (s1 - sm)) / h / sc_out
            else:
                raise OrbitError(f"A grazing event within the difference step h = {h:g}.")
        return jac


def _last_root(a2, a1, a0):
    """The larger real root of a2 t^2 + a1 t + a0 (a2 < 0), or nan."""
    disc = a1 * a1 - 4.0 * a2 * a0
    if disc < 0:
        return math.nan
    q = math.sqrt(disc)
    return max((-a1 + q) / (2 * a2), (-a1 - q) / (2 * a2))


def _entering_root(dx, y, vx, vy, gx, gy, a, t_max, t_min=0.0):
    """The first t in (t_min, t_max] (t_min <= 0) where |(dx, y) + v t + g t^2 / 2| falls through a (the
    distance decreasing), polished by Newton's method; inf if none."""
    ax, ay = 0.5 * gx, 0.5 * gy
    f = np.array([ax * ax + ay * ay, 2.0 * (ax * vx + ay * vy),
                  vx * vx + 2.0 * ax * dx + vy * vy + 2.0 * ay * y,
                  2.0 * (vx * dx + vy * y), dx * dx + y * y - a * a])
    df = np.polyder(f)
    best = math.inf
    for z in np.roots(f):
        if abs(z.imag) > 1e-6 * (1.0 + abs(z.real)):
            continue
        t = z.real
        for _ in range(3):
            d = np.polyval(df, t)
            if d == 0:
                break
            t -= np.polyval(f, t) / d
        if (t_min < t <= t_max if t_min < 0 else 0.0 < t <= t_max) \
                and np.polyval(df, t) < 0 and t < best:
            best = t
    return best


# ------------------------------------------------------------------ the Lyapunov exponent
def qr_exponents(jacobians, *, count: int = 5, seed: int = 0) -> np.ndarray:
    """Benettin's method: the log stretches of `count` tangent directions along a product of
    Jacobians (an iterable of d x d arrays), re-orthonormalised by a QR step after each.
    Returns an (n, count) array of the logs of R's diagonal: the exponents per step are its
    column means.  The first directions are random (`seed`)."""
    out, q = [], None
    for jac in jacobians:
        jac = np.asarray(jac, dtype=float)
        if q is None:
            rng = np.random.default_rng(seed)
            q = np.linalg.qr(rng.standard_normal((jac.shape[1], count)))[0]
        q, r = np.linalg.qr(jac @ q)
        d = np.diag(r)
        q = q * np.sign(d)
        out.append(np.log(np.abs(d)))
    return np.array(out).reshape(-1, count)


def launch_state(m: ImpactMap, vx0: float, vy0: float = 0.0, omega0: float = 0.0):
    """The state of a launch from the top of line ball 0 (the kernel's start='top')."""
    return np.array([0.0, m.reach, float(vx0), float(vy0), float(omega0)])


def impact_lyapunov(m: ImpactMap, s0, impacts: int, *, h: float = IMPACT_FD_STEP,
                    seeds: Sequence[int] = (0,), count: int = 2) -> dict[str, Any]:
    """Follow the map from s0 for `impacts` impacts with its tangent dynamics (the
    finite-difference Jacobian in the co-moving variables, step h, and `qr_exponents`).
    Stops early at an approach slower than event_speed (where the event integrator's soft
    contact would take over: ``end`` = "slow") or a grazing event on both sides of the
    state within h/1000 (``end`` = "grazing").  A grazing event within the centred step h is
    retried at h/10 and h/100, then one-sided at h/100 and h/1000 (``retries`` counts the
    retries).

    Returns a dict: ``logs`` ((n, count) log stretches per impact, from the first of the
    initial tangent directions `seeds`; ``logs_by_seed`` all of them), ``speed`` (|v| after each
    impact, m/s), ``x`` (the distance travelled at each impact, m), ``flight`` (flight times,
    s), ``end``, ``impacts`` done."""
    impacts = check_int("impact_lyapunov", "impacts", impacts, 1, 10**6)
    s = np.asarray(s0, dtype=float)
    speed, xs, flights = [], [], []
    k, end = 0, "impacts"
    jacs = []
    retries = 0
    for _ in range(impacts):
        jac = None
        # a grazing event within the step: a smaller one, then one-sided on the base's branch
        for hh, side in ((h, False), (0.1 * h, False), (0.01 * h, False), (0.01 * h, True),
                         (0.001 * h, True)):
            try:
                jac = m.jacobian(s, hh, one_sided=side)
                break
            except OrbitError:
                retries += 1
        if jac is None:
            end = "grazing"
            break
        s1, j, t, info = m.step(s)
        if info["slow"]:
            end = "slow"
            break
        jacs.append(jac)
        k += j
        s = s1
        speed.append(math.hypot(s[2], s[3]))
        xs.append(k * m.pitch + s[0])
        flights.append(t)
    by_seed = [qr_exponents(jacs, count=count, seed=sd) if jacs else np.zeros((0, count))
               for sd in seeds]
    return {"logs": by_seed[0], "logs_by_seed": by_seed, "speed": np.array(speed), "x": np.array(xs),
            "flight": np.array(flights), "end": end, "impacts": len(jacs), "retries": retries}


def _block_mean(values, blocks: int = 10) -> tuple[float, float]:
    """The mean of a series and its error from `blocks` consecutive block means (their
    standard deviation over sqrt(blocks)): the error of a correlated series."""
    v = np.asarray(values, dtype=float)
    if len(v) < 2 * blocks:
        raise OrbitError(f"Too short a series ({len(v)} values) for {blocks} blocks.")
    means = np.array([b.mean() for b in np.array_split(v, blocks)])
    return float(v.mean()), float(means.std(ddof=1) / math.sqrt(blocks))


# ------------------------------------------------------------------ steady state
def steady_state(runs: Sequence[tuple], *, level: float = 0.95) -> dict[str, Any]:
    """The steady-state criterion of the event-driven bouncing study, fixed before its runs
    (docs/dynamics.md, "The bouncing regime, event-driven").

    Each run (x, v, w) is one independent launch: positions x (m, from the launch), speeds v
    (m/s) and weights w (s: the windows' durations).  Over the last half of the common
    distance X (the shortest run's last x), a straight line v = c + b x is fitted to each
    launch (weighted by w); its rise over the last half is b X / 2.  **Steady** when the mean
    rise over the launches is within t_{level, N-1} standard errors (the standard deviation
    of the launches' rises over sqrt(N)) of 0: the chaotic flights correlate a run with
    itself over kilometres, so only independent launches give an honest error.  Otherwise
    "growing" (rise > 0) or "slowing".

    Returns ``verdict``, ``rise`` (mean, m/s), ``rise_error`` (its standard error),
    ``t_crit``, ``rises`` (per launch), ``speed`` (the launches' mean v over the last half),
    ``distance`` X (m), ``launches`` N.
    """
    from scipy import stats

    level = check_real("steady_state", "level", level, 0, 1, lo_open=True, hi_open=True)
    if len(runs) < 2:
        raise ParameterError(f"The 'runs' parameter of steady_state must hold at least 2 "
                             f"launches. Got {len(runs)} instead.")
    big_x = min(float(np.max(r[0])) for r in runs)
    rises, means = [], []
    for x, v, w in runs:
        x, v, w = (np.asarray(a, dtype=float) for a in (x, v, w))
        sel = (x >= 0.5 * big_x) & (x <= big_x)
        if sel.sum() < 3 or np.ptp(x[sel]) == 0:
            raise OrbitError("Too few samples in the last half of a launch to judge a steady "
                             "state.")
        b = np.polyfit(x[sel], v[sel], 1, w=np.sqrt(w[sel]))[0]
        rises.append(b * 0.5 * big_x)
        means.append(np.average(v[sel], weights=w[sel]))
    rises = np.array(rises)
    n = len(rises)
    err = float(rises.std(ddof=1) / math.sqrt(n))
    t_crit = float(stats.t.ppf(0.5 + 0.5 * level, n - 1))
    rise = float(rises.mean())
    verdict = "steady" if abs(rise) <= t_crit * err else ("growing" if rise > 0 else "slowing")
    return {"verdict": verdict, "rise": rise, "rise_error": err, "t_crit": t_crit,
            "rises": rises.tolist(), "speed": float(np.mean(means)), "distance": big_x,
            "launches": n}


# ------------------------------------------------------------------ the v(x) laws
def _laws():
    return {
        "constant": (lambda x, c: np.full_like(x, c), 1),
        "linear": (lambda x, c0, c1: c0 + c1 * x, 2),
        "sqrt": (lambda x, c0, c1: np.sqrt(np.maximum(c0 + c1 * x, 0.0)), 2),
        "power": (lambda x, a, b: a * np.power(x, b), 2),
        "saturating": (lambda x, vinf, dv, ell: vinf - dv * np.exp(-x / ell), 3),
    }


def fit_speed_laws(x, profiles, *, boot: int = 200, seed: int = 0) -> dict[str, Any]:
    """Fit v(x) laws to the launch-mean profile: `x` (m, bin centres, > 0) and `profiles`
    ((N, n) array: each launch's mean v in each bin, m/s).  The laws: constant; linear
    c0 + c1 x; sqrt, v^2 = c0 + c1 x (a constant fraction of gravity's work kept); power
    A x^b; saturating v_inf - dv exp(-x / L).  Weighted least squares with each bin's standard
    error over the launches; AIC = chi^2 + 2 k.  The parameters' 68 % intervals from a
    bootstrap over the launches (`boot` resamples).

    Returns {law: {"params", "chi2", "dof", "aic", "delta_aic", "interval" (list of (lo, hi))
    }} and "best" (the law of least AIC)."""
    from scipy.optimize import curve_fit

    x = np.asarray(x, dtype=float)
    prof = np.asarray(profiles, dtype=float)
    n_l = prof.shape[0]
    if n_l < 2 or prof.shape[1] != len(x) or np.any(x <= 0):
        raise ParameterError(f"The 'profiles' parameter of fit_speed_laws must be an (N >= 2, "
                             f"{len(x)}) array over positive x. Got {prof.shape} instead.")
    rng = np.random.default_rng(seed)

    @np.errstate(over="ignore", invalid="ignore")
    def fit(mean, err):
        res = {}
        vmax = float(mean.max())
        p0s = {"constant": [float(mean.mean())],
               "linear": [float(mean[0]), float((mean[-1] - mean[0]) / (x[-1] - x[0]))],
               "sqrt": [float(mean[0] ** 2), float((mean[-1] ** 2 - mean[0] ** 2)
                                                  / (x[-1] - x[0]))],
               "power": [float(mean[0]), 0.3],
               "saturating": [vmax, vmax - float(mean[0]), float(x[len(x) // 3])]}
        for name, (f, k) in _laws().items():
            try:
                p, _ = curve_fit(f, x, mean, p0=p0s[name], sigma=err, absolute_sigma=True,
                                 maxfev=20000)
                chi2 = float(np.sum(((f(x, *p) - mean) / err) ** 2))
            except (RuntimeError, ValueError):
                p, chi2 = np.full(k, np.nan), math.inf
            res[name] = (p, chi2, k)
        return res

    mean = prof.mean(axis=0)
    err = np.maximum(prof.std(axis=0, ddof=1) / math.sqrt(n_l), 1e-12 * np.abs(mean).max())
    main = fit(mean, err)
    samples = {name: [] for name in main}
    for _ in range(boot):
        pick = prof[rng.integers(0, n_l, n_l)]
        m_b = pick.mean(axis=0)
        e_b = np.maximum(pick.std(axis=0, ddof=1) / math.sqrt(n_l), err.min())
        for name, (p, _, _) in fit(m_b, e_b).items():
            samples[name].append(p)
    best_aic = min(chi2 + 2 * k for _, chi2, k in main.values())
    out = {}
    for name, (p, chi2, k) in main.items():
        smp = np.array(samples[name])
        interval = [(float(np.nanpercentile(smp[:, i], 16)), float(np.nanpercentile(smp[:, i], 84)))
                    for i in range(k)]
        aic = chi2 + 2 * k
        out[name] = {"params": [float(v) for v in p], "chi2": chi2, "dof": len(x) - k,
                     "aic": aic, "delta_aic": aic - best_aic, "interval": interval}
    out["best"] = min((n for n in main), key=lambda n: out[n]["aic"])
    return out


# ------------------------------------------------------------------ the study
#: Pitches of the runaway stop in the study's runs: never fired (the bouncing study's).
IMPACT_RUNAWAY_FLIGHT = 1e9
#: Bins of the v(x) profile over the run's length.
IMPACT_PROFILE_BINS = 20


@dataclass(frozen=True)
class EventBouncing:
    """The event-driven bouncing study (`event_bouncing`): one dict per point (phi, e_n) in
    `points`, with ``phi``, ``e_n``, ``sin_theta``, ``steady`` (`steady_state`), ``laws``
    (`fit_speed_laws`), ``profile`` (x, mean v, its error over the launches), the kernel
    runs' ``impacts_per_km``, ``soft_contacts``, ``terminations``, ``energy_error``, and
    ``lyapunov``: the largest exponent per impact (co-moving variables) per launch with its
    block error, its running means, the FD-step and initial-direction scans, the second
    exponent, and the fit of the per-impact log stretch against ln |v|."""

    base: Scenario
    points: list = field(repr=False)
    launches: int
    line_balls: int
    lyapunov_impacts: int

    def to_dict(self) -> dict[str, Any]:
        return jsonable({"base": {"sin_theta": self.base.sin_theta, "vx0": self.base.vx0,
                                   "vy0": self.base.vy0, "mu": self.base.mu},
                          "launches": self.launches, "line_balls": self.line_balls,
                          "lyapunov_impacts": self.lyapunov_impacts, "points": self.points})

    def plot(self, axes=None):
        """v(x) per point (top) and the running mean of the exponent (bottom)."""
        import matplotlib.pyplot as plt

        if axes is None:
            _, axes = plt.subplots(2, 1, figsize=(6.5, 7))
        for i, p in enumerate(self.points):
            x, v, e = (np.asarray(a) for a in p["profile"])
            lab = f"Φ = {p['phi']:g}, e_n = {p['e_n']:g}"
            axes[0].errorbar(x / 1000, v, e, color=f"C{i}", lw=1, capsize=2, label=lab)
            for r in p["lyapunov"]["running"]:
                axes[1].plot(np.arange(1, len(r) + 1), r, color=f"C{i}", lw=0.8)
        axes[0].set_xlabel("distance down the line (km)")
        axes[0].set_ylabel("mean v_x (m/s)")
        axes[0].legend(fontsize=7)
        axes[1].set_xlabel("impacts")
        axes[1].set_ylabel("running mean of λ₁ per impact")
        return axes


def _kernel_runs(sc: Scenario, launches: int, bins: int):
    """The event integrator's runs of one point: the launches vy0 + 0.02 i."""
    from ..engine import simulate

    runs, out = [], {"impacts": 0, "soft": 0, "terminations": [], "energy_error": 0.0,
                     "distance": 0.0}
    for i in range(launches):
        s = dataclasses.replace(sc, vy0=sc.vy0 + 0.02 * i)
        res = simulate(s)
        rec = res.record
        w, imp = rec.windows, rec.impacts
        x = w["x"] - w["x"][0]
        runs.append((x, w["vx"], w["duration"]))
        out["impacts"] += len(imp)
        out["soft"] += int(np.sum(imp["contact_duration"] > 0))
        out["terminations"].append(rec.termination)
        out["distance"] += float(x[-1])
        err = res.to_dict().get("energy_error")
        if err is not None and math.isfinite(err):
            out["energy_error"] = max(out["energy_error"], abs(float(err)))
    big_x = min(float(r[0][-1]) for r in runs)
    edges = np.linspace(0.0, big_x, bins + 1)
    prof = []
    for x, v, d in runs:
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
        keep = x <= big_x
        sw = np.bincount(idx[keep], weights=d[keep], minlength=bins)
        sv = np.bincount(idx[keep], weights=(v * d)[keep], minlength=bins)
        prof.append(sv / np.where(sw > 0, sw, np.nan))
    return runs, 0.5 * (edges[1:] + edges[:-1]), np.array(prof), out


def _lyapunov_point(m: ImpactMap, sc: Scenario, launches: int, impacts: int,
                    fd_steps: Sequence[float], seeds: Sequence[int]) -> dict[str, Any]:
    """The exponent per impact at one point: `launches` map runs from the study's launches
    (the first with the FD-step scan and the initial directions `seeds`)."""
    per, running, second, ends, speeds, fit_pts = [], [], [], [], [], []
    scan_h, scan_seed, retries = {}, {}, 0
    for i in range(launches):
        s0 = launch_state(m, sc.vx0, sc.vy0 + 0.02 * i, sc.omega0)
        r = impact_lyapunov(m, s0, impacts, seeds=seeds if i == 0 else (seeds[0],))
        ends.append(r["end"])
        retries += r["retries"]
        logs = r["logs"]
        n = len(logs)
        skip = n // 10
        if n - skip < 20:
            continue
        lam, lam_err = _block_mean(logs[skip:, 0])
        per.append((lam, lam_err, n))
        second.append(float(logs[skip:, 1].mean()))
        running.append(np.cumsum(logs[:, 0]) / np.arange(1, n + 1))
        speeds.append(float(np.mean(r["speed"])))
        v_before = np.concatenate([[math.hypot(s0[2], s0[3])], r["speed"][:-1]])
        fit_pts.append((np.log(v_before[skip:]), logs[skip:, 0]))
        if i == 0:
            for sd, lg in zip(seeds, r["logs_by_seed"]):
                scan_seed[str(sd)] = float(lg[skip:, 0].mean())
            scan_h[str(IMPACT_FD_STEP)] = float(logs[skip:, 0].mean())
            for hh in fd_steps:
                if hh == IMPACT_FD_STEP:
                    continue
                rh = impact_lyapunov(m, s0, n, h=hh, seeds=(seeds[0],))
                lg = rh["logs"]
                scan_h[str(hh)] = (float(lg[skip:, 0].mean()) if len(lg) > skip + 20
                                   else math.nan)
    out = {"per_launch": per, "second": second, "running": running, "ends": ends,
           "fd_scan": scan_h, "seed_scan": scan_seed, "retries": retries,
           "map_speed": speeds}
    if per:
        lams = np.array([p[0] for p in per])
        out["lambda"] = float(lams.mean())
        out["lambda_error"] = (float(lams.std(ddof=1) / math.sqrt(len(lams))) if len(lams) > 1
                               else float(per[0][1]))
        lv = np.concatenate([f[0] for f in fit_pts])
        lg = np.concatenate([f[1] for f in fit_pts])
        slope, icpt = np.polyfit(lv, lg, 1)
        out["log_speed_fit"] = {"slope": float(slope), "intercept": float(icpt)}
    return out


def event_bouncing(base: Scenario, points: Sequence[tuple[float, float]], *,
                   launches: int = 6, line_balls: int = 10**7, max_time: float = 2e5,
                   lyapunov_launches: int = 3, lyapunov_impacts: int = 200,
                   fd_steps: Sequence[float] = (1e-7, 1e-8, 1e-9, 1e-10), seeds: Sequence[int] = (0, 1, 2),
                   bins: int = IMPACT_PROFILE_BINS, progress=None) -> EventBouncing:
    """The paper's sec. V questions for the bouncing regime with instantaneous collisions
    (docs/dynamics.md, "The bouncing regime, event-driven").

    At each (phi, e_n) of `points` (the other parameters `base`'s, its integrator replaced
    by "event", the runaway stop lifted): `launches` event-integrator runs of `line_balls`
    line balls, launched at vx0 with vy0 + 0.02 i (i < launches), judged by `steady_state`
    and fitted by `fit_speed_laws` over `bins` bins; and the largest Lyapunov exponent per
    impact of the impact map (`impact_lyapunov`) from the first `lyapunov_launches` launches,
    `lyapunov_impacts` impacts each, with the scan over `fd_steps` and the initial tangent
    directions `seeds` on the first.

    Parameters
    ----------
    base : Scenario
        Regular line; its sin_theta (in the bouncing regime), vx0, vy0, omega0, mu, ...
    points : sequence of (phi, e_n)
        1 to 20 points, phi in (1, 10], e_n in (0, 1].
    launches : int, default 6, in [2, 100].
    line_balls : int, default 10**7 (100 km at r = 5 mm), in [1000, 10**7].
    max_time : float, default 2e5, simulated s per run, in (0, 5e5].
    lyapunov_launches : int, default 3, in [1, launches].
    lyapunov_impacts : int, default 200, in [30, 10**5].
    fd_steps, seeds : the scans (relative steps in (0, 1e-3]; integers).
    bins : int, default 20, in [5, 200].
    progress : callable(str) or None: told of each point as it is done.
    """
    own = "event_bouncing"
    if base.geometry != "line" or base.epsilon_max is not None:
        raise ParameterError(f"The 'base' parameter of {own} must be on a regular line "
                             f"(geometry='line', no epsilon_max). Got {base.geometry!r} "
                             f"instead.")
    pts = [(check_real(own, "phi", p, 1, 10, lo_open=True),
            check_real(own, "e_n", e, 0, 1, lo_open=True)) for p, e in points]
    if not 1 <= len(pts) <= 20:
        raise ParameterError(f"The 'points' parameter of {own} must hold 1 to 20 (phi, e_n) "
                             f"pairs. Got {len(pts)} instead.")
    launches = check_int(own, "launches", launches, 2, 100)
    line_balls = check_int(own, "line_balls", line_balls, 1000, 10**7)
    max_time = check_real(own, "max_time", max_time, 0, 5e5, lo_open=True)
    lyapunov_launches = check_int(own, "lyapunov_launches", lyapunov_launches, 1, launches)
    lyapunov_impacts = check_int(own, "lyapunov_impacts", lyapunov_impacts, 30, 10**5)
    fd_steps = [check_real(own, "fd_steps", h, 0, 1e-3, lo_open=True) for h in fd_steps]
    seeds = [check_int(own, "seeds", sd, 0, 2**31) for sd in seeds] or [0]
    bins = check_int(own, "bins", bins, 5, 200)
    out = []
    for phi, e_n in pts:
        sc = dataclasses.replace(base, phi=phi, e_n=e_n, integrator="event",
                                 line_balls=line_balls, max_time=max_time,
                                 runaway_flight=IMPACT_RUNAWAY_FLIGHT)
        runs, xc, prof, books = _kernel_runs(sc, launches, bins)
        steady = steady_state(runs)
        ok = np.all(np.isfinite(prof), axis=0)
        laws = fit_speed_laws(xc[ok], prof[:, ok])
        m = ImpactMap.from_scenario(sc)
        lyap = _lyapunov_point(m, sc, lyapunov_launches, lyapunov_impacts, fd_steps, seeds)
        out.append({"phi": phi, "e_n": e_n, "sin_theta": sc.sin_theta, "steady": steady,
                    "laws": laws,
                    "profile": (xc, np.nanmean(prof, axis=0),
                                np.nanstd(prof, axis=0, ddof=1) / math.sqrt(launches)),
                    "impacts_per_km": books["impacts"] / (books["distance"] / 1000.0),
                    "soft_contacts": books["soft"], "terminations": books["terminations"],
                    "energy_error": books["energy_error"], "lyapunov": lyap})
        if progress is not None:
            progress(f"phi={phi:g} e_n={e_n:g}: {steady['verdict']}, lambda="
                     f"{lyap.get('lambda', math.nan):.3g}")
    return EventBouncing(base=base, points=out, launches=launches, line_balls=line_balls,
                         lyapunov_impacts=lyapunov_impacts)


def map_run(m: ImpactMap, s0, distance: float, *, max_impacts: int = 10**6) -> dict[str, Any]:
    """Follow the impact map alone (no tangent dynamics) from s0 until the ball has travelled
    `distance` m down the line, an approach slower than event_speed (``end`` = "slow": the
    event integrator's soft contact would take over there) or `max_impacts`.

    Returns ``x`` (the middle of each flight, m), ``v`` (its mean v_x, m/s: the distance
    over the time), ``w`` (its duration, s; the weights of `steady_state`), ``end``,
    ``distance`` reached (m), ``impacts``."""
    distance = check_real("map_run", "distance", distance, 0, 1e9, lo_open=True)
    s = np.asarray(s0, dtype=float)
    x_hit, xs, vs, ws, end = s[0], [], [], [], "distance"
    k = 0
    for _ in range(max_impacts):
        s1, j, t, info = m.step(s)
        if info["slow"]:
            end = "slow"
            break
        k += j
        x_next = k * m.pitch + s1[0]
        xs.append(0.5 * (x_hit + x_next))
        vs.append((x_next - x_hit) / t)
        ws.append(t)
        x_hit, s = x_next, s1
        if x_hit >= distance:
            break
    else:
        end = "impacts"
    return {"x": np.array(xs), "v": np.array(vs), "w": np.array(ws), "end": end,
            "distance": float(x_hit), "impacts": len(xs)}
