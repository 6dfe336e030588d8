"""The wheel: it builds, holds the package and nothing else, declares the core dependencies and
the documented extras, and installs and runs in a fresh virtual environment."""

from __future__ import annotations

import email
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXTRAS = {"dask", "mp4", "docs", "test"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    # --no-isolation: the build backend (setuptools) of this interpreter, no download
    subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir",
                    str(out), str(ROOT)], check=True, capture_output=True, text=True)
    (whl,) = out.glob("bumpyline-*.whl")
    return whl


def test_the_wheel_holds_the_package_and_declares_its_dependencies(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        meta = email.message_from_bytes(z.read(next(n for n in names
                                                    if n.endswith(".dist-info/METADATA"))))
    assert "bumpyline/_kernel.py" in names and "bumpyline/figures/fig02_velocity_vs_inclination.py" \
        in names
    assert not [n for n in names if "__pycache__" in n or n.endswith((".nbi", ".nbc"))]
    assert not [n for n in names if n.startswith(("tests/", "benchmarks/", "docs/"))]
    requires = meta.get_all("Requires-Dist")
    core = {r.split(">")[0].split("=")[0].split("[")[0].split(";")[0].strip()
            for r in requires if "extra ==" not in r}
    assert {"numpy", "numba", "scipy", "matplotlib", "xarray"} <= core
    assert "distributed" not in core  # the dask extra
    assert EXTRAS <= set(meta.get_all("Provides-Extra"))
    assert meta["Requires-Python"].startswith(">=3.11")


def test_the_wheel_installs_and_runs_in_a_fresh_environment(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    # the dependencies come from this interpreter's site-packages (no download); bumpyline
    # itself only from the wheel, which the venv's own site-packages put first
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    # this interpreter's pip installs into the venv (pip --python: no pip bootstrap there)
    # --ignore-installed: the same version installed outside the venv (visible through the
    # system site-packages) must not count as already installed
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                    "--no-deps", "--no-index", "--ignore-installed", str(wheel)], check=True,
                   capture_output=True, text=True)
    where = subprocess.run([str(py), "-c", "import bumpyline; print(bumpyline.__file__)"],
                           check=True, capture_output=True, text=True, cwd=tmp_path)
    assert str(env_dir) in where.stdout, where.stdout
    theory = subprocess.run([str(env_dir / "bin" / "bumpyline"), "theory", "--phi", "2.25",
                             "--sin-theta", "0.08", "--json"], capture_output=True, text=True,
                            cwd=tmp_path)
    assert theory.returncode == 0, theory.stderr
    assert '"gamma_max"' in theory.stdout or "gamma" in theory.stdout
