"""An independent engine agrees with ours: LAMMPS (pair gran/hooke, frozen line balls).

Skipped where LAMMPS is not installed, except in CI (the environment variable CI=true, which
`.ci/run` sets): there the cross-check must run, and a missing LAMMPS fails the suite.  The
mapping of the paper's force law onto gran/hooke is derived in docs/lammps.md.
"""

import os
import sys

import pytest

from bumpyline import Scenario, simulate

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks", "lammps"))
import lammps_ref  # noqa: E402

try:
    lammps_ref.find_lammps()
    HAVE_LAMMPS = True
except Exception:  # noqa: BLE001
    HAVE_LAMMPS = False

IN_CI = os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")

pytestmark = pytest.mark.skipif(not HAVE_LAMMPS and not IN_CI,
                                reason="LAMMPS (Debian package lammps) is not installed; "
                                "`.ci/run` installs it (and in CI its absence is a failure)")


def test_lammps_is_there_in_ci():
    if not IN_CI:
        pytest.skip("checked only in CI (CI=true)")
    assert HAVE_LAMMPS, "CI=true but LAMMPS (lmp) is not installed: the cross-check cannot run"


def test_lammps_restitution_matches_e_n():
    # LAMMPS's velocity Verlet is first-order with damping: converged at dt = t_c/400
    res = lammps_ref.restitution_test(e_n=0.7, dt_factor=400)
    assert res["measured"] == pytest.approx(0.7, abs=1e-3)


@pytest.mark.parametrize("phi,sin_theta", [(2.0, 0.06), (2.25, 0.08)])
def test_mean_velocity_agrees_with_lammps(phi, sin_theta):
    n_line = 120
    ref = lammps_ref.run_lammps(phi=phi, sin_theta=sin_theta, n_line=n_line, transient_balls=20)
    # LAMMPS halts 5 balls before the end of its line; average over the same stretch
    ours = [simulate(Scenario(phi=phi, sin_theta=sin_theta, line_balls=n_line - 5,
                              integrator=integ))
            for integ in ("gear", "hybrid")]
    for run in ours:
        assert run.regime == "B"
        assert run.mean_velocity == pytest.approx(ref["mean_velocity"], rel=0.02)
