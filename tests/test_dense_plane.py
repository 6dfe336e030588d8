"""The dense disordered plane (packing="dense"): a relaxed random monolayer of fixed spheres.

docs/plane.md, "The dense plane".  The tiles here are small (0.4 m x 0.2 m, 40 x 20 sphere
diameters, some 800 spheres) so that a brute-force check of every pair stays cheap.
"""

import json
import math

import numpy as np
import pytest

from bumpyline import Scenario, cli, simulate
from bumpyline.plane import build_tile, dense_tile, disordered_tile, hexatic_order, min_gap, pair_correlation
from bumpyline.scenario import COVERAGE_MAX_FRACTION, DENSE_MAX, RSA_JAMMING, ParameterError

R_S, LX, LY = 0.005, 0.4, 0.2


def _min_image(c, lx, ly):
    """All pair distances of the points c (minimum image), brute force; the diagonal inf."""
    dx = c[:, None, 0] - c[None, :, 0]
    dy = c[:, None, 1] - c[None, :, 1]
    dx -= lx * np.round(dx / lx)
    dy -= ly * np.round(dy / ly)
    return np.hypot(dx, dy) + np.diag(np.full(len(c), np.inf))


@pytest.mark.parametrize("coverage", [0.6, 0.75, 0.8])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dense_plane_has_no_overlap_and_its_coverage(coverage, seed):
    dmin = 2.0 * R_S
    t = dense_tile(coverage, R_S, dmin, LX, LY, seed)
    n = round(coverage * LX * LY / (math.pi * R_S**2))
    assert t.n_spheres == n and t.packing == "dense" and t.kind == "disordered"
    # the coverage achieved is the one asked for, to the rounding of N (half a sphere)
    assert abs(t.coverage - coverage) <= 0.5 * math.pi * R_S**2 / (LX * LY)
    d = _min_image(t.centres, LX, LY)
    assert d.min() >= dmin
    assert min_gap(t.centres - t.origin, LX, LY) == pytest.approx(d.min(), rel=1e-12)
    assert np.any(np.all(np.abs(t.centres) < 1e-15, axis=1))  # a sphere at the origin


def test_dense_plane_keeps_the_minimum_gap_of_epsilon():
    s = Scenario(geometry="plane", coverage=0.7, packing="dense", epsilon=0.05,
                 tile_length=LX, tile_width=LY, phi=3.0)
    t = build_tile(s)
    assert t.spacing == s.pitch == pytest.approx(2 * R_S * 1.05)
    assert _min_image(t.centres, LX, LY).min() >= s.pitch
    assert t.coverage == pytest.approx(0.7, abs=0.5 * math.pi * R_S**2 / (LX * LY))


def test_dense_plane_is_periodic_without_a_seam():
    """Across the tile's edges the gap holds (minimum image) and the packing is as dense as
    inside: the neighbours of the spheres next to an edge, counted through it, are as many as
    those of the others."""
    dmin = 2.0 * R_S
    t = dense_tile(0.8, R_S, dmin, LX, LY, seed=3)
    c = t.centres - t.origin  # in [0, LX) x [0, LY)
    assert np.all((c >= 0) & (c < (LX, LY)))
    d = _min_image(c, LX, LY)
    direct = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    across = d < direct - 1e-12  # pairs closest through an edge
    assert across.sum() > 0 and d[across].min() >= dmin
    near = d < 1.1 * dmin
    edge = ((c[:, 0] < dmin) | (c[:, 0] > LX - dmin) | (c[:, 1] < dmin)
            | (c[:, 1] > LY - dmin))
    assert edge.sum() > 50
    assert near[edge].sum(1).mean() == pytest.approx(near[~edge].sum(1).mean(), rel=0.15)


def test_dense_plane_is_reproducible_from_its_seed():
    a = dense_tile(0.75, R_S, 2 * R_S, LX, LY, seed=11)
    b = dense_tile(0.75, R_S, 2 * R_S, LX, LY, seed=11)
    c = dense_tile(0.75, R_S, 2 * R_S, LX, LY, seed=12)
    assert a.centres.tobytes() == b.centres.tobytes()
    assert np.array_equal(a.origin, b.origin) and a.iterations == b.iterations
    assert not np.array_equal(a.centres, c.centres)


def test_hexatic_order_agrees_with_a_direct_sum_and_its_limits():
    rng = np.random.default_rng(4)
    p = rng.random((300, 2)) * (1.0, 0.5)
    local, glob = hexatic_order(p, 1.0, 0.5)
    d = _min_image(p, 1.0, 0.5)
    psi = []
    for j in range(len(p)):
        ks = np.argsort(d[j])[:6]
        b = p[ks] - p[j]
        b -= np.round(b / (1.0, 0.5)) * (1.0, 0.5)
        psi.append(np.mean(np.exp(6j * np.arctan2(b[:, 1], b[:, 0]))))
    assert local == pytest.approx(np.mean(np.abs(psi)), rel=1e-12)
    assert glob == pytest.approx(abs(np.mean(psi)), rel=1e-9, abs=1e-12)
    assert 0.25 < local < 0.45  # uniform random points
    # a perfect triangular lattice (a whole tile of it) is ordered, locally and globally
    a = 2 * R_S
    i, j = np.meshgrid(np.arange(12), np.arange(8), indexing="ij")
    c = np.column_stack(((i + 0.5 * (j % 2)).ravel() * a, j.ravel() * a * math.sqrt(3) / 2))
    lx, ly = 12 * a, 8 * a * math.sqrt(3) / 2
    local, glob = hexatic_order(c, lx, ly)
    assert local == pytest.approx(1.0, abs=1e-9) and glob == pytest.approx(1.0, abs=1e-9)


def test_pair_correlation_of_a_gas_is_one_and_of_the_dense_plane_has_its_contact_peak():
    rng = np.random.default_rng(5)
    p = rng.random((4000, 2)) * (2.0, 1.0)
    r, g = pair_correlation(p, 2.0, 1.0, 0.2, bins=20)
    assert np.all(np.abs(g - 1.0) < 0.2)
    t = dense_tile(0.8, R_S, 2 * R_S, LX, LY, seed=0)
    r, g = pair_correlation(t.centres - t.origin, LX, LY, 5 * R_S * 2, bins=100)
    assert np.all(g[r < 2 * R_S * 0.999] == 0.0)  # no pair inside the minimum distance
    assert r[np.argmax(g)] < 2 * R_S * 1.06 and g.max() > 3.0


def test_sparse_plane_stays_random_sequential_addition_with_its_store_key():
    s = Scenario(geometry="plane", coverage=0.45, phi=2.0, tile_length=LX, tile_width=LY)
    rsa = Scenario(geometry="plane", coverage=0.45, phi=2.0, tile_length=LX, tile_width=LY,
                   packing="rsa")
    dense = Scenario(geometry="plane", coverage=0.45, phi=2.0, tile_length=LX, tile_width=LY,
                     packing="dense")
    assert "packing" not in s.trajectory_dict()  # the key of a plane made before 'dense'
    assert s.trajectory_dict() == rsa.trajectory_dict()
    assert dense.trajectory_dict() == dict(s.trajectory_dict(), packing="dense")
    ref = disordered_tile(0.45, R_S, 2 * R_S, LX, LY, 0)
    assert np.array_equal(build_tile(s).centres, ref.centres)
    assert build_tile(s).packing == "rsa"
    assert not np.array_equal(build_tile(dense).centres[:20], ref.centres[:20])
    assert "packing" not in Scenario(geometry="plane").trajectory_dict()


@pytest.mark.parametrize("kw, name", [
    (dict(coverage=0.9, packing="dense"), "coverage"),
    (dict(coverage=DENSE_MAX / 1.1**2 + 1e-3, packing="dense", epsilon=0.1), "coverage"),
    (dict(coverage=0.6, packing="rsa"), "coverage"),
    (dict(coverage=0.9), "coverage"),
    (dict(packing="dense"), "packing"),
    (dict(lattice="square", packing="rsa"), "packing"),
    (dict(coverage=0.5, packing="hex"), "packing"),
])
def test_bad_dense_plane_input_is_one_line_naming_the_parameter(kw, name):
    with pytest.raises(ParameterError) as e:
        Scenario(geometry="plane", **kw)
    msg = str(e.value)
    assert f"'{name}' parameter of Scenario" in msg and "\n" not in msg
    if name == "coverage" and kw.get("packing") == "rsa":
        assert "packing 'dense' reaches 0.85" in msg  # where the user can go instead
    with pytest.raises(ParameterError, match="'packing' parameter"):
        Scenario(packing="dense")  # a plane field on the line


def test_dense_plane_too_narrow_for_its_relaxation_is_refused():
    with pytest.raises(ParameterError, match="'tile_width' parameter of Scenario"):
        dense_tile(0.5, R_S, 2 * R_S, LX, 0.025, seed=0)


def test_cli_runs_on_a_dense_plane_and_reports_its_coverage(capsys):
    argv = ["run", "--geometry", "plane", "--coverage", "0.8", "--packing", "dense",
            "--tile-length", str(LX), "--tile-width", str(LY), "--phi", "3",
            "--sin-theta", "0.1", "--line-balls", "20", "--integrator", "hybrid",
            "--no-progress", "--json"]
    assert cli.main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    n = round(0.8 * LX * LY / (math.pi * R_S**2))
    assert d["plane"]["coverage"] == pytest.approx(n * math.pi * R_S**2 / (LX * LY), rel=1e-12)
    assert d["plane"]["packing"] == "dense" and 0.35 < d["plane"]["psi6"] < 1.0
    assert d["scenario"]["packing"] == "dense"
    # the Python API's run reports the same plane
    s = Scenario(geometry="plane", coverage=0.8, packing="dense", tile_length=LX,
                 tile_width=LY, phi=3.0, sin_theta=0.1, line_balls=20, integrator="hybrid")
    run = simulate(s, progress=False)
    assert run.record.extra["coverage"] == d["plane"]["coverage"]
    assert run.record.extra["psi6"] == pytest.approx(d["plane"]["psi6"], rel=1e-12)
    # bad input: one line, exit 2
    assert cli.main(argv[:4] + ["0.9"] + argv[5:]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'coverage' parameter" in err
    # a lattice reports its coverage too, and no packing
    assert cli.main(["run", "--geometry", "plane", "--lattice", "square", "--phi", "2",
                     "--sin-theta", "0.06", "--line-balls", "20", "--no-progress",
                     "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["plane"] == {"coverage": pytest.approx(math.pi / 4)}


def test_a_sweep_takes_several_seeds_of_a_disordered_plane():
    """The seed draws the spheres of a disordered plane, so a seed axis is several planes
    (it is refused only where it changes nothing: a regular line, a lattice)."""
    from bumpyline.sweep import build_grid

    base = Scenario(geometry="plane", coverage=0.8, packing="dense", tile_length=LX,
                    tile_width=LY, phi=3.0)
    grid = build_grid(base, {"seed": [0, 1, 2], "sin_theta": [0.05, 0.06]})
    keys = {repr(s.trajectory_dict()) for s in grid.scenarios}
    assert len(grid.scenarios) == 6 and len(keys) == 6
    with pytest.raises(ParameterError, match="The axis 'seed' changes nothing"):
        build_grid(Scenario(geometry="plane", lattice="square", phi=2.0), {"seed": [0, 1]})
    with pytest.raises(ParameterError, match="The axis 'seed' changes nothing"):
        build_grid(Scenario(), {"seed": [0, 1]})


def test_cli_run_over_several_seeds_shows_their_spread(capsys):
    argv = ["run", "--geometry", "plane", "--coverage", "0.8", "--packing", "dense",
            "--tile-length", str(LX), "--tile-width", "0.25", "--phi", "3", "--sin-theta",
            "0.06", "--line-balls", "40", "--integrator", "hybrid", "--no-progress"]
    assert cli.main(argv + ["--seeds", "0", "1", "2", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [r["scenario"]["seed"] for r in d["runs"]] == [0, 1, 2]
    # each seed is its own plane, and the spread is that of the steady runs' numbers
    assert len({r["plane"]["psi6"] for r in d["runs"]}) == 3
    sp = d["spread"]
    v = [r["mean_velocity_x"] for r in d["runs"] if r["regime"] == "B"]
    assert sp["steady"] == [r["scenario"]["seed"] for r in d["runs"] if r["regime"] == "B"]
    assert sp["mean_velocity_x"]["n"] == len(v) >= 2
    assert sp["mean_velocity_x"]["mean"] == pytest.approx(np.mean(v), rel=1e-12)
    assert sp["mean_velocity_x"]["std"] == pytest.approx(np.std(v, ddof=1), rel=1e-9)
    # one seed's run is the run of that seed alone
    assert cli.main(argv + ["--seed", "1", "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert one["mean_velocity_x"] == d["runs"][1]["mean_velocity_x"]
    assert cli.main(argv + ["--seeds", "0", "1"]) == 0
    assert "between the seeds" in capsys.readouterr().out
    # where a seed changes nothing, or a single run's output is asked for: one line, exit 2
    for bad in (["run", "--seeds", "0", "1"], argv + ["--seeds", "0", "0"],
                argv + ["--seeds", "0", "1", "--plot", "x.png"]):
        assert cli.main(bad) == 2
        assert capsys.readouterr().err.count("\n") == 1


def test_a_sweep_over_seeds_of_a_dense_plane_gives_the_plane_made_per_seed(tmp_path):
    from bumpyline.store import Store
    from bumpyline.sweep import export, sweep

    base = Scenario(geometry="plane", coverage=0.8, packing="dense", tile_length=LX,
                    tile_width=0.25, phi=3.0, sin_theta=0.06, line_balls=60,
                    integrator="hybrid")  # a v̄ needs 20 line balls after the transient
    with Store(str(tmp_path / "s.sqlite")) as store:
        ds = sweep(base, {"seed": [0, 1, 2]}, store=store, workers=1, progress=False)
        assert export(store, csv=str(tmp_path / "runs.csv")) == 3
    assert list(ds["seed"].values) == [0, 1, 2]
    psi = ds["plane_psi6"].values
    assert len(set(psi.tolist())) == 3 and np.all((psi > 0.35) & (psi < 1))
    assert np.allclose(ds["plane_coverage"].values, 0.8, atol=1e-3)
    assert ds.attrs["coverage"] == 0.8 and ds.attrs["packing"] == "dense"
    # the spread between the planes, as a sweep gives it
    assert np.isfinite(float(ds["mean_velocity_x"].std("seed")))


def test_kernel_contact_search_finds_every_sphere_of_a_dense_plane():
    """The 3D kernel's gather on a dense tile (up to two centres a cell) against brute force."""
    from test_plane import assert_gather_matches_brute_force

    s = Scenario(geometry="plane", coverage=0.8, packing="dense", tile_length=LX,
                 tile_width=0.25, phi=3.0)
    tile = build_tile(s)
    assert np.bincount(np.diff(tile.cell_start)).size > 2  # cells holding two spheres
    assert_gather_matches_brute_force(s, tile, reach=1.0, seed=12)


def test_a_coverage_beyond_random_sequential_addition_makes_the_dense_plane():
    """packing=None is "rsa" up to the coverage RSA reaches and "dense" beyond it, so that
    `--coverage 0.8` alone runs on a dense plane; an explicit "rsa" there is refused."""
    auto = Scenario(geometry="plane", coverage=0.8, phi=3.0, tile_length=LX, tile_width=LY)
    dense = Scenario(geometry="plane", coverage=0.8, phi=3.0, tile_length=LX, tile_width=LY,
                     packing="dense")
    assert auto.plane_packing == "dense" and auto.trajectory_dict() == dense.trajectory_dict()
    edge = COVERAGE_MAX_FRACTION * RSA_JAMMING
    assert Scenario(geometry="plane", coverage=edge, phi=3.0).plane_packing == "rsa"
    assert Scenario(geometry="plane", coverage=edge * 1.001, phi=3.0).plane_packing == "dense"
    with pytest.raises(ParameterError, match="packing 'rsa'"):
        Scenario(geometry="plane", coverage=0.8, packing="rsa")
    with pytest.raises(ParameterError, match="packing 'dense'"):
        Scenario(geometry="plane", coverage=0.9)
