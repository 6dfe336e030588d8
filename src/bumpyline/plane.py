"""The plane of fixed spheres, as a periodic tile, and a driver for 3D runs on it.

A `Tile` is the plane: a monolayer of fixed spheres of radius r with centres at z = 0, in a
square or triangular lattice rotated by alpha to the slope, or at random positions (random
sequential addition at a given coverage with a minimum gap), repeated periodically.
`PlaneParams` (frozen, validated) describes one 3D run and `simulate_plane(params)` runs it in
the compiled 3D kernel (`bumpyline._kernel3d`) and returns a `PlaneRun` with its record (the
windowed time series, the impacts, the energy books).  docs/plane.md describes the model.

This driver is the 3D engine's own entry point until the 3D model joins `Scenario` and
`simulate`; its parameter names follow `Scenario`'s.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import _kernel3d as K
from .scenario import (G_EARTH, ParameterError, Scenario, _message, check_choice, check_int,
                       check_real)

__all__ = [
    "Tile", "lattice_tile", "disordered_tile", "PlaneParams", "PlaneRun", "simulate_plane",
    "LATTICES", "RSA_JAMMING", "COVERAGE_MAX_FRACTION", "PLANE_IMPACT_DTYPE",
    "PLANE_WINDOW_DTYPE",
]

LATTICES = ("square", "triangular")

#: Jamming coverage of random sequential addition of disks (Hinrichsen, Feder & Jossang,
#: J. Stat. Phys. 44, 793 (1986)), as a fraction of the plane covered by disks of diameter
#: equal to the exclusion distance.
RSA_JAMMING = 0.5470735
#: The disordered plane is refused above this fraction of the jamming coverage: RSA
#: approaches jamming as t^(-1/2) in the number of candidates, and this is reached within
#: the candidate budget below (docs/plane.md, "The disordered plane").
COVERAGE_MAX_FRACTION = 0.97
#: Candidates drawn per point wanted before the disordered plane gives up.
RSA_BUDGET = 4000
#: Candidates per batch (fixed, though the result does not depend on it).
RSA_BATCH = 1 << 16

#: Default disordered tile, in sphere diameters 2r: long down the slope (a run shorter than
#: this never meets the same disorder twice), narrow across it (docs/plane.md, "The tile").
TILE_LENGTH_DIAMETERS = 1024
TILE_WIDTH_DIAMETERS = 64
#: A lattice tile spans at least this many times R + r across each of its sides.
LATTICE_TILE_REACHES = 6.0

PLANE_IMPACT_DTYPE = np.dtype([
    ("t", "f8"), ("sphere", "i8"), ("cx", "f8"), ("cy", "f8"), ("gamma", "f8"), ("psi", "f8"),
    ("v_n", "f8"), ("v_t", "f8"), ("omega_x", "f8"), ("omega_y", "f8"), ("omega_z", "f8"),
    ("flight_time", "f8"), ("hop", "f8"), ("contact_duration", "f8"),
])
"""One row per impact (a contact with a plane sphere not touched the step before).

t (s); sphere (index in the tile) and its centre cx, cy in the unwrapped plane (m); gamma, the
impact angle between the line of centres n and the plane's normal (rad, in [0, pi/2)); psi,
the azimuth atan2(n_y, n_x) of n (rad; pi on the sphere's uphill side); v_n = v.n (m/s, < 0
approaching) and v_t = |v - v_n n| just before impact; omega (rad/s); flight_time (s since the
ball last touched nothing; 0 if another contact was on); hop (m: highest centre height of that
flight less R + r, the height on top of a plane sphere); contact_duration (s; NaN if open)."""

PLANE_WINDOW_DTYPE = np.dtype([
    ("t", "f8"), ("duration", "f8"), ("x", "f8"), ("y", "f8"), ("z", "f8"),
    ("phi_x", "f8"), ("phi_y", "f8"), ("phi_z", "f8"), ("vx", "f8"), ("vy", "f8"), ("vz", "f8"),
    ("omega_x", "f8"), ("omega_y", "f8"), ("omega_z", "f8"), ("contact", "f8"),
])
"""One row per window: end time t and duration (s), position at the end (x, y unwrapped; m),
the rotation vector integral of omega dt at the end (rad), time averages of v (m/s) and omega
(rad/s), and the fraction of the window with a contact."""

_TERMINATION = {
    K.DONE_DISTANCE: "distance",
    K.DONE_TIME: "max_time",
    K.AT_REST: "rest",
    K.RUNAWAY: "runaway",
}
_ERRORS = {
    K.THROUGH_PLANE: "the ball passed through the plane (its centre sank below z_guard)",
    K.NON_FINITE: "the state became NaN or infinite",
    K.NEIGHBOURS_FULL: "more plane spheres within reach than the neighbour list holds",
}


# ============================================================================ the plane
@dataclass(frozen=True, eq=False)
class Tile:
    """A periodic tile of the plane: the parallelogram O + s T1 + u T2, s, u in [0, 1).

    Attributes
    ----------
    kind : str
        "square", "triangular" or "disordered".
    centres : ndarray, shape (N, 2)
        Sphere centres (x, y) in the tile at the origin, m, sorted by cell; the plane is
        centres + M1 T1 + M2 T2 for all integers M1, M2.  One sphere is at (0, 0).
    t1, t2, origin : ndarray, shape (2,)
        Tile vectors and corner, m.
    cells : (int, int)
        Cells along T1 and T2; `cell_start` (CSR, length c1 c2 + 1) indexes `centres`.
    margin : float
        Every centre lies within 1/2 + margin cell widths of its cell's centre (0 for a
        lattice, whose centres are the cells' centres; 1/2 for a disordered plane).
    spacing : float
        Nearest-neighbour distance of a lattice, or the minimum distance of a disordered
        plane, m.
    hole_radius : float
        Radius of the largest empty circle of the plane (the deepest hole), m: a ball whose
        R + r is larger cannot pass through.
    alpha_deg : float
        Rotation of a lattice (degrees; 0 puts a lattice vector along x).
    coverage : float
        Fraction of the plane covered by the spheres' equatorial disks, N pi r^2 / area.
    seed : int or None
        Seed of a disordered plane.
    candidates : int
        Candidates random sequential addition drew (0 for a lattice).
    """

    kind: str
    centres: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    origin: np.ndarray
    cells: tuple
    cell_start: np.ndarray
    margin: float
    spacing: float
    hole_radius: float
    alpha_deg: float
    coverage: float
    seed: int | None = None
    candidates: int = 0

    @property
    def n_spheres(self) -> int:
        return int(self.centres.shape[0])

    @property
    def area(self) -> float:
        """Area of the tile, m^2."""
        return abs(float(self.t1[0] * self.t2[1] - self.t1[1] * self.t2[0]))

    @property
    def heights(self) -> tuple[float, float]:
        """Widths of the tile across T2's sides and across T1's sides, m."""
        a = self.area
        return a / float(np.hypot(*self.t2)), a / float(np.hypot(*self.t1))

    @property
    def inverse(self) -> np.ndarray:
        """B^-1 for B = [T1 T2] (columns), 1/m."""
        return np.linalg.inv(np.column_stack((self.t1, self.t2)))

    def spheres_near(self, x: float, y: float, radius: float) -> np.ndarray:
        """Centres (m, shape (k, 2)) of the plane spheres within `radius` of (x, y), any image."""
        binv = self.inverse
        f = binv @ (np.array([x, y]) - self.origin)
        ext = radius * np.linalg.norm(binv, axis=1) + 1.0
        out = []
        for m1 in range(int(math.floor(f[0] - ext[0])), int(math.floor(f[0] + ext[0])) + 1):
            for m2 in range(int(math.floor(f[1] - ext[1])), int(math.floor(f[1] + ext[1])) + 1):
                c = self.centres + m1 * self.t1 + m2 * self.t2
                d2 = (c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2
                out.append(c[d2 < radius * radius])
        return np.concatenate(out) if out else np.empty((0, 2))


def _lattice_basis(lattice: str, spacing: float, alpha_deg: float) -> tuple[np.ndarray, np.ndarray]:
    ca, sa = math.cos(math.radians(alpha_deg)), math.sin(math.radians(alpha_deg))
    rot = np.array([[ca, -sa], [sa, ca]])
    a1 = rot @ np.array([spacing, 0.0])
    if lattice == "square":
        a2 = rot @ np.array([0.0, spacing])
    else:
        a2 = rot @ np.array([0.5 * spacing, 0.5 * math.sqrt(3.0) * spacing])
    return a1, a2


def lattice_tile(lattice: str, r: float, spacing: float, alpha_deg: float,
                 min_width: float) -> Tile:
    """A square or triangular lattice of spheres of radius `r` (m), centres `spacing` apart.

    The tile is n1 x n2 primitive cells of the lattice (spanned by a1 = spacing (cos alpha,
    sin alpha) and a2, a1 turned by 90 or 60 degrees), so it repeats the lattice exactly for
    every alpha; n1, n2 make both of its widths at least `min_width` (m).  A sphere sits at
    the origin and each cell's centre holds one sphere.
    """
    a1, a2 = _lattice_basis(lattice, spacing, alpha_deg)
    cell_area = abs(a1[0] * a2[1] - a1[1] * a2[0])
    n1 = max(2, int(math.ceil(min_width / (cell_area / spacing))))
    n2 = max(2, int(math.ceil(min_width / (cell_area / spacing))))
    i, j = np.meshgrid(np.arange(n1), np.arange(n2), indexing="ij")
    i, j = i.ravel(), j.ravel()  # cell index i * n2 + j, as the kernel numbers cells
    centres = np.outer(i, a1) + np.outer(j, a2)
    origin = -0.5 * (a1 + a2)
    cell_start = np.arange(n1 * n2 + 1, dtype=np.int64)
    # the deepest hole is the centre of a square or of a triangle of the lattice
    hole = spacing / math.sqrt(2.0) if lattice == "square" else spacing / math.sqrt(3.0)
    return Tile(kind=lattice, centres=centres, t1=n1 * a1, t2=n2 * a2, origin=origin,
                cells=(n1, n2), cell_start=cell_start, margin=1e-9, spacing=spacing,
                hole_radius=hole, alpha_deg=float(alpha_deg),
                coverage=math.pi * r * r / cell_area)


def _largest_hole(points: np.ndarray, lx: float, ly: float, pad: float) -> float:
    """Radius of the largest empty circle of a periodic point set in [0, lx) x [0, ly), m.

    The centre of the largest empty circle is a Voronoi vertex, the circumcentre of a Delaunay
    triangle (scipy.spatial.Delaunay on the points and their images within `pad` of the
    tile); the result must be below pad / 2 to be trusted, which the caller checks.
    """
    from scipy.spatial import Delaunay

    imgs = [points]
    for ox in (-lx, 0.0, lx):
        for oy in (-ly, 0.0, ly):
            if ox == 0.0 and oy == 0.0:
                continue
            q = points + (ox, oy)
            keep = (q[:, 0] > -pad) & (q[:, 0] < lx + pad) & (q[:, 1] > -pad) & (q[:, 1] < ly + pad)
            imgs.append(q[keep])
    allp = np.concatenate(imgs)
    tri = Delaunay(allp)
    p = allp[tri.simplices]  # (m, 3, 2)
    a = p[:, 1] - p[:, 0]
    b = p[:, 2] - p[:, 0]
    d = 2.0 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    ok = np.abs(d) > 0
    a2 = (a ** 2).sum(1)
    b2 = (b ** 2).sum(1)
    ux = (b[:, 1] * a2 - a[:, 1] * b2)[ok] / d[ok]
    uy = (a[:, 0] * b2 - b[:, 0] * a2)[ok] / d[ok]
    cx = p[ok, 0, 0] + ux
    cy = p[ok, 0, 1] + uy
    inside = (cx >= 0) & (cx < lx) & (cy >= 0) & (cy < ly)
    return float(np.sqrt(ux[inside] ** 2 + uy[inside] ** 2).max())


def disordered_tile(coverage: float, r: float, min_distance: float, length: float,
                    width: float, seed: int) -> Tile:
    """Random positions at `coverage` with centres at least `min_distance` apart (m).

    Random sequential addition in the periodic length x width rectangle (m): candidates
    uniform in the rectangle, drawn with ``numpy.random.default_rng(seed)`` (PCG64) in batches
    of RSA_BATCH, are kept in order when at least `min_distance` from every point kept so far
    (minimum image), until N = round(coverage length width / (pi r^2)) points are kept.  The
    tile is shifted so that the first point is at the origin.  Raises ParameterError if N
    points are not kept within RSA_BUDGET N candidates (the coverage is too close to jamming).
    """
    n_target = int(round(coverage * length * width / (math.pi * r * r)))
    if n_target < 1:
        raise ParameterError(_message("PlaneParams", "coverage",
                                      "large enough for one sphere in the tile", coverage))
    rng = np.random.default_rng(seed)
    cs = min_distance / math.sqrt(2.0)
    grid = np.full((int(length / cs) + 1, int(width / cs) + 1), -1, dtype=np.int64)
    pts = np.empty((n_target, 2))
    n = 0
    drawn = 0
    budget = RSA_BUDGET * n_target
    while n < n_target and drawn < budget:
        cand = rng.random((RSA_BATCH, 2)) * (length, width)
        n, used = K.rsa_accept(cand, pts, n, n_target, grid, length, width, min_distance)
        drawn += used
    if n < n_target:
        reach = n * math.pi * r * r / (length * width)
        raise ParameterError(
            f"The 'coverage' parameter of PlaneParams must be reachable by random sequential "
            f"addition. Got {coverage!r} instead: {reach:.4g} after {drawn} candidates.")
    raw = pts  # in [0, length) x [0, width)
    origin = -raw[0]  # the tile [origin, origin + L) holds the points shifted by the first
    c1 = max(1, int(length / min_distance))
    c2 = max(1, int(width / min_distance))
    binv = np.linalg.inv(np.array([[length, 0.0], [0.0, width]]))
    f = raw @ binv.T  # = (centre - origin) B^-1
    f = np.clip(f, 0.0, np.nextafter(1.0, 0.0))
    cell = np.floor(f[:, 0] * c1).astype(np.int64) * c2 + np.floor(f[:, 1] * c2).astype(np.int64)
    order = np.argsort(cell, kind="stable")
    counts = np.bincount(cell, minlength=c1 * c2)
    cell_start = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    hole = _largest_hole(raw, length, width, pad=8.0 * min_distance)
    if hole > 4.0 * min_distance:
        hole = _largest_hole(raw, length, width, pad=2.5 * hole)
    return Tile(kind="disordered", centres=np.ascontiguousarray(raw[order] - raw[0]),
                t1=np.array([length, 0.0]), t2=np.array([0.0, width]), origin=origin,
                cells=(c1, c2), cell_start=cell_start, margin=0.5 + 1e-9, spacing=min_distance,
                hole_radius=hole, alpha_deg=0.0,
                coverage=n_target * math.pi * r * r / (length * width), seed=seed,
                candidates=int(drawn))


# ============================================================================ one 3D run
@dataclass(frozen=True)
class PlaneParams:
    """One sphere on an inclined plane of fixed spheres: model and run controls (SI units).

    The material, the contact law and the run controls are `Scenario`'s (docs/model.md);
    only the geometry is new (docs/plane.md).

    Model
    -----
    phi, sin_theta, r, e_n, mu, k_n, gamma_s, rho, g : float
        As in `Scenario`: R = phi r, gravity g (sin theta, 0, -cos theta) in the plane's
        frame (x down the slope, z normal to the plane), M = 4/3 pi R^3 rho, J = 2/5 M R^2.
    lattice : {"square", "triangular"} or None, default "triangular"
        A lattice plane.  None with a `coverage` gives the disordered plane.
    alpha_deg : float, default 0.0
        Rotation of the lattice, degrees, in [0, 90): 0 puts a lattice vector along the slope
        x (the triangular lattice's rows then run down the slope).  Only for a lattice.
    epsilon : float, default 0.0
        Gap 2 epsilon r: nearest centres 2 r (1 + epsilon) apart on a lattice; the minimum
        distance between centres on the disordered plane.  In [0, inf); a gap through which
        the ball falls is refused (for the disordered plane, when its tile is built).
    coverage : float or None, default None
        Disordered plane: the fraction of the plane covered by the spheres' equatorial disks,
        N pi r^2 / area, in (0, 0.97 x 0.547 / (1 + epsilon)^2] (random sequential addition
        jams at 0.547 / (1 + epsilon)^2).
    seed : int, default 0
        Seed of the disordered plane, in [0, 2**63 - 1].
    tile_length, tile_width : float or None, default None
        Disordered tile along x and y, m; None: 1024 and 64 sphere diameters.

    Launch
    ------
    y0 : float, default 5e-4
        Lateral offset of the ball from the top of plane sphere 0, m, in (-r (1 + epsilon),
        r (1 + epsilon)); the ball starts just in contact, at z = sqrt((R + r)^2 - y0^2).  At 0
        the lateral forces vanish by symmetry on a lattice at alpha = 0: the 2D line.
    vx0, vy0, vz0 : float, default 0.3, 0.0, 0.0
        Initial velocity, m/s.
    omega0 : tuple of 3 floats, default (0, 0, 0)
        Initial angular velocity, rad/s.

    Integration and run controls
    ----------------------------
    integrator : {"gear", "hybrid"}, default "gear"
    dt : float or None
        Timestep, s.  None derives it as in 2D but for n_c simultaneous contacts, whose
        damping rates add up on the modes they share: min(t_c / 50, tau_s / (10 n_c),
        tau_n / (10 n_c)), with n_c the most contacts of a ball at rest in the deepest hole
        (4 on the square lattice, 3 on the triangular; 4 on the disordered plane, generically
        3, as a margin).  A dt is refused beyond `Scenario`'s limit min(t_c / 10,
        tau_s / 8, tau_n / 8); between the two, Gear can chatter in a pocket of n_c contacts
        (measured: docs/plane.md, "The timestep").
    spacings : int, default 200
        Stop when x has advanced this many spacings 2 r (1 + epsilon), in [1, 10**8].
    max_time, window, transient_spacings, rest_speed, rest_time, runaway_flight : as in Scenario
        (transient_spacings: windows before x passes this many spacings are the transient;
        runaway_flight: a flight longer than this many spacings, horizontally, is a runaway).
    runaway_hop : float, default 1.0
        A flight whose centre rises more than runaway_hop R above R + r (the height on top of
        a plane sphere) is a runaway, in (0, inf).
    """

    phi: float = 2.25
    sin_theta: float = 0.08
    r: float = 5e-3
    e_n: float = 0.7
    mu: float = 0.13
    k_n: float = 2e6
    gamma_s: float = 100.0
    rho: float = 7800.0
    g: float = G_EARTH
    lattice: str | None = "triangular"
    alpha_deg: float = 0.0
    epsilon: float = 0.0
    coverage: float | None = None
    seed: int = 0
    tile_length: float | None = None
    tile_width: float | None = None
    y0: float = 5e-4
    vx0: float = 0.3
    vy0: float = 0.0
    vz0: float = 0.0
    omega0: tuple = (0.0, 0.0, 0.0)
    integrator: str = "gear"
    dt: float | None = None
    spacings: int = 200
    max_time: float = 300.0
    window: int = 500
    transient_spacings: int = 20
    rest_speed: float = 1e-3
    rest_time: float = 0.05
    runaway_flight: float = 3.0
    runaway_hop: float = 1.0

    def __post_init__(self) -> None:
        own = "PlaneParams"
        s = object.__setattr__
        # the material and the run controls are checked by Scenario, with its messages
        try:
            mat = self.material
        except ParameterError as exc:
            raise ParameterError(str(exc).replace("of Scenario", f"of {own}")) from None
        s(self, "_mat", mat)
        if self.lattice is not None:
            check_choice(own, "lattice", self.lattice, LATTICES)
            if self.coverage is not None:
                raise ParameterError(
                    f"The 'coverage' parameter of {own} must be None with a lattice (a "
                    f"disordered plane has lattice=None). Got {self.coverage!r} with "
                    f"lattice={self.lattice!r} instead.")
        elif self.coverage is None:
            raise ParameterError(
                f"The 'coverage' parameter of {own} must be given for a disordered plane "
                f"(lattice=None). Got None instead.")
        s(self, "alpha_deg", check_real(own, "alpha_deg", self.alpha_deg, 0, 90, hi_open=True))
        if self.lattice is None and self.alpha_deg != 0.0:
            raise ParameterError(_message(own, "alpha_deg", "0 for a disordered plane (it is "
                                          "isotropic)", self.alpha_deg))
        s(self, "epsilon", check_real(own, "epsilon", self.epsilon, 0, None))
        reach = (1.0 + self.phi) * self.r
        if self.lattice is not None:
            a = self.spacing
            hole = a / math.sqrt(2.0) if self.lattice == "square" else a / math.sqrt(3.0)
            if hole >= reach:
                eps_max = (reach * (math.sqrt(2.0) if self.lattice == "square"
                                    else math.sqrt(3.0)) / (2.0 * self.r)) - 1.0
                raise ParameterError(_message(
                    own, "epsilon", f"a float in the range [0, {eps_max:.6g}) for phi = "
                    f"{self.phi:g} on the {self.lattice} lattice (a wider gap lets the ball "
                    f"through)", self.epsilon))
        else:
            cmax = COVERAGE_MAX_FRACTION * RSA_JAMMING / (1.0 + self.epsilon) ** 2
            s(self, "coverage", check_real(own, "coverage", self.coverage, 0, cmax,
                                           lo_open=True))
            for name in ("tile_length", "tile_width"):
                v = getattr(self, name)
                if v is not None:
                    s(self, name, check_real(own, name, v, 8.0 * reach, None))
        s(self, "seed", check_int(own, "seed", self.seed, 0, 2**63 - 1))
        lim = self.r * (1.0 + self.epsilon)
        s(self, "y0", check_real(own, "y0", self.y0, -lim, lim, lo_open=True, hi_open=True))
        for name in ("vx0", "vy0", "vz0"):
            s(self, name, check_real(own, name, getattr(self, name)))
        om = self.omega0
        if not (isinstance(om, (tuple, list)) and len(om) == 3):
            raise ParameterError(_message(own, "omega0", "a tuple of 3 floats", om))
        s(self, "omega0", tuple(check_real(own, "omega0", w) for w in om))
        check_choice(own, "integrator", self.integrator, ("gear", "hybrid"))
        s(self, "spacings", check_int(own, "spacings", self.spacings, 1, 10**8))
        s(self, "transient_spacings",
          check_int(own, "transient_spacings", self.transient_spacings, 0, 10**8))
        s(self, "runaway_hop",
          check_real(own, "runaway_hop", self.runaway_hop, 0, None, lo_open=True))

    @property
    def material(self) -> Scenario:
        """The same material and run controls as a 2D Scenario (its derived quantities)."""
        return Scenario(phi=self.phi, sin_theta=self.sin_theta, r=self.r, e_n=self.e_n,
                        mu=self.mu, k_n=self.k_n, gamma_s=self.gamma_s, rho=self.rho, g=self.g,
                        dt=self.dt, max_time=self.max_time, window=self.window,
                        rest_speed=self.rest_speed, rest_time=self.rest_time,
                        runaway_flight=self.runaway_flight)

    @property
    def R(self) -> float:
        return self.phi * self.r

    @property
    def spacing(self) -> float:
        """2 r (1 + epsilon), m: nearest centres of a lattice, the minimum distance otherwise."""
        return 2.0 * self.r * (1.0 + self.epsilon)

    @property
    def contacts_at_rest(self) -> int:
        """n_c: the most contacts of a ball at rest in the deepest hole of the plane."""
        return 3 if self.lattice == "triangular" else 4

    @property
    def dt_default(self) -> float:
        """min(t_c / 50, tau_s / (10 n_c), tau_n / (10 n_c)), s."""
        m, nc = self._mat, self.contacts_at_rest
        return min(m.collision_time / 50.0, m.slip_time / (10.0 * nc),
                   m.normal_damping_time / (10.0 * nc))

    @property
    def dt_max(self) -> float:
        """The largest dt accepted, `Scenario`'s: min(t_c / 10, tau_s / 8, tau_n / 8), s."""
        return self._mat.dt_max

    @property
    def timestep(self) -> float:
        """The timestep the run uses, s: `dt` if given, else `dt_default`."""
        return self.dt if self.dt is not None else self.dt_default

    @property
    def disordered(self) -> bool:
        return self.lattice is None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def build_tile(p: PlaneParams) -> Tile:
    """The plane's tile for these parameters (deterministic; cached)."""
    if p.disordered:
        length = p.tile_length if p.tile_length is not None else TILE_LENGTH_DIAMETERS * 2 * p.r
        width = p.tile_width if p.tile_width is not None else TILE_WIDTH_DIAMETERS * 2 * p.r
        return _disordered_cached(p.coverage, p.r, p.spacing, length, width, p.seed)
    return lattice_tile(p.lattice, p.r, p.spacing, p.alpha_deg,
                        LATTICE_TILE_REACHES * (p.R + p.r))


_TILE_CACHE: dict = {}


def _disordered_cached(*key) -> Tile:
    if key not in _TILE_CACHE:
        if len(_TILE_CACHE) > 8:
            _TILE_CACHE.clear()
        _TILE_CACHE[key] = disordered_tile(*key)
    return _TILE_CACHE[key]


@dataclass(frozen=True, eq=False)
class PlaneRun:
    """The record of one 3D run (SI units); the statistics are methods computed from it.

    Attributes
    ----------
    params : PlaneParams
    tile : Tile
    termination : str
        "distance", "max_time", "rest" or "runaway".
    windows : structured array of PLANE_WINDOW_DTYPE
    impacts : structured array of PLANE_IMPACT_DTYPE
    energy : dict
        J: initial, kinetic_translational, kinetic_rotational, potential (relative to the
        launch), elastic, dissipated_normal, dissipated_tangential, balance_error.
    final : dict
        x, y, z (m), v (m/s, 3), omega (rad/s, 3).
    steps, flights : int
        MD timesteps (for the hybrid: inside contacts only) and closed-form flights.
    simulated_time, wall_time, contact_time, max_flight, max_hop : float
        s, s, s, m (horizontal), m (highest flight's centre above R + r).
    neighbour_builds, window_merges : int
    """

    params: PlaneParams
    tile: Tile
    termination: str
    windows: np.ndarray
    impacts: np.ndarray
    energy: dict
    final: dict
    steps: int
    flights: int
    simulated_time: float
    wall_time: float
    contact_time: float
    max_flight: float
    max_hop: float
    neighbour_builds: int
    window_merges: int

    # ------------------------------------------------------------- statistics of the record
    def steady_windows(self) -> np.ndarray:
        """Windows after the transient: from the first window past transient_spacings."""
        w = self.windows
        x_tr = self.params.transient_spacings * self.params.spacing
        reached = np.nonzero(w["x"] >= x_tr)[0]
        return w[int(reached[0]) + 1:] if len(reached) else w[:0]

    def mean_velocity(self, batches: int = 10) -> dict:
        """Duration-weighted means of the windowed v_x, v_y after the transient, m/s, with
        standard errors by batch means (`batches` consecutive batches of equal duration)."""
        w = self.steady_windows()
        out = {}
        for c in ("vx", "vy", "vz"):
            out[c], out[c + "_se"] = batch_mean_se(w[c], w["duration"], batches)
        out["contact"] = float((w["contact"] * w["duration"]).sum() / w["duration"].sum()) \
            if len(w) else float("nan")
        return out

    def diffusion(self, lag_fraction: float = 0.1) -> dict:
        """D_x, D_y (m^2/s) from the mean-square displacement about the mean drift.

        With X(t) the window-end positions after the transient and v̄ the drift,
        D = <(dX - v̄ tau)^2> / (2 tau) at the lag tau = lag_fraction T (T the steady
        duration), averaged over all start windows; the standard error takes the T / tau
        non-overlapping increments as independent: D sqrt(2 tau / T).  Also returned at
        tau / 2, to show whether D has converged in tau.
        """
        w = self.steady_windows()
        out = {"lag": float("nan")}
        if len(w) < 40:
            for c in ("x", "y"):
                out[f"D_{c}"] = out[f"D_{c}_se"] = out[f"D_{c}_half_lag"] = float("nan")
            return out
        t = w["t"]
        span = t[-1] - t[0]
        k = max(1, int(round(lag_fraction * len(w))))
        tau = float(np.mean(t[k:] - t[:-k]))
        out["lag"] = tau
        for c in ("x", "y"):
            pos = w[c]
            v = (pos[-1] - pos[0]) / span
            for name, kk in ((f"D_{c}", k), (f"D_{c}_half_lag", max(1, k // 2))):
                dx = pos[kk:] - pos[:-kk] - v * (t[kk:] - t[:-kk])
                lag = float(np.mean(t[kk:] - t[:-kk]))
                out[name] = float(np.mean(dx * dx) / (2.0 * lag))
            out[f"D_{c}_se"] = out[f"D_{c}"] * math.sqrt(2.0 * tau / span)
        return out

    def summary(self) -> dict:
        d = {"termination": self.termination, "steps": self.steps, "flights": self.flights,
             "simulated_time": self.simulated_time, "wall_time": self.wall_time,
             "contact_fraction": self.contact_time / self.simulated_time
             if self.simulated_time > 0 else float("nan"),
             "max_flight": self.max_flight, "max_hop": self.max_hop,
             "n_impacts": int(len(self.impacts)), "x": self.final["x"], "y": self.final["y"]}
        d.update(self.mean_velocity())
        d.update(self.diffusion())
        return d


def batch_mean_se(values, weights, batches: int = 10) -> tuple[float, float]:
    """Weighted mean and its standard error by batch means (batches of equal weight)."""
    values = np.asarray(values, dtype=float)
    weights = np.asarray(weights, dtype=float)
    if len(values) == 0:
        return float("nan"), float("nan")
    mean = float((values * weights).sum() / weights.sum())
    if len(values) < 2 * batches:
        return mean, float("inf")
    edges = np.linspace(0.0, weights.sum(), batches + 1)
    which = np.minimum(np.searchsorted(edges, np.cumsum(weights) - 0.5 * weights,
                                       side="right") - 1, batches - 1)
    bm = np.array([(values[which == i] * weights[which == i]).sum() / weights[which == i].sum()
                   for i in range(batches)])
    return mean, float(bm.std(ddof=1) / math.sqrt(batches))


def launch_position(p: PlaneParams) -> tuple[float, float, float]:
    """Just in contact (zero overlap) with plane sphere 0 at the origin, offset by y0, m."""
    reach = p.R + p.r
    return 0.0, p.y0, math.sqrt(reach * reach - p.y0 * p.y0)


def pack(p: PlaneParams, tile: Tile):
    """The kernel's arrays at t = 0: (prm, st, ist, nb_i, nb_f)."""
    mat = p._mat
    R, r = p.R, p.r
    reach = R + r
    if tile.hole_radius >= reach:
        raise ParameterError(
            f"The 'coverage' parameter of PlaneParams must leave no hole the ball falls "
            f"through (largest empty circle {tile.hole_radius:.4g} m against R + r = "
            f"{reach:.4g} m). Got {p.coverage!r} instead.")
    cos_t = math.sqrt(1.0 - p.sin_theta**2)
    dt = p.timestep
    prm = np.zeros(K.NP)
    prm[K.P_R] = R
    prm[K.P_RS] = r
    prm[K.P_INV_M] = 1.0 / mat.mass
    prm[K.P_INV_J] = 1.0 / mat.moment_of_inertia
    prm[K.P_KN] = p.k_n
    prm[K.P_GN] = mat.gamma_n
    prm[K.P_GS] = p.gamma_s
    prm[K.P_MU] = p.mu
    prm[K.P_GX] = p.g * p.sin_theta
    prm[K.P_GZ] = -p.g * cos_t
    prm[K.P_DT] = dt
    prm[K.P_REST_V2] = p.rest_speed**2
    prm[K.P_REST_T] = p.rest_time
    prm[K.P_RUNAWAY] = p.runaway_flight * p.spacing
    prm[K.P_ZMAX] = reach + p.runaway_hop * R
    prm[K.P_TMAX] = p.max_time
    prm[K.P_XSTOP] = p.spacings * p.spacing
    prm[K.P_WTIME] = p.window * dt
    prm[K.P_SCHEME] = K.SCHEME_HYBRID if p.integrator == "hybrid" else K.SCHEME_GEAR
    prm[K.P_SEG] = tile.spacing
    z_floor = math.sqrt(reach * reach - tile.hole_radius**2)
    z_lo = max(z_floor - 0.05 * reach, 0.0)
    prm[K.P_Z_FLOOR] = z_floor
    prm[K.P_Z_LO] = z_lo
    prm[K.P_HW] = math.sqrt(reach * reach - z_lo * z_lo)
    prm[K.P_SKIN] = 0.25 * tile.spacing
    prm[K.P_Z_GUARD] = z_floor - 0.2 * reach
    prm[K.P_OX], prm[K.P_OY] = tile.origin
    prm[K.P_T1X], prm[K.P_T1Y] = tile.t1
    prm[K.P_T2X], prm[K.P_T2Y] = tile.t2
    binv = tile.inverse
    prm[K.P_B11], prm[K.P_B12], prm[K.P_B21], prm[K.P_B22] = binv.ravel()
    prm[K.P_C1], prm[K.P_C2] = tile.cells
    prm[K.P_MARGIN] = tile.margin
    prm[K.P_N1] = float(np.linalg.norm(binv[0])) * tile.cells[0]
    prm[K.P_N2] = float(np.linalg.norm(binv[1])) * tile.cells[1]

    # room in the neighbour list: centres at least `spacing` apart within a radius rho number
    # at most (2 rho / spacing + 1)^2 (disjoint disks of radius spacing/2 inside rho + s/2)
    rho_max = max(reach + prm[K.P_SKIN], prm[K.P_HW] + prm[K.P_SEG])
    cap = int((2.0 * rho_max / tile.spacing + 1.0) ** 2) + 8
    nb_i = np.full((cap, 4), -1, dtype=np.int64)
    nb_f = np.zeros((cap, 2))

    st = np.zeros(K.NS)
    ist = np.zeros(K.NIS, dtype=np.int64)
    x, y, z = launch_position(p)
    near = tile.spheres_near(x, y, reach)
    d = np.sqrt((near[:, 0] - x) ** 2 + (near[:, 1] - y) ** 2 + z * z)
    if np.any(d < reach * (1.0 - 1e-12)):
        raise ParameterError(_message("PlaneParams", "y0", "a launch that overlaps no plane "
                                      "sphere", p.y0))
    st[K.S_X], st[K.S_X + 1] = x, p.vx0 * dt
    st[K.S_Y], st[K.S_Y + 1] = y, p.vy0 * dt
    st[K.S_Z], st[K.S_Z + 1] = z, p.vz0 * dt
    for c, w in zip((K.S_PX, K.S_PY, K.S_PZ), p.omega0):
        st[c + 1] = w * dt
    st[K.S_X + 2] = 0.5 * dt * dt * prm[K.P_GX]
    st[K.S_Z + 2] = 0.5 * dt * dt * prm[K.P_GZ]
    st[K.S_LIFT_X], st[K.S_LIFT_Y] = x, y
    st[K.S_APEX] = z
    st[K.S_MAX_APEX] = z
    ist[K.I_NB_WIDE] = -1  # build the neighbour list at the first step
    return prm, st, ist, nb_i, nb_f


#: Kernel steps per call.
CHUNK_STEPS = 1 << 18
#: Past this many windows, neighbours merge in pairs and the window length doubles.
MAX_WINDOWS = 1 << 20


def _merge_pairs(w: np.ndarray) -> np.ndarray:
    n = (w.shape[0] // 2) * 2
    a, b = w[0:n:2], w[1:n:2]
    out = b.copy()
    da, db = a[:, K.W_DUR], b[:, K.W_DUR]
    dur = da + db
    out[:, K.W_DUR] = dur
    for c in range(K.W_VX, K.NW):
        out[:, c] = (a[:, c] * da + b[:, c] * db) / dur
    return out


def elastic_energy(p: PlaneParams, tile: Tile, x: float, y: float, z: float) -> float:
    """Energy in the contact springs at (x, y, z), sum of k_n xi^2 / 2, J."""
    reach = p.R + p.r
    near = tile.spheres_near(x, y, reach)
    d = np.sqrt((near[:, 0] - x) ** 2 + (near[:, 1] - y) ** 2 + z * z)
    xi = np.clip(reach - d, 0.0, None)
    return float(0.5 * p.k_n * (xi * xi).sum())


def simulate_plane(p: PlaneParams, tile: Tile | None = None) -> PlaneRun:
    """Run one 3D scenario to its end and return its record.

    In pseudocode::

        build the tile (lattice, or disordered from `seed`); the ball just touches sphere 0
        repeat, in chunks of CHUNK_STEPS, until a stop condition:
            for each step (Gear) / each flight or contact step (hybrid):
                predict; rebuild the neighbour list after a sideways move of a skin
                for each sphere of the list: overlap -> forces, impacts, contact ends
                correct; accumulate the window; close it every `window` steps
                stop at rest, at a runaway, at x = spacings * 2r(1 + eps) or at max_time
            grow a full impact table; merge windows in pairs if there are too many
        the energy books; the record

    Raises ParameterError for a plane with a hole the ball falls through, and for a run that
    passes through the plane or becomes non-finite.
    """
    if tile is None:
        tile = build_tile(p)
    prm, st, ist, nb_i, nb_f = pack(p, tile)
    sx = np.ascontiguousarray(tile.centres[:, 0])
    sy = np.ascontiguousarray(tile.centres[:, 1])
    cell_start = tile.cell_start
    imp = np.empty((max(256, 16 * p.spacings), K.NI))
    win = np.empty((1024, K.NW))
    merges = 0
    start = time.perf_counter()
    while True:
        status = K.advance(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, CHUNK_STEPS)
        if status == K.GROW_IMPACTS:
            imp = np.concatenate((imp, np.empty_like(imp)))
        elif status == K.GROW_WINDOWS:
            n = int(ist[K.I_NWIN])
            if n >= MAX_WINDOWS:
                win[: n // 2] = _merge_pairs(win[:n])
                ist[K.I_NWIN] = n // 2
                prm[K.P_WTIME] *= 2.0
                merges += 1
            else:
                bigger = np.empty((min(2 * win.shape[0], MAX_WINDOWS), K.NW))
                bigger[:n] = win[:n]
                win = bigger
        elif status in _ERRORS:
            raise ParameterError(f"The 3D run stopped at t = {st[K.S_T]:.6g} s, x = "
                                 f"{st[K.S_X]:.6g} m: {_ERRORS[status]}.")
        elif status != K.RUNNING:
            break
    wall = time.perf_counter() - start

    n_imp, n_win = int(ist[K.I_NIMP]), int(ist[K.I_NWIN])
    impacts = np.empty(n_imp, dtype=PLANE_IMPACT_DTYPE)
    for col, name in enumerate(PLANE_IMPACT_DTYPE.names):
        impacts[name] = imp[:n_imp, col]
    windows = np.empty(n_win, dtype=PLANE_WINDOW_DTYPE)
    for col, name in enumerate(PLANE_WINDOW_DTYPE.names):
        windows[name] = win[:n_win, col]
    dt = prm[K.P_DT]
    x, y, z = st[K.S_X], st[K.S_Y], st[K.S_Z]
    v = np.array([st[K.S_X + 1], st[K.S_Y + 1], st[K.S_Z + 1]]) / dt
    w = np.array([st[K.S_PX + 1], st[K.S_PY + 1], st[K.S_PZ + 1]]) / dt
    mat = p._mat
    m, j = mat.mass, mat.moment_of_inertia
    x0, y0, z0 = launch_position(p)
    e0 = 0.5 * m * (p.vx0**2 + p.vy0**2 + p.vz0**2) + 0.5 * j * sum(c * c for c in p.omega0)
    ek = 0.5 * m * float(v @ v)
    er = 0.5 * j * float(w @ w)
    ep = -m * (prm[K.P_GX] * (x - x0) + prm[K.P_GZ] * (z - z0))
    ee = elastic_energy(p, tile, x, y, z)
    dn, dtg = st[K.S_DISS_N], st[K.S_DISS_T]
    energy = {"initial": e0, "kinetic_translational": ek, "kinetic_rotational": er,
              "potential": ep, "elastic": ee, "dissipated_normal": dn,
              "dissipated_tangential": dtg, "balance_error": ek + er + ep + ee + dn + dtg - e0}
    return PlaneRun(
        params=p, tile=tile, termination=_TERMINATION[status], windows=windows,
        impacts=impacts, energy={k: float(c) for k, c in energy.items()},
        final={"x": float(x), "y": float(y), "z": float(z), "v": v.tolist(), "omega": w.tolist()},
        steps=int(ist[K.I_STEP]), flights=int(ist[K.I_NFLIGHT]), simulated_time=float(st[K.S_T]),
        wall_time=float(wall), contact_time=float(st[K.S_CONTACT_TIME]),
        max_flight=float(st[K.S_MAX_FLIGHT]), max_hop=float(st[K.S_MAX_APEX] - (p.R + p.r)),
        neighbour_builds=int(ist[K.I_NB_BUILDS]), window_merges=merges)
