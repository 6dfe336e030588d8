"""An independent engine agrees with the 3D model: LAMMPS (pair gran/hooke, frozen plane).

benchmarks/lammps/lammps_plane.py writes the deck (the mapping of docs/lammps.md, in 3D;
docs/plane.md, "LAMMPS").  Skipped, with the reason, where LAMMPS is not installed; under
CI=true a missing LAMMPS fails instead (`.ci/run` installs Debian's `lammps`).
"""

import math
import os
import statistics
import sys

import pytest

from bumpyline import Scenario, simulate
from bumpyline.analysis import AnalysisSettings

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks", "lammps"))
import lammps_plane  # noqa: E402
import lammps_ref  # noqa: E402

try:
    lammps_ref.find_lammps()
    HAVE_LAMMPS = True
except Exception:  # noqa: BLE001
    HAVE_LAMMPS = False


@pytest.fixture
def lammps():
    if not HAVE_LAMMPS:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("LAMMPS (lmp) is missing, and CI=true requires the 3D cross-check: "
                        ".ci/run installs Debian's lammps")
        pytest.skip("LAMMPS (Debian package lammps) is not installed; .ci/run installs it")
    return lammps_plane


# points of steady, periodic motion: the square lattice's groove, the triangular lattice at
# phi = 3 rolling between its rows, and the same lattice turned by 12 degrees, where the ball
# drifts sideways along a row (LAMMPS turns the slope instead; docs/plane.md, "LAMMPS")
POINTS = [
    (dict(lattice="square", phi=2.0, sin_theta=0.06, line_balls=150), 40),
    (dict(lattice="triangular", phi=3.0, sin_theta=0.03, line_balls=200), 60),
    (dict(lattice="triangular", alpha_deg=12.0, phi=3.0, sin_theta=0.03, line_balls=100), 30),
]


@pytest.mark.parametrize("point, transient", POINTS,
                         ids=["square-groove", "triangular-phi3", "triangular-phi3-alpha12"])
def test_mean_velocity_agrees_with_lammps(lammps, point, transient):
    s = Scenario(geometry="plane", **point)
    kw = {k: v for k, v in point.items() if k != "line_balls"}
    # LAMMPS at its own timestep (lammps_plane.plane_dt_default): an independent
    # discretisation of the same model
    ref = lammps.run_lammps_plane(**kw, spacings=s.line_balls, transient_spacings=transient,
                                  y0=s.launch_y0)
    assert not math.isnan(ref["mean_velocity_x"])
    for integ in ("gear", "hybrid"):
        run = simulate(Scenario(geometry="plane", integrator=integ, **point), progress=False)
        assert run.termination == "line_balls"
        m = run.measure(AnalysisSettings(transient_line_balls=transient))
        assert m.regime == "B"
        # 2 % or two standard errors (batch means) of the two runs, whichever is larger
        tol = max(0.02 * abs(ref["mean_velocity_x"]),
                  2.0 * math.hypot(m.mean_velocity_x_se, ref["mean_velocity_x_se"]))
        assert abs(m.mean_velocity_x - ref["mean_velocity_x"]) < tol, (integ, m, ref)
        # the same lateral state: in the groove (y = a/2), rolling on its row, or drifted
        # sideways by the same amount
        assert run.final["y"] == pytest.approx(ref["final_state"]["y"], abs=2e-4)


# a dense disordered plane (docs/plane.md, "The dense plane"): coverage 0.8 on a small tile,
# which LAMMPS takes as its periodic box, sphere for sphere
DENSE = dict(coverage=0.8, packing="dense", tile_length=0.4, tile_width=0.25, phi=3.0,
             sin_theta=0.06, line_balls=100)


def test_mean_velocity_on_a_dense_plane_agrees_with_lammps(lammps):
    from bumpyline.plane import build_tile

    s = Scenario(geometry="plane", **DENSE)
    tile = build_tile(s)
    plane = {"centres": tile.centres.tolist(), "origin": tile.origin.tolist(),
             "size": [float(tile.t1[0]), float(tile.t2[1])]}
    transient = 20
    ref = lammps.run_lammps_plane(lattice="disordered", plane=plane, phi=s.phi,
                                  sin_theta=s.sin_theta, spacings=s.line_balls,
                                  transient_spacings=transient, y0=s.launch_y0)
    assert ref["natoms"] == tile.n_spheres + 1 and not math.isnan(ref["mean_velocity_x"])
    # on a disordered plane the two engines' trajectories part after a few impacts (their
    # timesteps differ), and a launch's mean velocity depends on the spheres its path meets:
    # the LAMMPS launch is one draw from the distribution of launches, which bumpyline samples
    # with 12 lateral offsets y0 (hybrid; 0.05 s each).  It must lie within 2.5 standard
    # deviations of their mean (docs/plane.md, "LAMMPS").
    v = []
    for y0 in [s.launch_y0] + [-4e-3 + 8e-3 * k / 10 for k in range(11)]:
        run = simulate(Scenario(geometry="plane", integrator="hybrid", y0=y0, **DENSE),
                       progress=False)
        m = run.measure(AnalysisSettings(transient_line_balls=transient))
        if m.regime == "B":
            v.append(m.mean_velocity_x)
    assert len(v) >= 9
    mean, sd = statistics.mean(v), statistics.stdev(v)
    assert abs(ref["mean_velocity_x"] - mean) < 2.5 * sd, (ref["mean_velocity_x"], v)
    # and the Gear integrator's launch is a draw from the same distribution
    run = simulate(Scenario(geometry="plane", integrator="gear", **DENSE), progress=False)
    m = run.measure(AnalysisSettings(transient_line_balls=transient))
    assert m.regime == "B" and abs(m.mean_velocity_x - mean) < 2.5 * sd
