"""Outputs opened by the programs that read them, not only by our own readers.

- the extended-XYZ trajectory of ``bumpyline run --trajectory``: OVITO's Python module and ASE
  read every frame, with the run's particles, radii, positions, velocities and times;
- an MP4 of ``bumpyline animate``: written through the ffmpeg of imageio-ffmpeg, decoded back
  with imageio, frame count and size checked;
- the report of ``bumpyline reproduce``: headless Chromium (Debian's ``chromium``, driven by
  Playwright) loads report.html from disk with the network off; every image decodes, nothing
  is logged as an error, and a screenshot of the first screen is kept beside the report in the
  test's temporary folder;
- ``bumpyline export --netcdf``: xarray's netCDF4 engine and ``ncdump -h`` (Debian's
  ``netcdf-bin``) read the dimension, the variables, their units and the file's attributes
  that docs/sweeps.md documents.

Outside CI a program or module that is absent skips its test with the reason; in CI
(``CI=true``) it fails instead.  ``pip install ".[test]"`` installs the Python modules, and
.ci/run installs ``chromium`` and ``netcdf-bin``.
"""

import importlib
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from bumpyline import MODEL_VERSION, Scenario, __version__, cli, simulate

CI = os.environ.get("CI") == "true"


def _missing(msg: str):
    if CI:
        pytest.fail(msg + " (CI must have it)")
    pytest.skip(msg)


def need(module: str, why: str):
    """Import `module`, or skip (fail in CI) saying what is missing."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        _missing(f"{why} needs the Python module {module} ({exc}); pip install '.[test]'")


def need_program(name: str, why: str, package: str) -> str:
    path = shutil.which(name)
    if path is None:
        _missing(f"{why} needs {name} on PATH (Debian: apt-get install {package})")
    return path


# ---------------------------------------------------------------------- extended XYZ
XYZ_SCENARIO = Scenario(phi=2.25, sin_theta=0.08, integrator="hybrid", line_balls=5, window=2000)
XYZ_ARGS = ["--phi", "2.25", "--sin-theta", "0.08", "--integrator", "hybrid", "--line-balls", "5",
            "--window", "2000"]


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    """(path, run): the file written by `bumpyline run --trajectory` and the same run from the
    library (runs are deterministic, so its windows are the file's frames)."""
    path = tmp_path_factory.mktemp("xyz") / "run.xyz"
    assert cli.main(["run", *XYZ_ARGS, "--trajectory", str(path), "--no-progress"]) == 0
    run = simulate(XYZ_SCENARIO, progress=False)
    assert len(run.windows) > 5
    return path, run


def _line_balls_passed(run):
    """Every line ball the ball could touch at a frame: |x_k - x| <= R + r."""
    s = run.scenario
    near = np.abs(run.line_x[:, None] - run.windows["x"][None, :]) <= s.R + s.r
    return run.line_x[near.any(axis=1)]


def test_ovito_reads_every_frame_of_the_trajectory(trajectory):
    need("ovito", "reading the trajectory in OVITO")
    from ovito.io import import_file

    path, run = trajectory
    s, w = run.scenario, run.windows
    pipeline = import_file(str(path))
    assert pipeline.num_frames == len(w)
    counts = set()
    for i in range(pipeline.num_frames):
        data = pipeline.compute(i)
        p = data.particles
        counts.add(p.count)
        types = p["Particle Type"]
        names = {t.id: t.name for t in types.types}
        kind = np.array([names[t] for t in types[...]])
        ball, line = kind == "B", kind == "L"
        assert ball.sum() == 1 and line.sum() == p.count - 1
        pos, radius = np.asarray(p["Position"]), np.asarray(p["Radius"])
        np.testing.assert_allclose(pos[ball][0], [w["x"][i], w["y"][i], 0.0], rtol=1e-8,
                                   atol=1e-14)
        assert radius[ball][0] == pytest.approx(s.R, rel=1e-6)
        np.testing.assert_allclose(radius[line], s.r, rtol=1e-6)
        np.testing.assert_allclose(pos[line][:, 1:], 0.0)
        xs = np.sort(pos[line][:, 0])
        np.testing.assert_allclose(xs, run.line_x[np.searchsorted(run.line_x, xs - 1e-9)],
                                   rtol=1e-9)                        # real line balls
        assert set(np.round(_line_balls_passed(run), 9)) <= set(np.round(xs, 9))
        np.testing.assert_allclose(np.asarray(p["Velocity"])[ball][0],
                                   [w["vx"][i], w["vy"][i], 0.0], rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(np.asarray(p["Angular Velocity"])[ball][0],
                                   [0.0, 0.0, w["omega"][i]], rtol=1e-8, atol=1e-12)
        q = np.asarray(p["Orientation"])[ball][0]                  # x y z w, about z
        assert np.linalg.norm(q) == pytest.approx(1.0) and q[0] == 0 and q[1] == 0
        assert data.attributes["Time"] == pytest.approx(w["t"][i], rel=1e-8)
    assert len(counts) == 1                                        # the same particles


PLANE_ARGS = ["--geometry", "plane", "--lattice", "triangular", "--phi", "2.25", "--sin-theta",
              "0.08", "--integrator", "hybrid", "--line-balls", "8", "--window", "2000",
              "--omega0", "1", "-2", "3"]
PLANE_SCENARIO = Scenario(geometry="plane", lattice="triangular", phi=2.25, sin_theta=0.08,
                          integrator="hybrid", line_balls=8, window=2000,
                          omega0=(1.0, -2.0, 3.0))


@pytest.fixture(scope="module")
def plane_trajectory(tmp_path_factory):
    """(path, run) of `bumpyline run --geometry plane --trajectory` and the same run."""
    path = tmp_path_factory.mktemp("xyz3d") / "plane.xyz"
    assert cli.main(["run", *PLANE_ARGS, "--trajectory", str(path), "--no-progress"]) == 0
    run = simulate(PLANE_SCENARIO, progress=False)
    assert len(run.windows) > 5
    return path, run


def test_ovito_reads_every_frame_of_the_plane_trajectory(plane_trajectory):
    need("ovito", "reading the 3D trajectory in OVITO")
    from ovito.io import import_file

    from bumpyline.animate import orientations
    from bumpyline.plane import build_tile

    path, run = plane_trajectory
    s, w = run.scenario, run.windows
    # every plane sphere the ball touched, by the impact table
    touched = {(round(x, 9), round(y, 9)) for x, y in
               zip(run.record.impacts["cx"], run.record.impacts["cy"])}
    tile = build_tile(s)
    quats = orientations(w)
    pipeline = import_file(str(path))
    assert pipeline.num_frames == len(w)
    counts = set()
    for i in range(pipeline.num_frames):
        data = pipeline.compute(i)
        p = data.particles
        counts.add(p.count)
        types = p["Particle Type"]
        names = {t.id: t.name for t in types.types}
        kind = np.array([names[t] for t in types[...]])
        ball, plane = kind == "B", kind == "P"
        assert ball.sum() == 1 and plane.sum() == p.count - 1
        pos, radius = np.asarray(p["Position"]), np.asarray(p["Radius"])
        np.testing.assert_allclose(pos[ball][0], [w["x"][i], w["y"][i], w["z"][i]], rtol=1e-8,
                                   atol=1e-14)
        assert radius[ball][0] == pytest.approx(s.R, rel=1e-6)
        np.testing.assert_allclose(radius[plane], s.r, rtol=1e-6)
        np.testing.assert_allclose(pos[plane][:, 2], 0.0)
        if i == 0:   # real spheres of the plane, and every one the ball hit among them
            for c in pos[plane][:, :2]:
                assert len(tile.spheres_near(c[0], c[1], 1e-9)) == 1
            shown = {(round(x, 9), round(y, 9)) for x, y in pos[plane][:, :2]}
            assert touched <= shown
        np.testing.assert_allclose(np.asarray(p["Velocity"])[ball][0],
                                   [w["vx"][i], w["vy"][i], w["vz"][i]], rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(np.asarray(p["Angular Velocity"])[ball][0],
                                   [w["omega_x"][i], w["omega_y"][i], w["omega_z"][i]],
                                   rtol=1e-8, atol=1e-12)
        q = np.asarray(p["Orientation"])[ball][0]                  # x y z w
        assert np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(q, quats[i], atol=2e-9)
        assert data.attributes["Time"] == pytest.approx(w["t"][i], rel=1e-8)
    assert len(counts) == 1
    # the ball has turned about a tilted axis: the orientation is a 3D one
    assert np.abs(quats[-1][:2]).max() > 0.05


def test_ase_reads_every_frame_of_the_trajectory(trajectory):
    need("ase", "reading the trajectory in ASE")
    import ase.io

    path, run = trajectory
    s, w = run.scenario, run.windows
    frames = ase.io.read(str(path), index=":", format="extxyz")
    assert len(frames) == len(w)
    assert len({len(f) for f in frames}) == 1
    for i, atoms in enumerate(frames):
        kind = atoms.arrays["type"]
        ball = kind == "B"
        assert ball.sum() == 1 and (kind == "L").sum() == len(atoms) - 1
        np.testing.assert_allclose(atoms.positions[ball][0], [w["x"][i], w["y"][i], 0.0],
                                   rtol=1e-8, atol=1e-14)
        assert atoms.arrays["radius"][ball][0] == pytest.approx(s.R, rel=1e-6)
        np.testing.assert_allclose(atoms.arrays["omega"][ball][0][2], w["omega"][i], rtol=1e-8)
        assert atoms.info["Time"] == pytest.approx(w["t"][i], rel=1e-8)
        assert not atoms.pbc.any()


# ---------------------------------------------------------------------- MP4
def test_animate_writes_an_mp4_that_decodes(tmp_path, capsys):
    need("imageio_ffmpeg", "writing MP4")
    iio = need("imageio.v3", "decoding the MP4")
    from bumpyline.animate import ffmpeg_exe

    assert ffmpeg_exe() is not None
    out = tmp_path / "ball.mp4"
    rc = cli.main(["animate", "--phi", "2.25", "--sin-theta", "0.08", "--line-balls", "6",
                   "--slow", "4", "--max-frames", "20", "--out", str(out), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    n = int(re.match(r"(\d+) frames at 25 fps", printed).group(1))
    assert n == 20
    frames = iio.imread(out, plugin="pyav") if importlib.util.find_spec("av") else \
        iio.imread(out, plugin="FFMPEG")
    assert frames.shape == (n, 320, 640, 3)        # 6.4 x 3.2 in at 100 dpi
    meta = iio.immeta(out, plugin="FFMPEG")
    assert meta["fps"] == pytest.approx(25.0)
    assert meta["codec"] == "h264"
    assert frames.std() > 10                         # not blank
    assert np.abs(frames[0].astype(int) - frames[-1]).mean() > 0.5   # the scene moves


# ---------------------------------------------------------------------- the report
@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A real report.html: `bumpyline reproduce --quick --only 5` (one figure, a few s)."""
    out = tmp_path_factory.mktemp("report")
    assert cli.main(["reproduce", "--quick", "--only", "5", "--out", str(out), "--workers", "1",
                     "--no-progress"]) == 0
    return out / "report.html"


CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync"]


def test_report_renders_in_chromium_offline(report, tmp_path):
    sync_api = need("playwright.sync_api", "opening the report in Chromium")
    chromium = need_program("chromium", "opening the report in Chromium", "chromium")
    html = report.read_text()
    n_img = html.count("<img")
    assert n_img >= 1
    console, errors, outside = [], [], []
    with sync_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=chromium, headless=True,
            args=CHROMIUM_FLAGS, offline=True, viewport={"width": 1280, "height": 800})
        try:
            def route(r):                         # nothing but the file itself may load
                if r.request.url.startswith(("file:", "data:")):
                    r.continue_()
                else:
                    outside.append(r.request.url)
                    r.abort()

            context.route("**/*", route)
            page = context.new_page()
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(report.as_uri(), wait_until="load")
            images = page.evaluate("Array.from(document.images).map(i => "
                                   "[i.complete, i.naturalWidth, i.naturalHeight])")
            title = page.title()
            page.screenshot(path=str(report.parent / "report_first_screen.png"))
        finally:
            context.close()
    assert len(images) == n_img
    assert all(c and w > 0 and h > 0 for c, w, h in images), images
    assert not errors and not [m for m in console if m[0] == "error"], (errors, console)
    assert not outside, f"the report asked for {outside}"
    assert "bumpyline" in title.lower()
    from PIL import Image

    with Image.open(report.parent / "report_first_screen.png") as shot:
        assert shot.size == (1280, 800)
        lo, hi = shot.convert("L").getextrema()
        assert hi - lo > 100                      # text on a page, not a blank screen


# ---------------------------------------------------------------------- netCDF
@pytest.fixture(scope="module")
def netcdf(tmp_path_factory):
    """(path, store path): `bumpyline sweep` of four short runs, `bumpyline export --netcdf`."""
    d = tmp_path_factory.mktemp("netcdf")
    (d / "grid.toml").write_text('[base]\nintegrator = "hybrid"\nline_balls = 30\n'
                                 '[axes]\nphi = [2.0, 3.0]\nsin_theta = [0.06, 0.08]\n')
    db, nc = d / "runs.db", d / "runs.nc"
    assert cli.main(["sweep", str(d / "grid.toml"), "--store", str(db), "--workers", "1",
                     "--no-progress"]) == 0
    assert cli.main(["export", "--store", str(db), "--netcdf", str(nc)]) == 0
    return nc, db


def _expected(db):
    from bumpyline.store import Store
    from bumpyline.sweep import UNITS, export_rows

    with Store(str(db), readonly=True) as store:
        columns, rows = export_rows(store)
    units = {c: ("J" if c.startswith("energy_") else UNITS[c]) for c in columns
             if c in UNITS or c.startswith("energy_")}
    return columns, rows, units


def test_netcdf_export_opens_in_xarray_with_netcdf4(netcdf):
    need("netCDF4", "reading the netCDF export with the netCDF4 engine")
    import xarray as xr

    nc, db = netcdf
    columns, rows, units = _expected(db)
    with xr.open_dataset(nc, engine="netcdf4") as ds:
        assert dict(ds.sizes) == {"run": 4}
        assert set(ds.data_vars) == set(columns)
        assert set(Scenario.field_names()) <= set(ds.data_vars)
        for name, unit in units.items():
            assert ds[name].attrs.get("units") == unit, name
        assert ds.attrs["bumpyline_version"] == __version__
        assert ds.attrs["model_version"] == MODEL_VERSION
        assert ds.attrs["store"] == str(db)
        by_key = {str(k): i for i, k in enumerate(ds["key"].values)}
        for row in rows:
            i = by_key[row["key"]]
            for c in columns:
                want, got = row.get(c), ds[c].values[i]
                if want is None or (isinstance(want, float) and math.isnan(want)):
                    assert np.isnan(got), c               # None becomes NaN
                elif isinstance(want, str):
                    assert str(got) == want, c
                elif isinstance(want, bool):
                    assert bool(got) == want, c
                else:
                    assert got == pytest.approx(want, rel=1e-15), c
        assert ds["steps"].dtype == np.int32           # 64-bit integers become 32-bit


def test_netcdf_export_header_in_ncdump(netcdf):
    ncdump = need_program("ncdump", "reading the netCDF export with ncdump", "netcdf-bin")
    nc, db = netcdf
    columns, rows, units = _expected(db)
    header = subprocess.run([ncdump, "-h", str(nc)], capture_output=True, text=True,
                            check=True).stdout
    assert re.search(r"dimensions:\s+run = 4 ;", header)
    numbers = set(re.findall(r"^\s+(?:double|int|byte|short) (\w+)\(run\) ;", header, re.M))
    strings = set(re.findall(r"^\s+char (\w+)\(run, \w+\) ;", header, re.M))  # netCDF-3 text
    text = {c for c in columns if any(isinstance(r.get(c), str) for r in rows)}
    assert {"regime", "key", "integrator"} <= text
    assert strings == text and numbers == set(columns) - text
    for name, unit in units.items():
        assert f'{name}:units = "{unit}" ;' in header, name
    assert f':model_version = "{MODEL_VERSION}" ;' in header
    assert f':bumpyline_version = "{__version__}" ;' in header
