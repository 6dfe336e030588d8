"""The plane of fixed spheres as a periodic tile, and a 3D run's arrays on it.

A `Tile` is the plane of a `Scenario` with ``geometry="plane"``: a monolayer of fixed spheres
of radius r with centres at z = 0, in a square or triangular lattice rotated by alpha to the
slope, or at random positions (random sequential addition at a given coverage with a minimum
gap), repeated periodically.  `build_tile(scenario)` makes it; `pack(scenario, tile)` gives the
compiled 3D kernel's (`bumpyline._kernel3d`) parameters, state and neighbour list at t = 0.
The run itself is the engine's (`bumpyline.engine.plane_record`, through the run driver both
geometries share), which `bumpyline.simulate` measures into the same `Run` as a line's.
docs/plane.md describes the model.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import _kernel3d as k3
from . import _kernel_dense as _kd
from ._driver import pack_shared
from .analysis import PLANE_IMPACT_DTYPE, PLANE_WINDOW_DTYPE
from .scenario import (
    COVERAGE_MAX_FRACTION,
    LATTICES,
    RSA_JAMMING,
    TILE_LENGTH_DIAMETERS,
    TILE_WIDTH_DIAMETERS,
    ParameterError,
    Scenario,
)

__all__ = [
    "Tile", "lattice_tile", "disordered_tile", "dense_tile", "build_tile", "hexatic_order",
    "pair_correlation", "min_gap", "DENSE_INFLATION", "DENSE_MAX_ITER", "pack",
    "launch_position", "elastic_energy", "LATTICES", "RSA_JAMMING", "COVERAGE_MAX_FRACTION",
    "PLANE_IMPACT_DTYPE", "PLANE_WINDOW_DTYPE", "TILE_LENGTH_DIAMETERS", "TILE_WIDTH_DIAMETERS",
    "LATTICE_TILE_REACHES",
]

#: Candidates drawn per point wanted before the disordered plane gives up.
RSA_BUDGET = 4000
#: Candidates per batch (fixed, though the result does not depend on it).
RSA_BATCH = 1 << 16
#: The dense plane relaxes discs this much (relative) wider than the minimum distance, so
#: that the overlaps it leaves, below this fraction, cannot bring two centres closer.
DENSE_INFLATION = 2e-3
#: FIRE iterations before the dense plane gives up (the coverage is too close to jamming).
DENSE_MAX_ITER = 20000
#: A lattice tile spans at least this many times R + r across each of its sides.
LATTICE_TILE_REACHES = 6.0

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
        Candidates random sequential addition drew (0 otherwise).
    packing : str or None
        How a disordered plane was made: "rsa" (random sequential addition) or "dense" (the
        relaxed quench of `dense_tile`); None for a lattice.
    psi6 : float
        A disordered plane's local hexatic order, the mean of |psi_6| over its spheres
        (`hexatic_order`); NaN for a lattice.
    iterations : int
        FIRE iterations of a dense plane's relaxation (0 otherwise).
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
    packing: str | None = None
    psi6: float = math.nan
    iterations: int = 0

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

    @functools.cached_property
    def inverse(self) -> np.ndarray:
        """B^-1 for B = [T1 T2] (columns), 1/m (computed once a tile, read-only)."""
        binv = np.linalg.inv(np.column_stack((self.t1, self.t2)))
        binv.flags.writeable = False
        return binv

    @functools.cached_property
    def _inverse_rows(self) -> tuple:
        """(the norms of the rows of `inverse` as one array, each row's norm alone), 1/m:
        numpy's norms (np.linalg.norm of B^-1 along its rows, and of each row), once."""
        binv = self.inverse
        return (np.linalg.norm(binv, axis=1),
                (float(np.linalg.norm(binv[0])), float(np.linalg.norm(binv[1]))))

    @functools.cached_property
    def _clear_launches(self) -> set:
        """Launch positions (x, y, z, R + r) checked to overlap no sphere (`pack`)."""
        return set()

    def spheres_near(self, x: float, y: float, radius: float) -> np.ndarray:
        """Centres (m, shape (k, 2)) of the plane spheres within `radius` of (x, y), any image
        (in the order of the images (M1, M2), then of the spheres)."""
        binv = self.inverse
        f = binv @ (np.array([x, y]) - self.origin)
        reach = radius * self._inverse_rows[0]
        ext = reach + 1.0
        if reach.max() < 0.45:  # at most one image of a sphere within reach: one pass
            idx = self._cell_candidates(f, reach) if self.kind == "disordered" else None
            pool = self.centres if idx is None else self.centres[idx]
            q = (np.array([x, y]) - pool) @ binv.T
            m = np.rint(q)
            lo, hi = np.floor(f - ext), np.floor(f + ext)
            sel = np.nonzero(np.all((np.abs(q - m) <= reach * (1.0 + 1e-9) + 1e-12)
                                    & (m >= lo) & (m <= hi), axis=1))[0]
            cand = sel if idx is None else idx[sel]
            m1, m2 = m[sel, 0][:, None], m[sel, 1][:, None]
            c = self.centres[cand] + m1 * self.t1 + m2 * self.t2  # as the loop below sums
            d2 = (c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2
            keep = d2 < radius * radius
            order = np.lexsort((cand[keep], m2[keep, 0], m1[keep, 0]))
            return c[keep][order]
        out = []
        for m1 in range(int(math.floor(f[0] - ext[0])), int(math.floor(f[0] + ext[0])) + 1):
            for m2 in range(int(math.floor(f[1] - ext[1])), int(math.floor(f[1] + ext[1])) + 1):
                c = self.centres + m1 * self.t1 + m2 * self.t2
                d2 = (c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2
                out.append(c[d2 < radius * radius])
        return np.concatenate(out) if out else np.empty((0, 2))

    def _cell_candidates(self, f: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """Indices (sorted) of a disordered tile's spheres in the cells (with one cell of
        slack) that the fractional window f +- reach covers, any image: a superset of the
        spheres within reach.  A disordered tile's cell is floor(c g) of the sphere's
        fractional position g in [0, 1) (`_periodic_tile`)."""
        axes = []
        for k, c in enumerate(self.cells):
            a = int(math.floor((f[k] - reach[k]) * c)) - 1
            b = int(math.floor((f[k] + reach[k]) * c)) + 1
            axes.append(np.arange(c) if b - a + 1 >= c else np.unique(np.arange(a, b + 1) % c))
        cells = (axes[0][:, None] * self.cells[1] + axes[1][None, :]).ravel()
        lo, hi = self.cell_start[cells], self.cell_start[cells + 1]
        n = hi - lo
        if n.sum() == 0:
            return np.empty(0, dtype=np.int64)
        idx = np.repeat(lo - np.concatenate(([0], np.cumsum(n)[:-1])), n) + np.arange(n.sum())
        return np.sort(idx)

    def spheres_along(self, xs, ys, radius: float) -> np.ndarray:
        """Centres (m, shape (k, 2), each once) of the plane spheres within `radius` of any of
        the points (xs, ys), m: the spheres a path passes over."""
        from scipy.spatial import cKDTree

        pts = np.column_stack((np.asarray(xs, float), np.asarray(ys, float)))
        if len(pts) == 0:
            return np.empty((0, 2))
        lo, hi = pts.min(axis=0) - radius, pts.max(axis=0) + radius
        corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
        f = (corners - self.origin) @ self.inverse.T
        tree = cKDTree(pts)
        out = []
        for m1 in range(int(math.floor(f[:, 0].min())) - 1, int(math.floor(f[:, 0].max())) + 2):
            for m2 in range(int(math.floor(f[:, 1].min())) - 1,
                            int(math.floor(f[:, 1].max())) + 2):
                c = self.centres + m1 * self.t1 + m2 * self.t2
                box = np.all((c >= lo) & (c <= hi), axis=1)
                if not box.any():
                    continue
                c = c[box]
                d, _ = tree.query(c, distance_upper_bound=radius)
                out.append(c[np.isfinite(d)])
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
    n_target = _sphere_count(coverage, r, length, width)
    rng = np.random.default_rng(seed)
    cs = min_distance / math.sqrt(2.0)
    grid = np.full((int(length / cs) + 1, int(width / cs) + 1), -1, dtype=np.int64)
    pts = np.empty((n_target, 2))
    n = 0
    drawn = 0
    budget = RSA_BUDGET * n_target
    while n < n_target and drawn < budget:
        cand = rng.random((RSA_BATCH, 2)) * (length, width)
        n, used = k3.rsa_accept(cand, pts, n, n_target, grid, length, width, min_distance)
        drawn += used
    if n < n_target:
        reach = n * math.pi * r * r / (length * width)
        raise ParameterError(
            f"The 'coverage' parameter of Scenario must be reachable by random sequential "
            f"addition. Got {coverage!r} instead: {reach:.4g} after {drawn} candidates.")
    return _periodic_tile(pts, r, min_distance, length, width, seed, packing="rsa",
                          candidates=int(drawn))


def dense_tile(coverage: float, r: float, min_distance: float, length: float,
               width: float, seed: int) -> Tile:
    """A dense random monolayer: N discs at `coverage`, centres at least `min_distance` apart (m).

    A quench of soft discs (O'Hern, Silbert, Liu & Nagel, Phys. Rev. E 68, 011306 (2003)):
    N = round(coverage length width / (pi r^2)) centres uniform in the periodic length x width
    rectangle (m), drawn with ``numpy.random.default_rng(seed)`` (PCG64), are pushed apart by
    minimising the harmonic overlap energy of discs of diameter min_distance (1 +
    DENSE_INFLATION) with FIRE (Bitzek et al., Phys. Rev. Lett. 97, 170201 (2006);
    `bumpyline._kernel_dense.relax`) until no two overlap by more than DENSE_INFLATION /
    (1 + DENSE_INFLATION) of that diameter, so that every pair is at least `min_distance`
    apart (checked).  Below jamming the energy falls to zero; monodisperse discs order
    locally as the coverage grows (`Tile.psi6`; docs/plane.md, "The dense plane").  The
    tile is shifted so that the first point is at the origin.  Raises ParameterError if the
    overlaps do not vanish within DENSE_MAX_ITER iterations (the coverage is too close to
    jamming) or if the tile is narrower than 3 inflated diameters.
    """
    n_target = _sphere_count(coverage, r, length, width)
    d = min_distance * (1.0 + DENSE_INFLATION)
    lx, ly = length / d, width / d
    for name, side in (("tile_length", lx), ("tile_width", ly)):
        if side < 3.0:
            raise ParameterError(
                f"The '{name}' parameter of Scenario must be at least {3.0 * d:.4g} m (3 "
                f"minimum distances) for the dense plane. Got {side * d!r} instead.")
    rng = np.random.default_rng(seed)
    p = rng.random((n_target, 2)) * (lx, ly)
    # cell order keeps the relaxation's memory access local; the result depends on it only
    # through the (fixed) order
    order = np.argsort(np.floor(p[:, 0]).astype(np.int64) * (int(ly) + 1)
                       + np.floor(p[:, 1]).astype(np.int64), kind="stable")
    x, y = np.ascontiguousarray(p[order, 0]), np.ascontiguousarray(p[order, 1])
    tol = DENSE_INFLATION / (1.0 + DENSE_INFLATION)
    iterations, worst = _kd.relax(x, y, lx, ly, tol, DENSE_MAX_ITER)
    if worst > tol:
        raise ParameterError(
            f"The 'coverage' parameter of Scenario must be reachable by the dense packing. "
            f"Got {coverage!r} instead: overlaps of {worst:.3g} diameters left after "
            f"{iterations} iterations.")
    raw = np.column_stack((x, y)) * d
    raw[:, 0] = np.where(raw[:, 0] >= length, raw[:, 0] - length, raw[:, 0])
    raw[:, 1] = np.where(raw[:, 1] >= width, raw[:, 1] - width, raw[:, 1])
    if min_gap(raw, length, width) < min_distance:  # pragma: no cover - tol guarantees it
        raise RuntimeError("the dense packing left an overlap: please report this scenario")
    return _periodic_tile(raw, r, min_distance, length, width, seed, packing="dense",
                          iterations=int(iterations))


def _sphere_count(coverage: float, r: float, length: float, width: float) -> int:
    n_target = int(round(coverage * length * width / (math.pi * r * r)))
    if n_target < 1:
        raise ParameterError(f"The 'coverage' parameter of Scenario must be large enough for "
                             f"one sphere in the tile. Got {coverage!r} instead.")
    return n_target


def min_gap(points: np.ndarray, length: float, width: float) -> float:
    """The smallest centre distance of a periodic point set in [0, length) x [0, width), m
    (minimum image; scipy.spatial.cKDTree with boxsize)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points, boxsize=(length, width))
    d, _ = tree.query(points, k=2)
    return float(d[:, 1].min())


def hexatic_order(points: np.ndarray, length: float, width: float) -> tuple[float, float]:
    """The bond-orientational (hexatic) order of a periodic point set in [0, length) x
    [0, width) (m): (mean of |psi_6,j|, |mean of psi_6,j|).

    psi_6,j = (1/6) sum over the 6 nearest neighbours k of exp(6 i theta_jk), theta_jk the
    angle of the bond j -> k (minimum image; Nelson & Halperin's order parameter, here with
    the 6 nearest neighbours).  The first number is the local order (1 on a perfect
    triangular lattice, 0.35 for uniform random points, high also in a polycrystal); the
    second the global one (near 0 unless one orientation spans the tile).
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(points, boxsize=(length, width))
    _, idx = tree.query(points, k=7)
    b = points[idx[:, 1:]] - points[:, None, :]
    b[..., 0] -= length * np.round(b[..., 0] / length)
    b[..., 1] -= width * np.round(b[..., 1] / width)
    psi = np.exp(6j * np.arctan2(b[..., 1], b[..., 0])).mean(axis=1)
    return float(np.abs(psi).mean()), float(abs(psi.mean()))


def pair_correlation(points: np.ndarray, length: float, width: float, r_max: float,
                     bins: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """g(r) of a periodic point set in [0, length) x [0, width) (m): (bin centres, m; g),
    from all pairs closer than `r_max` (minimum image), normalised by the ideal gas's
    pair count N (N - 1) / (2 A) 2 pi r dr."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points, boxsize=(length, width))
    pairs = tree.query_pairs(r_max, output_type="ndarray")
    b = points[pairs[:, 0]] - points[pairs[:, 1]]
    b[:, 0] -= length * np.round(b[:, 0] / length)
    b[:, 1] -= width * np.round(b[:, 1] / width)
    count, edges = np.histogram(np.hypot(b[:, 0], b[:, 1]), bins=bins, range=(0.0, r_max))
    n = len(points)
    ideal = 0.5 * n * (n - 1) / (length * width) * math.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    return 0.5 * (edges[1:] + edges[:-1]), count / ideal


def _periodic_tile(raw: np.ndarray, r: float, min_distance: float, length: float,
                   width: float, seed: int, **extra) -> Tile:
    """The disordered Tile of the points `raw` in [0, length) x [0, width) (m): shifted so that
    the first is at the origin, sorted into cells of side >= min_distance, with its deepest
    hole and its hexatic order."""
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
    psi6 = hexatic_order(raw, length, width)[0] if len(raw) > 7 else math.nan
    return Tile(kind="disordered", centres=np.ascontiguousarray(raw[order] - raw[0]),
                t1=np.array([length, 0.0]), t2=np.array([0.0, width]), origin=origin,
                cells=(c1, c2), cell_start=cell_start, margin=0.5 + 1e-9, spacing=min_distance,
                hole_radius=hole, alpha_deg=0.0,
                coverage=len(raw) * math.pi * r * r / (length * width), seed=seed,
                psi6=psi6, **extra)


# ============================================================================ one 3D run
def build_tile(s: Scenario) -> Tile:
    """The plane's tile for a plane scenario (deterministic; the last few cached).

    A lattice: `lattice_tile` with both widths at least LATTICE_TILE_REACHES (R + r).  The
    disordered plane: `disordered_tile` (packing "rsa") or `dense_tile` (packing "dense") of
    `Scenario.tile_size` with the scenario's seed."""
    kind = s.plane_kind
    if kind is None:
        raise ParameterError("build_tile needs a Scenario with geometry='plane'. Got "
                             f"geometry={s.geometry!r} instead.")
    if kind == "disordered":
        length, width = s.tile_size
        return _disordered_cached(s.plane_packing, s.coverage, s.r, s.pitch, length, width,
                                  s.seed)
    alpha = 0.0 if s.alpha_deg is None else s.alpha_deg
    return _cached(lattice_tile, kind, s.r, s.pitch, alpha, LATTICE_TILE_REACHES * (s.R + s.r))


_TILE_CACHE: dict = {}


def _disordered_cached(packing, *args) -> Tile:
    return _cached(dense_tile if packing == "dense" else disordered_tile, *args)


def _cached(make, *args) -> Tile:
    """make(*args), made once for the last few different arguments (a tile is never changed
    after it is made, so runs of one plane share it, and its `Tile.inverse`)."""
    key = (make.__name__,) + args
    if key not in _TILE_CACHE:
        if len(_TILE_CACHE) > 8:
            _TILE_CACHE.clear()
        _TILE_CACHE[key] = make(*args)
    return _TILE_CACHE[key]


def launch_position(s: Scenario) -> tuple[float, float, float]:
    """Just in contact (zero overlap) with plane sphere 0 at the origin, offset by y0, m."""
    reach = s.R + s.r
    y0 = s.launch_y0
    return 0.0, y0, math.sqrt(reach * reach - y0 * y0)


def pack(s: Scenario, tile: Tile, record_impacts: bool = True):
    """The kernel's arrays at t = 0: (prm, st, ist, nb_i, nb_f); without `record_impacts` the
    kernel counts impacts and never writes its impact table.  Raises ParameterError for a
    plane with a hole the ball falls through, and for a launch that overlaps a sphere."""
    R, r = s.R, s.r
    reach = R + r
    if tile.hole_radius >= reach:
        raise ParameterError(
            f"The 'coverage' parameter of Scenario must leave no hole the ball falls "
            f"through (largest empty circle {tile.hole_radius:.4g} m of the tile with seed "
            f"{s.seed}, against R + r = {reach:.4g} m). Got {s.coverage!r} instead.")
    prm = np.zeros(k3.NP)
    dt = pack_shared(prm, k3, s)
    prm[k3.P_RUNAWAY] = s.runaway_flight * s.pitch
    prm[k3.P_ZMAX] = reach + s.hop_limit * R
    prm[k3.P_XSTOP] = s.line_balls * s.pitch
    prm[k3.P_SEG] = tile.spacing
    z_floor = math.sqrt(reach * reach - tile.hole_radius**2)
    z_lo = max(z_floor - 0.05 * reach, 0.0)
    prm[k3.P_Z_FLOOR] = z_floor
    prm[k3.P_Z_LO] = z_lo
    prm[k3.P_HW] = math.sqrt(reach * reach - z_lo * z_lo)
    prm[k3.P_SKIN] = 0.25 * tile.spacing
    prm[k3.P_Z_GUARD] = z_floor - 0.2 * reach
    prm[k3.P_OX], prm[k3.P_OY] = tile.origin
    prm[k3.P_T1X], prm[k3.P_T1Y] = tile.t1
    prm[k3.P_T2X], prm[k3.P_T2Y] = tile.t2
    binv = tile.inverse
    prm[k3.P_B11], prm[k3.P_B12], prm[k3.P_B21], prm[k3.P_B22] = binv.ravel()
    prm[k3.P_C1], prm[k3.P_C2] = tile.cells
    prm[k3.P_MARGIN] = tile.margin
    norm1, norm2 = tile._inverse_rows[1]
    prm[k3.P_N1] = norm1 * tile.cells[0]
    prm[k3.P_N2] = norm2 * tile.cells[1]
    prm[k3.P_RECORD] = 1.0 if record_impacts else 0.0
    prm[k3.P_LANES] = 8.0

    # room in the neighbour list: centres at least `spacing` apart within a radius rho number
    # at most (2 rho / spacing + 1)^2 (disjoint disks of radius spacing/2 inside rho + s/2)
    rho_max = max(reach + prm[k3.P_SKIN], prm[k3.P_HW] + prm[k3.P_SEG])
    cap = int((2.0 * rho_max / tile.spacing + 1.0) ** 2) + 8
    nb_i = np.full((cap, 4), -1, dtype=np.int64)
    nb_f = np.zeros((cap, 2))

    st = np.zeros(k3.NS)
    ist = np.zeros(k3.NIS, dtype=np.int64)
    x, y, z = launch_position(s)
    if (x, y, z, reach) not in tile._clear_launches:  # once a launch on a (cached) tile
        near = tile.spheres_near(x, y, reach)
        d = np.sqrt((near[:, 0] - x) ** 2 + (near[:, 1] - y) ** 2 + z * z)
        if np.any(d < reach * (1.0 - 1e-12)):  # pragma: no cover - |y0| < r (1 + eps) prevents it
            raise ParameterError(f"The 'y0' parameter of Scenario must give a launch that "
                                 f"overlaps no plane sphere. Got {s.y0!r} instead.")
        tile._clear_launches.add((x, y, z, reach))
    st[k3.S_X], st[k3.S_X + 1] = x, s.vx0 * dt
    st[k3.S_Y], st[k3.S_Y + 1] = y, s.vy0 * dt
    st[k3.S_Z], st[k3.S_Z + 1] = z, s.launch_vz0 * dt
    for c, w in zip((k3.S_PX, k3.S_PY, k3.S_PZ), s.launch_omega0):
        st[c + 1] = w * dt
    st[k3.S_X + 2] = 0.5 * dt * dt * prm[k3.P_GX]
    st[k3.S_Z + 2] = 0.5 * dt * dt * prm[k3.P_GZ]
    st[k3.S_LIFT_X], st[k3.S_LIFT_Y] = x, y
    st[k3.S_APEX] = z
    st[k3.S_MAX_APEX] = z
    ist[k3.I_NB_WIDE] = -1  # build the neighbour list at the first step
    return prm, st, ist, nb_i, nb_f


def elastic_energy(s: Scenario, tile: Tile, x: float, y: float, z: float) -> float:
    """Energy in the contact springs at (x, y, z), sum of k_n xi^2 / 2, J."""
    reach = s.R + s.r
    near = tile.spheres_near(x, y, reach)
    d = np.sqrt((near[:, 0] - x) ** 2 + (near[:, 1] - y) ** 2 + z * z)
    xi = np.clip(reach - d, 0.0, None)
    return float(0.5 * s.k_n * (xi * xi).sum())
