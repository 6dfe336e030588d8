"""The 3D model: a sphere on an inclined plane of fixed spheres (``Scenario(geometry=
"plane")``; bumpyline.plane, _kernel3d; docs/plane.md)."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import optimize

from bumpyline import ParameterError, Scenario, simulate
from bumpyline import _kernel3d as K
from bumpyline.analysis import AnalysisSettings
from bumpyline.engine import SimulationError
from bumpyline.plane import build_tile, disordered_tile, lattice_tile, pack

R0, RS = 0.01125, 0.005
REACH = R0 + RS


def P(**kw):
    """A plane scenario."""
    return Scenario(geometry="plane", **kw)


def run_plane(**kw):
    return simulate(P(**kw), progress=False)


def final_v(run):
    f = run.final
    return np.array([f["vx"], f["vy"], f["vz"]])


def final_omega(run):
    f = run.final
    return np.array([f["omega_x"], f["omega_y"], f["omega_z"]])


def final_pos(run):
    f = run.final
    return np.array([f["x"], f["y"], f["z"]])


def transient(n):
    return AnalysisSettings(transient_line_balls=n)


# ------------------------------------------------------------------------------ the plane
@pytest.mark.parametrize("lattice", ["square", "triangular"])
@pytest.mark.parametrize("alpha", [0.0, 7.3, 30.0, 44.0, 89.0])
def test_lattice_tile_repeats_the_infinite_lattice(lattice, alpha):
    a = 0.011
    tile = lattice_tile(lattice, 0.005, a, alpha, 0.06)
    # the infinite lattice, enumerated directly around a point
    ca, sa = math.cos(math.radians(alpha)), math.sin(math.radians(alpha))
    a1 = a * np.array([ca, sa])
    a2 = a * (np.array([-sa, ca]) if lattice == "square"
              else np.array([0.5 * ca - 0.5 * math.sqrt(3) * sa,
                             0.5 * sa + 0.5 * math.sqrt(3) * ca]))
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, y = rng.uniform(-1.0, 1.0, 2)
        radius = 0.04
        ij = np.mgrid[-200:201, -200:201].reshape(2, -1).T
        pts = ij[:, :1] * a1 + ij[:, 1:] * a2
        ref = pts[np.hypot(pts[:, 0] - x, pts[:, 1] - y) < radius]
        got = tile.spheres_near(x, y, radius)
        assert len(got) == len(ref)
        # every lattice point is found once, at its exact place
        d = np.hypot(got[:, None, 0] - ref[None, :, 0], got[:, None, 1] - ref[None, :, 1])
        assert np.all(d.min(axis=0) < 1e-12) and np.all(d.min(axis=1) < 1e-12)


@pytest.mark.parametrize("kind", ["triangular-12", "square-0", "disordered"])
def test_kernel_gather_agrees_with_brute_force(kind):
    if kind == "disordered":
        tile = disordered_tile(0.4, 0.005, 0.01, 0.4, 0.2, seed=5)
    else:
        lat, alpha = kind.split("-")
        tile = lattice_tile(lat, 0.005, 0.01, float(alpha), 0.06)
    p = P(coverage=0.3) if kind == "disordered" else P()
    assert_gather_matches_brute_force(p, tile, reach=3.0, seed=11)


def assert_gather_matches_brute_force(scenario, tile, *, reach: float, seed: int):
    """The 3D kernel's contact search (`gather`) at 200 random places within `reach` m of the
    origin finds exactly the spheres `Tile.spheres_near` finds, and its images and tile
    indices rebuild their centres."""
    prm, *_ = pack(scenario, tile)
    out_i = np.empty((400, 4), dtype=np.int64)
    out_f = np.empty((400, 2))
    rng = np.random.default_rng(seed)
    for _ in range(200):
        x, y = rng.uniform(-reach, reach, 2)
        radius = rng.uniform(0.001, 0.03)
        n = K.gather(x, y, radius, prm, tile.centres[:, 0].copy(), tile.centres[:, 1].copy(),
                     tile.cell_start, out_i, out_f)
        ref = tile.spheres_near(x, y, radius)
        assert n == len(ref)
        if n:
            got = out_f[:n]
            d = np.hypot(got[:, None, 0] - ref[None, :, 0], got[:, None, 1] - ref[None, :, 1])
            assert np.all(d.min(axis=0) < 1e-12)
            # the images and tile indices rebuild the centres
            back = tile.centres[out_i[:n, 0]] + out_i[:n, 1:2] * tile.t1 + out_i[:n, 2:3] * tile.t2
            assert np.allclose(back, got, rtol=0, atol=1e-12)


def _spheres_near_by_images(tile, x, y, radius):
    """Every image of the tile within the window, every sphere: the reference of
    `Tile.spheres_near` (its order: images (M1, M2), then spheres)."""
    binv = tile.inverse
    f = binv @ (np.array([x, y]) - tile.origin)
    ext = radius * np.linalg.norm(binv, axis=1) + 1.0
    out = []
    for m1 in range(math.floor(f[0] - ext[0]), math.floor(f[0] + ext[0]) + 1):
        for m2 in range(math.floor(f[1] - ext[1]), math.floor(f[1] + ext[1]) + 1):
            c = tile.centres + m1 * tile.t1 + m2 * tile.t2
            out.append(c[(c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2 < radius * radius])
    return np.concatenate(out)


@pytest.mark.parametrize("kw", [dict(coverage=0.8, packing="dense"), dict(coverage=0.5),
                                dict(lattice="triangular", alpha_deg=12.0),
                                dict(lattice="square")])
def test_spheres_near_is_every_image_searched(kw):
    """The one-pass search (a disordered tile's cells) returns the same centres, in the same
    order, bit for bit, as searching every image, for small and large radii."""
    tile_kw = {} if "lattice" in kw else dict(tile_length=0.4, tile_width=0.25)
    tile = build_tile(Scenario(geometry="plane", phi=3.0, sin_theta=0.05, **kw, **tile_kw))
    span = float(np.abs(tile.t1).max() + np.abs(tile.t2).max())
    rng = np.random.default_rng(5)
    found = 0
    for k in range(90):
        x, y = rng.uniform(-3 * span, 3 * span, 2)
        radius = (0.02, 0.03, 0.6 * span * rng.uniform())[k % 3]
        a, b = tile.spheres_near(x, y, radius), _spheres_near_by_images(tile, x, y, radius)
        assert a.shape == b.shape and np.array_equal(a, b), (x, y, radius)
        found += len(a)
    assert found > 0


def test_disordered_plane_min_distance_coverage_holes_and_seed():
    r, dmin, lx, ly = 0.005, 0.0105, 0.6, 0.3
    t1 = disordered_tile(0.45, r, dmin, lx, ly, seed=7)
    c = t1.centres
    # minimum image distances
    dx = c[:, None, 0] - c[None, :, 0]
    dy = c[:, None, 1] - c[None, :, 1]
    dx -= lx * np.round(dx / lx)
    dy -= ly * np.round(dy / ly)
    d = np.hypot(dx, dy) + np.eye(len(c)) * 1e9
    assert d.min() >= dmin * (1 - 1e-12)
    assert t1.coverage == pytest.approx(0.45, rel=2e-3)
    assert len(c) == round(0.45 * lx * ly / (math.pi * r * r))
    assert np.any(np.all(np.abs(c) < 1e-15, axis=1))  # a sphere at the origin
    # the largest empty circle against a dense search (a periodic k-d tree): no grid point
    # is farther from all centres than the reported hole radius, and the best one, refined,
    # reaches it
    from scipy.spatial import cKDTree

    tree = cKDTree(c - t1.origin, boxsize=(lx, ly))
    g = np.mgrid[0:lx:600j, 0:ly:300j].reshape(2, -1).T * (1 - 1e-12)
    best, _ = tree.query(g)
    assert best.max() <= t1.hole_radius * (1 + 1e-9)
    top = optimize.minimize(lambda q: -tree.query(np.mod(q, (lx, ly)))[0], g[np.argmax(best)],
                            method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-13})
    assert -top.fun == pytest.approx(t1.hole_radius, rel=1e-5)
    # the same seed gives the same plane, another seed another one
    t2 = disordered_tile(0.45, r, dmin, lx, ly, seed=7)
    t3 = disordered_tile(0.45, r, dmin, lx, ly, seed=8)
    assert np.array_equal(t1.centres, t2.centres)
    assert not np.array_equal(t1.centres[:50], t3.centres[:50])


@pytest.mark.parametrize("kwargs, name", [
    (dict(lattice="square", coverage=0.3), "coverage"),
    (dict(coverage=0.54, packing="rsa"), "coverage"),
    (dict(coverage=0.4, epsilon=0.2, packing="rsa"), "coverage"),  # > 0.97 x 0.547 / 1.2^2
    (dict(coverage=0.6, epsilon=0.2), "coverage"),  # > 0.85 / 1.2^2
    (dict(coverage=0.0), "coverage"),
    (dict(alpha_deg=90.0), "alpha_deg"),
    (dict(alpha_deg=-1.0), "alpha_deg"),
    (dict(coverage=0.3, alpha_deg=10.0), "alpha_deg"),
    (dict(lattice="hexagonal"), "lattice"),
    (dict(lattice="square", epsilon=1.4), "epsilon"),  # a hole the ball falls through
    (dict(y0=0.006), "y0"),
    (dict(e_n=1.3), "e_n"),
    (dict(dt=1e-4), "dt"),
    (dict(omega0=(1.0, 2.0)), "omega0"),
    (dict(omega0=1.0), "omega0"),
    (dict(epsilon_max=0.1), "epsilon_max"),
    (dict(integrator="verlet"), "integrator"),
    (dict(start="valley"), "start"),
    (dict(inertia="disc"), "inertia"),
    (dict(tile_length=1.0), "tile_length"),  # a lattice's tile is not a field
    (dict(coverage=0.3, tile_width=0.01), "tile_width"),
    (dict(runaway_hop=0.0), "runaway_hop"),
    (dict(geometry="sphere"), "geometry"),
])
def test_bad_input_is_refused_in_one_line(kwargs, name):
    kw = {"geometry": "plane", **kwargs}
    with pytest.raises(ParameterError) as exc:
        Scenario(**kw)
    msg = str(exc.value)
    assert "\n" not in msg and f"'{name}'" in msg and "Scenario" in msg


@pytest.mark.parametrize("name, value", [("lattice", "square"), ("alpha_deg", 0.0),
                                         ("coverage", 0.3), ("y0", 0.0), ("vz0", 0.0),
                                         ("runaway_hop", 1.0), ("tile_length", 1.0),
                                         ("tile_width", 1.0)])
def test_plane_fields_are_refused_on_the_line(name, value):
    with pytest.raises(ParameterError) as exc:
        Scenario(**{name: value})
    msg = str(exc.value)
    assert "\n" not in msg and f"'{name}'" in msg and "geometry='plane'" in msg


def test_plane_with_a_hole_the_ball_falls_through_is_refused():
    # a sparse disordered plane under a small ball: its largest hole is wider than R + r
    p = P(coverage=0.05, phi=0.5, tile_length=0.4, tile_width=0.2)
    with pytest.raises(ParameterError, match="falls"):
        simulate(p, progress=False)


# ------------------------------------------------------------------------------ the force law
def _reference_acceleration(p, tile, pos, v, w):
    """The paper's contact law in 3D, written naively (numpy vectors)."""
    m = p
    reach = p.R + p.r
    F = np.zeros(3)
    T = np.zeros(3)
    for c in tile.spheres_near(pos[0], pos[1], reach):
        d = pos - np.array([c[0], c[1], 0.0])
        dist = np.linalg.norm(d)
        if dist >= reach:
            continue
        n = d / dist
        fn = p.k_n * (reach - dist) - m.gamma_n * (v @ n)
        slip = v - (v @ n) * n + np.cross(w, -p.R * n)
        s = np.linalg.norm(slip)
        ft = -min(p.gamma_s * s, p.mu * abs(fn)) * slip / s
        F += fn * n + ft
        T += np.cross(-p.R * n, ft)
    g = np.array([p.g * p.sin_theta, 0.0, -p.g * math.sqrt(1 - p.sin_theta**2)])
    return F / m.mass + g, T / m.moment_of_inertia


@pytest.mark.parametrize("lattice", ["triangular", "square"])
def test_kernel_force_and_torque_agree_with_a_naive_reference(lattice):
    # After one Gear step from q2 = .. = q5 = 0, q2 = dt^2/2 a exactly, with a evaluated at
    # the predicted state (x + v dt, v, omega): the kernel's forces can be read off.
    p = P(lattice=lattice, alpha_deg=17.0, mu=0.4)
    tile = build_tile(p)
    dt = p.timestep
    rng = np.random.default_rng(2)
    n_checked = {1: 0, 2: 0, 3: 0}
    coulomb = viscous = 0
    a1, a2 = tile.t1 / tile.cells[0], tile.t2 / tile.cells[1]
    holes = tile.centres + (a1 + a2) / (2.0 if lattice == "square" else 3.0)
    for _ in range(150):
        # near the centre of a hole (up to 4 contacts) or anywhere; overlapping the k
        # highest contacts, k = 1, 2 or 3
        x, y = holes[rng.integers(len(holes))] + rng.normal(0, 0.1 * tile.spacing, 2) \
            if rng.random() < 0.6 else rng.uniform(-0.05, 0.05, 2)
        near = tile.spheres_near(x, y, REACH)
        zc = np.sqrt(REACH**2 - ((near - (x, y)) ** 2).sum(1))
        k = min(int(rng.integers(1, 4)), len(zc))
        z = np.sort(zc)[-k] - rng.uniform(1e-7, 2e-5)
        v = rng.normal(0, 0.1, 3)
        w = rng.normal(0, 10.0, 3) * (rng.random() < 0.7)
        if rng.random() < 0.3:  # nearly rolling: the viscous branch
            n = np.array([x - near[np.argmax(zc)][0], y - near[np.argmax(zc)][1], z])
            n /= np.linalg.norm(n)
            w = np.cross(n, v) / p.R + rng.normal(0, 1e-4, 3)
        prm, st, ist, nb_i, nb_f = pack(p, tile)
        st[:36] = 0.0
        st[K.S_X], st[K.S_Y], st[K.S_Z] = x - v[0] * dt, y - v[1] * dt, z - v[2] * dt
        st[K.S_X + 1], st[K.S_Y + 1], st[K.S_Z + 1] = v * dt
        st[K.S_PX + 1], st[K.S_PY + 1], st[K.S_PZ + 1] = w * dt
        imp = np.empty((64, K.NI))
        win = np.empty((4, K.NW))
        K.advance(st, ist, prm, tile.centres[:, 0].copy(), tile.centres[:, 1].copy(),
                  tile.cell_start, nb_i, nb_f, imp, win, 1)
        acc = 2.0 * np.array([st[K.S_X + 2], st[K.S_Y + 2], st[K.S_Z + 2]]) / dt**2
        alpha = 2.0 * np.array([st[K.S_PX + 2], st[K.S_PY + 2], st[K.S_PZ + 2]]) / dt**2
        ref_a, ref_al = _reference_acceleration(p, tile, np.array([x, y, z]), v, w)
        assert np.allclose(acc, ref_a, rtol=1e-9, atol=1e-9 * np.abs(ref_a).max())
        assert np.allclose(alpha, ref_al, rtol=1e-9, atol=1e-9 * np.abs(ref_al).max() + 1e-12)
        k = int(ist[K.I_NACTIVE])
        n_checked[min(k, 3)] += 1
        m = p
        for row in range(int(ist[K.I_NIMP])):  # impacts record v.n at the predicted state
            nn = np.array([x - imp[row, K.C_CX], y - imp[row, K.C_CY], z])
            assert imp[row, K.C_VN] == pytest.approx(v @ nn / np.linalg.norm(nn), rel=1e-12)
        # which friction branch did the first contact take?
        c = near[np.argmax(zc)]
        nn = np.array([x - c[0], y - c[1], z])
        nn /= np.linalg.norm(nn)
        fn = p.k_n * (REACH - np.linalg.norm([x - c[0], y - c[1], z])) - m.gamma_n * (v @ nn)
        sl = v - (v @ nn) * nn + np.cross(w, -p.R * nn)
        if p.gamma_s * np.linalg.norm(sl) > p.mu * abs(fn):
            coulomb += 1
        else:
            viscous += 1
    assert n_checked[2] + n_checked[3] > 10 and coulomb > 10 and viscous > 10


# ------------------------------------------------------------------------------ collisions
def _oblique(integrator, e_n, mu=0.13, y0=0.004, vt=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    reach = REACH
    n = np.array([0.0, y0, math.sqrt(reach**2 - y0**2)]) / reach
    v = -0.1 * n + np.array(vt)
    p = P(g=0.0, sin_theta=0.0, e_n=e_n, mu=mu, y0=y0, vx0=v[0], vy0=v[1], vz0=v[2],
          omega0=omega, max_time=0.003, integrator=integrator)
    return p, simulate(p, progress=False), n


@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
@pytest.mark.parametrize("e_n", [0.4, 0.7, 0.9])
def test_restitution_and_collision_time_from_one_oblique_collision(integrator, e_n):
    # head-on along an oblique line of centres (14 degrees off the normal, azimuth 90
    # degrees): one impact, normal velocity returned times e_n, lasting t_c.  Gear's error is
    # first-order in dt/t_c (the contact ends inside a step, whose corrector passes on only
    # part of the force's jump; exact only when t_c/dt is a whole number, as for 2D's
    # default t_c/50); the hybrid cuts the step at the exact separation.
    p, run, n = _oblique(integrator, e_n)
    tol = 2.0 * p.timestep / p.collision_time if integrator == "gear" else 2e-6
    assert len(run.impacts) == 1
    imp = run.impacts[0]
    assert imp["gamma"] == pytest.approx(math.asin(0.004 / REACH), rel=1e-9)
    assert imp["psi"] == pytest.approx(math.pi / 2, rel=1e-12)
    v_out = final_v(run)
    assert v_out @ n / 0.1 == pytest.approx(e_n, rel=tol)
    assert np.linalg.norm(v_out - (v_out @ n) * n) < 1e-9
    assert imp["contact_duration"] == pytest.approx(p.collision_time, rel=2e-3)
    # the impact angle's azimuth and the table survive the store: the run's measurement is
    # computed from the stored record
    kept = run.stored_record.impacts[0]
    assert kept["gamma"] == pytest.approx(imp["gamma"], rel=1e-4)


def test_oblique_sliding_collision_conserves_angular_momentum_about_the_contact_point():
    # g = 0: the contact force acts at the contact point Q, so L_Q = J omega + M (p - Q) x v
    # is conserved but for the small motion of Q on the sphere during the contact
    p, run, n = _oblique("hybrid", 0.7, mu=0.3, vt=(0.08, -0.03, 0.0), omega=(5.0, -20.0, 3.0))
    m = p
    x0, y0, z0 = 0.0, p.y0, math.sqrt(REACH**2 - p.y0**2)
    q = np.array([0.0, 0.0, 0.0]) + p.r * n  # contact point at onset
    v0 = np.array([p.vx0, p.vy0, p.vz0])
    L0 = m.moment_of_inertia * np.array(p.omega0) + m.mass * np.cross(np.array([x0, y0, z0]) - q, v0)
    L1 = m.moment_of_inertia * final_omega(run) + m.mass * np.cross(final_pos(run) - q, final_v(run))
    dL = L1 - L0
    impulse = m.mass * np.linalg.norm(final_v(run) - v0)
    # |dL| <= |Q(t) - Q(0)| x impulse; Q moves by about the tangential travel in t_c
    assert np.linalg.norm(dL) < 5e-6 * impulse  # measured: 2.3e-6 m
    assert np.linalg.norm(final_omega(run) - np.array(p.omega0)) > 1.0  # spun


@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_mirror_images_give_mirror_trajectories(integrator):
    # y -> -y maps the triangular lattice at alpha = 0 to itself; v_y, omega_x, omega_z flip
    kw = dict(lattice="triangular", phi=2.25, sin_theta=0.08, line_balls=12, vy0=0.02,
              omega0=(3.0, -1.0, 2.0), integrator=integrator)
    a = run_plane(y0=7e-4, **kw)
    b = run_plane(y0=-7e-4, vy0=-0.02, omega0=(-3.0, -1.0, -2.0),
                  **{k: v for k, v in kw.items() if k not in ("vy0", "omega0")})
    n = min(len(a.windows), len(b.windows), 40)
    wa, wb = a.record.windows[:n], b.record.windows[:n]
    for c, sign in (("x", 1), ("y", -1), ("z", 1), ("vx", 1), ("vy", -1), ("omega_x", -1),
                    ("omega_y", 1), ("omega_z", -1)):
        assert np.allclose(wa[c], sign * wb[c], rtol=1e-7, atol=1e-10), c


# ------------------------------------------------------------------------------ energy
@pytest.mark.parametrize("integrator, tol", [("gear", 3e-5), ("hybrid", 3e-6)])
def test_elastic_frictionless_motion_conserves_energy(integrator, tol):
    # e_n = 1, mu = 0 on the triangular lattice, down a slope: kinetic + potential + elastic
    # energy stays at its initial value (nothing is dissipated); per impact, relative to the
    # energy scale of the run
    run = run_plane(e_n=1.0, mu=0.0, sin_theta=0.02, vx0=0.1, max_time=0.5, line_balls=10**6,
                    integrator=integrator)
    e = run.energy
    assert e["dissipated_normal"] == pytest.approx(0.0, abs=1e-15)
    assert e["dissipated_tangential"] == pytest.approx(0.0, abs=1e-15)
    scale = e["initial"] + abs(e["potential"])
    assert len(run.impacts) > 30
    assert abs(e["balance_error"]) / scale / len(run.impacts) < tol


@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_dissipative_run_balances_its_energy_books(integrator):
    run = run_plane(line_balls=60, integrator=integrator)
    e = run.energy
    diss = e["dissipated_normal"] + e["dissipated_tangential"]
    assert e["dissipated_normal"] > 0 and e["dissipated_tangential"] > 0
    assert abs(e["balance_error"]) < 1e-4 * diss
    assert run.energy_ok and run.energy_error < 1e-4


# ------------------------------------------------------------------------------ the 2D limit
@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_a_ball_on_a_row_of_the_square_lattice_is_the_2d_line(integrator):
    # y0 = 0 on the square lattice at alpha = 0: the lateral forces vanish, the ball stays on
    # its row, and the 3D kernel does the 2D kernel's steps (same dt, same Gear scheme)
    p = P(lattice="square", phi=2.0, sin_theta=0.06, y0=0.0, line_balls=120,
          integrator=integrator)
    s2 = Scenario(phi=2.0, sin_theta=0.06, line_balls=120, integrator=integrator,
                  dt=p.timestep)
    r2 = simulate(s2, progress=False)
    r3 = simulate(p, progress=False)
    w = r3.record.windows
    assert np.all(w["y"] == 0.0) and np.all(w["omega_x"] == 0.0) and np.all(w["omega_z"] == 0.0)
    assert r3.regime == r2.regime == "B"
    assert r3.mean_velocity == pytest.approx(r2.mean_velocity, rel=1e-4)
    assert r3.mean_velocity_x == r3.mean_velocity
    # rolling: omega_y R, the 2D engine's -omega R
    assert r3.mean_omega_R == pytest.approx(r2.mean_omega_R, rel=1e-4)
    assert len(r3.impacts) == len(r2.impacts)
    assert r3.flights == r2.flights
    assert r3.line_balls_passed == r2.line_balls_passed


def _crossing_times(run):
    """Times at which x passes each spacing (interpolated between window ends), s."""
    w = run.record.windows
    a = run.scenario.pitch
    return np.interp(np.arange(1, int(w["x"][-1] / a)) * a, w["x"], w["t"])


def test_groove_of_the_square_lattice_attracts_the_ball_and_it_rolls_periodically():
    # a small offset grows: the ball settles between two rows (y = a/2) and rolls with a
    # periodic motion, every spacing taking the same time; on the triangular lattice the
    # same ball moves intermittently
    kw = dict(phi=2.0, sin_theta=0.06, line_balls=250, integrator="hybrid")
    run = run_plane(lattice="square", **kw)
    assert run.final["y"] == pytest.approx(0.5 * run.scenario.pitch, abs=1e-6)
    per = np.diff(_crossing_times(run))[-100:]
    assert per.std() < 1e-3 * per.mean()
    m = run.measure(transient(60))
    assert m.regime == "B" and abs(m.mean_velocity_y) < 1e-6
    # the periodic rolling hardly diffuses along x: far less than the intermittent motion on
    # the triangular lattice
    assert m.diffusion_x < 1e-3 * m.mean_velocity_x * run.scenario.pitch
    tri = run_plane(lattice="triangular", line_balls=600, integrator="hybrid")
    per = np.diff(_crossing_times(tri))[-100:]
    assert per.std() > 0.1 * per.mean()
    assert tri.regime == "B" and tri.diffusion_x > 100 * m.diffusion_x


# ------------------------------------------------------------------------------ symmetry
def test_no_lateral_drift_on_a_plane_symmetric_about_the_slope():
    # triangular lattice at alpha = 0 (symmetric under y -> -y); launches at +-y0: the mean
    # lateral velocity is zero within three standard errors of the launches' scatter, while
    # each run wanders sideways
    vy, wander = [], []
    for y0 in (4e-4, -4e-4, 1.1e-3, -1.1e-3, 1.7e-3, -1.7e-3, 2.3e-3, -2.3e-3):
        run = run_plane(y0=y0, line_balls=600, integrator="hybrid")
        assert run.termination == "line_balls" and run.regime == "B"
        vy.append(run.mean_velocity_y)
        wander.append(abs(run.final["y"]))
    vy = np.array(vy)
    assert abs(vy.mean()) < 3 * vy.std(ddof=1) / math.sqrt(len(vy))
    assert max(wander) > 0.02  # lateral wandering of several spacings


# ------------------------------------------------------------------------------ integrators
def test_gear_and_hybrid_agree_on_the_groove():
    kw = dict(lattice="square", phi=2.0, sin_theta=0.06, line_balls=250)
    g = run_plane(integrator="gear", **kw).measure(transient(60)).mean_velocity_x
    h = run_plane(integrator="hybrid", **kw).measure(transient(60)).mean_velocity_x
    assert h == pytest.approx(g, rel=5e-4)


def test_gear_and_hybrid_agree_on_the_triangular_lattice():
    # rolling between the rows at phi = 3 (periodic once settled; the approach to the cycle
    # takes ~100 spacings and differs between the schemes): the second half within 5e-4;
    # intermittent hopping at phi = 2.25, sin theta = 0.08: the means over launches within
    # three standard errors
    kw = dict(phi=3.0, sin_theta=0.03, line_balls=200)
    g = run_plane(integrator="gear", **kw).measure(transient(100)).mean_velocity_x
    h = run_plane(integrator="hybrid", **kw).measure(transient(100)).mean_velocity_x
    assert h == pytest.approx(g, rel=5e-4)
    out = {}
    for integ in ("gear", "hybrid"):
        v = [run_plane(y0=y0, line_balls=400, integrator=integ).mean_velocity_x
             for y0 in (5e-4, -5e-4, 1e-3, -1e-3)]
        out[integ] = (np.mean(v), np.std(v, ddof=1) / math.sqrt(len(v)))
    (g, sg), (h, sh) = out["gear"], out["hybrid"]
    assert abs(g - h) < 3 * math.hypot(sg, sh)


def test_hybrid_flight_contact_time_agrees_with_a_naive_reference():
    rng = np.random.default_rng(4)
    found = 0
    gx, gz = 9.81 * 0.08, -9.81 * math.sqrt(1 - 0.08**2)
    for _ in range(400):
        d = rng.uniform(-2 * REACH, 2 * REACH, 3)
        d[2] = abs(d[2])
        if np.linalg.norm(d) <= REACH:
            continue
        v = rng.normal(0, 0.3, 3)
        tmax = rng.uniform(0.001, 0.1)
        t = K.contact_time3(*d, *v, gx, gz, REACH, tmax)

        def dist(s, d=d, v=v):
            s = np.asarray(s, dtype=float)[..., None]
            return np.linalg.norm(d + v * s + 0.5 * np.array([gx, 0, gz]) * s * s, axis=-1) \
                - REACH

        ts = np.linspace(0, tmax, 20001)
        vals = dist(ts)
        inside = np.nonzero(vals <= 0)[0]
        if len(inside) == 0:
            if t < np.inf:  # a sliver the sampling missed: it must be real
                assert float(dist(t)) <= 1e-12
            continue
        i = inside[0]
        ref = optimize.brentq(lambda u: float(dist(u)), ts[i - 1], ts[i], xtol=1e-16,
                              rtol=1e-15)
        found += 1
        assert t == pytest.approx(ref, rel=1e-9, abs=1e-15)
    assert found > 30


# ------------------------------------------------------------------------------ run controls
@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_same_parameters_give_identical_bytes(integrator):
    p = P(line_balls=30, integrator=integrator)
    a, b = simulate(p, progress=False), simulate(p, progress=False)
    assert a.record.windows.tobytes() == b.record.windows.tobytes()
    assert a.record.impacts.tobytes() == b.record.impacts.tobytes()
    q = P(coverage=0.42, line_balls=10, integrator=integrator, tile_length=0.5, tile_width=0.2,
          seed=3)
    a, b = simulate(q, progress=False), simulate(dataclasses.replace(q), progress=False)
    assert a.record.windows.tobytes() == b.record.windows.tobytes()
    c = simulate(dataclasses.replace(q, seed=4), progress=False)   # another plane
    assert c.record.windows.tobytes() != a.record.windows.tobytes()


def test_ball_at_rest_in_a_pocket_comes_to_rest_without_chatter():
    # e_n = 0.1 in a triangular pocket: three contacts share the damped modes; at the 3D
    # default dt Gear settles, and the energy books close
    run = run_plane(sin_theta=0.0, vx0=0.05, e_n=0.1, max_time=3.0)
    assert run.termination == "rest" and run.regime == "A"
    e = run.energy
    assert abs(e["balance_error"]) < 2e-3 * (e["dissipated_normal"] + e["dissipated_tangential"])


def test_steep_slope_is_a_runaway_by_hop_or_flight():
    run = run_plane(sin_theta=0.4, line_balls=2000, integrator="hybrid")
    assert run.termination == "runaway" and run.regime == "C"
    p = run.scenario
    assert run.max_hop > p.hop_limit * p.R or run.max_flight > p.runaway_flight * p.pitch
    assert run.regime_reason == ("runaway hop" if run.max_hop > p.hop_limit * p.R
                                 else "runaway flight")


def test_a_hop_higher_than_runaway_hop_is_regime_c_while_v_x_is_modest():
    # a ball launched upwards off the plane at a modest v_x: the first flight rises above
    # R + r + R, and the C criterion stops it as a runaway by its hop, not by v_x
    run = run_plane(vx0=0.1, vz0=1.5, line_balls=50, integrator="hybrid")
    assert run.regime == "C" and run.regime_reason == "runaway hop"
    assert run.max_hop > run.scenario.R
    assert abs(run.final["vx"]) < 0.5
    # with a higher limit the same launch lands and the run goes on
    high = run_plane(vx0=0.1, vz0=1.5, line_balls=50, integrator="hybrid", runaway_hop=20.0)
    assert high.regime != "C" or high.regime_reason != "runaway hop"


def test_a_ball_passing_through_the_plane_is_an_error():
    # the softest spring accepted (the weight presses it 0.1 r in) and a launch straight
    # down at 3 m/s: the ball goes through a hole of the square lattice
    s = Scenario(geometry="plane", lattice="square", sin_theta=0.0, vx0=0.0, y0=0.0)
    k_n = s.mass * s.g / (0.1 * s.r) * 1.001
    p = P(lattice="square", k_n=k_n, sin_theta=0.0, vx0=0.0, vz0=-3.0, y0=0.0, max_time=1.0)
    with pytest.raises(SimulationError, match="passed through the plane"):
        simulate(p, progress=False)


def test_a_plane_run_without_impact_recording_is_the_same_trajectory():
    kw = dict(line_balls=40, integrator="hybrid")
    full = run_plane(**kw)
    bare = simulate(P(**kw), progress=False, record_impacts=False)
    assert len(full.record.impacts) > 20 and len(bare.record.impacts) == 0
    assert not bare.record.impacts_recorded
    assert bare.final == full.final and bare.record.steps == full.record.steps
    with pytest.raises(ParameterError, match="record_section"):
        simulate(P(**kw), progress=False, record_section=True)


@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_a_plane_run_without_impact_recording_keeps_no_impact_table(monkeypatch, integrator):
    # the kernel must never write (nor ask to grow) the impact table: the run keeps one row,
    # however many impacts it counts, and its windows and energy books are the same bits
    kw = dict(line_balls=30, integrator=integrator, dt=4.5e-6)
    seen = []
    advance = K.advance

    def spy(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
        imp[:] = -7.0  # a sentinel the kernel must leave alone
        status = advance(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps)
        seen.append((imp.shape[0], bool(np.all(imp == -7.0)), status, int(ist[K.I_NIMP])))
        return status

    full = run_plane(**kw)
    monkeypatch.setattr(K, "advance", spy)
    bare = simulate(P(**kw), progress=False, record_impacts=False)
    assert seen and all(rows == 1 and untouched for rows, untouched, _, _ in seen)
    assert all(status != K.GROW_IMPACTS for _, _, status, _ in seen)
    assert seen[-1][3] == len(full.record.impacts) > 20  # impacts still counted
    assert bare.record.windows.tobytes() == full.record.windows.tobytes()
    assert bare.final == full.final and bare.record.energy == full.record.energy
    assert len(bare.record.impacts) == 0 and not bare.record.impacts_recorded


def test_impact_table_columns():
    run = run_plane(line_balls=40, integrator="hybrid")
    imp = run.record.impacts
    assert len(imp) > 20
    assert np.all((imp["gamma"] >= 0) & (imp["gamma"] < math.pi / 2))
    assert np.all(np.abs(imp["psi"]) <= math.pi)
    assert np.all(imp["v_n"] <= 0)
    assert np.all(imp["v_t"] >= 0)
    assert np.all(np.diff(imp["t"]) >= 0)
    ended = imp[~np.isnan(imp["contact_duration"])]
    assert np.all(ended["contact_duration"] > 0)
    # the impacted centres are plane spheres
    tile = build_tile(run.scenario)
    for row in imp[:20]:
        near = tile.spheres_near(row["cx"], row["cy"], 1e-9)
        assert len(near) == 1


# ------------------------------------------------------------------------------ one vocabulary
#: Scenario's fields at model version 5, before the plane joined it: the line's store key is
#: made of these (and must stay so, or every stored 2D run would be lost).
LINE_FIELDS_V5 = ("phi", "sin_theta", "r", "e_n", "mu", "k_n", "gamma_s", "rho", "epsilon",
                  "epsilon_max", "seed", "g", "inertia", "start", "vx0", "vy0", "omega0",
                  "integrator", "dt", "line_balls", "max_time", "window", "rest_speed",
                  "rest_time", "runaway_flight", "runaway_speedup")


def _line_key_v5(s):
    """The 2D store key as the line's own fields compute it (model version 5's fields and
    version 6's runaway_speedup), written out naively: no plane field enters it."""
    import hashlib
    import json

    from bumpyline import MODEL_VERSION

    d = {f: getattr(s, f) for f in LINE_FIELDS_V5}
    d["dt"] = s.timestep
    if s.epsilon_max is None or s.epsilon_max == 0.0:
        d["epsilon_max"] = None
        d.pop("seed")
    d = {k: (v + 0.0 if isinstance(v, float) else v) for k, v in d.items()}
    text = json.dumps({"model_version": MODEL_VERSION, "scenario": d}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


@pytest.mark.parametrize("kw", [{}, dict(phi=3.0, sin_theta=0.05), dict(epsilon=0.2),
                                dict(epsilon_max=0.2, seed=4), dict(epsilon_max=0.0, seed=9),
                                dict(integrator="hybrid", dt=5e-6, omega0=-0.0),
                                dict(inertia="disc", start="valley", vy0=0.01)])
def test_the_line_keeps_its_store_key(kw):
    from bumpyline.store import scenario_key

    s = Scenario(**kw)
    assert scenario_key(s) == _line_key_v5(s)
    assert Scenario(geometry="line", **kw) == s
    assert "geometry" not in s.trajectory_dict()


def test_the_plane_key_holds_what_changes_the_trajectory_and_nothing_else():
    from bumpyline.store import scenario_key

    base = P()
    k0 = scenario_key(base)
    assert k0 != scenario_key(Scenario())                       # the line is another run
    same = [P(lattice="triangular"), P(alpha_deg=0.0), P(y0=5e-4), P(vz0=0.0),
            P(runaway_hop=1.0), P(omega0=(0.0, 0.0, -0.0)), P(seed=7), P(dt=base.timestep)]
    assert all(scenario_key(s) == k0 for s in same)
    other = [P(lattice="square"), P(alpha_deg=10.0), P(y0=1e-3), P(vz0=0.01),
             P(runaway_hop=2.0), P(omega0=(1.0, 0.0, 0.0)), P(epsilon=0.1), P(mu=0.2),
             P(line_balls=201), P(coverage=0.4)]
    keys = {scenario_key(s) for s in other}
    assert k0 not in keys and len(keys) == len(other)
    dis = P(coverage=0.4, seed=3)
    assert scenario_key(dis) != scenario_key(P(coverage=0.4, seed=4))  # another plane
    t = dis.tile_size
    assert scenario_key(P(coverage=0.4, seed=3, tile_length=t[0], tile_width=t[1])) \
        == scenario_key(dis)
    assert scenario_key(P(coverage=0.4, seed=3, tile_length=2 * t[0])) != scenario_key(dis)
    # a scenario rebuilt from its dict (as a store and the CLI's JSON do) is the same run
    assert Scenario.from_dict(dis.to_dict()) == dis
    assert Scenario.from_dict(P(omega0=(1.0, 2.0, 3.0)).to_dict()) == P(omega0=(1.0, 2.0, 3.0))


def test_a_plane_record_survives_the_store(tmp_path):
    from bumpyline.codec import PLANE_PRECISION_BITS, stored_record
    from bumpyline.store import Store

    run = run_plane(line_balls=200, integrator="hybrid")  # long enough to measure (regime B)
    assert run.regime == "B"
    rec, kept = run.record, stored_record(run.record)
    for table, bits in PLANE_PRECISION_BITS.items():
        a, b = getattr(rec, table), getattr(kept, table)
        assert a.dtype == b.dtype
        for col, nbits in bits.items():
            if col == "vx2":
                continue
            x = a[col][np.isfinite(a[col])]
            step = 2.0 ** (math.frexp(np.max(np.abs(x)))[1] - nbits)
            assert np.all(np.isnan(a[col]) == np.isnan(b[col])), col
            err = np.nanmax(np.abs(a[col] - b[col]))
            assert err <= 0.5 * step * (1 + 1e-9) + 4 * np.spacing(np.max(np.abs(x))), (table, col)
    assert np.array_equal(rec.impacts["sphere"], kept.impacts["sphere"])
    with Store(tmp_path / "runs.db") as store:
        store.put(run.scenario, run.record)
        back = store.get_record(run.scenario)
        assert back.windows.tobytes() == run.stored_record.windows.tobytes()
        assert back.impacts.tobytes() == run.stored_record.impacts.tobytes()
        assert back.extra == rec.extra and back.final == rec.final
        summary = store.get(run.scenario)
    assert summary == run.to_dict()
    for key in ("mean_velocity_x", "mean_velocity_y", "diffusion_x", "diffusion_y",
                "mean_velocity_x_se", "max_hop"):
        assert summary[key] == pytest.approx(getattr(run, key)), key


def _brownian_windows(rng, D, v, dt, n):
    """Windows of a drifting Brownian motion X = v t + sqrt(2 D) W(t) in x and y."""
    from bumpyline.analysis import PLANE_WINDOW_DTYPE

    w = np.zeros(n, dtype=PLANE_WINDOW_DTYPE)
    w["t"] = dt * np.arange(1, n + 1)
    w["duration"] = dt
    for c, drift in (("x", v), ("y", 0.0)):
        steps = drift * dt + math.sqrt(2 * D * dt) * rng.standard_normal(n)
        w[c] = np.cumsum(steps)
        w[f"v{c}"] = steps / dt
    return w


def test_diffusion_and_its_error_on_a_known_brownian_motion():
    # D from the mean-square displacement about the drift recovers the D of a drifting
    # Brownian motion, and its batch-means error is honest: over realisations, the spread of
    # the estimates matches the errors reported, and 3 errors cover the truth
    from bumpyline.analysis import plane_statistics

    rng = np.random.default_rng(1)
    D, v = 2e-4, 0.2
    est, err = [], []
    for _ in range(60):
        w = _brownian_windows(rng, D, v, 2e-3, 20000)
        st = plane_statistics(w, 0.0)
        est.append(st["diffusion_x"])
        err.append(st["diffusion_x_se"])
        assert abs(st["diffusion_y"] - D) < 4 * st["diffusion_y_se"]
        assert st["diffusion_x_half_lag"] == pytest.approx(D, rel=0.5)
        assert st["mean_velocity_x"] == pytest.approx(v, rel=0.05)
    est, err = np.array(est), np.array(err)
    assert est.mean() == pytest.approx(D, rel=0.03)
    assert 0.7 < est.std(ddof=1) / err.mean() < 1.4
    assert np.mean(np.abs(est - D) < 3 * err) > 0.9


def test_batch_means_error_is_honest_for_correlated_windows():
    # an AR(1) series with correlation time of 50 windows: the naive error would be 10x too
    # small; batch means cover the true mean as often as they claim
    from bumpyline.analysis import batch_means

    rng = np.random.default_rng(2)
    phi, n, hits = math.exp(-1 / 50), 20000, 0
    for _ in range(80):
        e = rng.standard_normal(n) * math.sqrt(1 - phi * phi)
        x = np.empty(n)
        x[0] = rng.standard_normal()
        for i in range(1, n):
            x[i] = phi * x[i - 1] + e[i]
        m, se = batch_means(x, np.ones(n))
        hits += abs(m) < 2 * se
    assert hits / 80 > 0.85


# ------------------------------------------------------------------------------ the command
def test_cli_runs_the_plane_and_prints_the_plane_keys_beside_the_line_keys(capsys):
    import json

    from bumpyline import cli

    argv = ["run", "--geometry", "plane", "--lattice", "triangular", "--phi", "2.25",
            "--sin-theta", "0.08", "--no-progress"]
    assert cli.main(argv + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert cli.main(["run", "--line-balls", "30", "--json", "--no-progress"]) == 0
    line = json.loads(capsys.readouterr().out)
    assert set(line) <= set(d)                                   # every 2D key is there
    for key in ("mean_velocity_x", "mean_velocity_y", "diffusion_x", "diffusion_y",
                "mean_velocity_x_se", "diffusion_x_se", "diffusion_lag"):
        assert key in d and key not in line
    assert d["geometry"] == "plane" and d["scenario"]["geometry"] == "plane"
    run = simulate(P(lattice="triangular", phi=2.25, sin_theta=0.08), progress=False)
    assert d["regime"] == run.regime
    if run.regime == "B":
        assert d["mean_velocity_x"] == pytest.approx(run.mean_velocity_x, rel=1e-12)
        assert d["diffusion_y"] == pytest.approx(run.diffusion_y, rel=1e-12)
    assert cli.main(argv[:-1] + ["--line-balls", "30", "--integrator", "hybrid",
                                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "plane: triangular lattice" in text and "spacings" in text


@pytest.mark.parametrize("args, name", [
    (["--geometry", "plane", "--lattice", "square", "--coverage", "0.3"], "coverage"),
    (["--geometry", "plane", "--coverage", "0.6", "--packing", "rsa"], "coverage"),
    (["--geometry", "plane", "--coverage", "0.9"], "coverage"),
    (["--geometry", "plane", "--alpha-deg", "90"], "alpha_deg"),
    (["--geometry", "plane", "--alpha-deg", "-5"], "alpha_deg"),
    (["--lattice", "triangular"], "lattice"),
    (["--y0", "0.001"], "y0"),
    (["--coverage", "0.3"], "coverage"),
    (["--geometry", "plane", "--omega0", "1", "2"], "--omega0"),
])
def test_cli_refuses_bad_plane_input_in_one_line(capsys, args, name):
    from bumpyline import cli

    assert cli.main(["run", *args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and name in err and "Traceback" not in err


def test_a_sweep_runs_plane_scenarios_into_a_store(tmp_path, capsys):
    from bumpyline import cli
    from bumpyline.store import Store

    cfg = tmp_path / "plane.toml"
    cfg.write_text('[base]\ngeometry = "plane"\nline_balls = 25\nintegrator = "hybrid"\n'
                   'omega0 = [0.0, 0.0, 0.0]\n[axes]\ny0 = [0.0005, -0.0005]\n')
    db = tmp_path / "runs.db"
    assert cli.main(["sweep", str(cfg), "--store", str(db), "--workers", "1",
                     "--no-progress"]) == 0
    with Store(db, readonly=True) as store:
        assert len(store) == 2
        got = store.get(P(line_balls=25, integrator="hybrid", y0=-5e-4))
    assert got["geometry"] == "plane"
    direct = run_plane(line_balls=25, integrator="hybrid", y0=-5e-4)
    assert got["mean_vx"] == pytest.approx(direct.mean_vx, rel=1e-12)
    out = tmp_path / "runs.nc"
    assert cli.main(["export", "--store", str(db), "--netcdf", str(out)]) == 0
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert list(ds.geometry.values) == ["plane", "plane"]
        assert ds.diffusion_x.attrs["units"] == "m^2/s"
