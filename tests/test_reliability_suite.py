"""The reliability tests run where users run them: every test dependency is in the ``[test]``
extra, a missing optional package skips only the tests that need it, and CI (``.ci/run``)
fails when a test module is skipped whole instead of passing with nothing run."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _pytest(args, *, cwd, env_extra=None):
    env = {**os.environ, **(env_extra or {})}
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (env_extra or {}).get("PYTHONPATH", "").split(os.pathsep)
        + [str(ROOT / "src")] if p)
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_every_package_the_tests_import_is_in_the_test_extra():
    extra = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]["test"]
    names = {d.split(">")[0].split("=")[0].split("[")[0].strip().lower() for d in extra}
    for needed in ("hypothesis", "mpmath", "pytest"):
        assert needed in names, f"{needed} is not in the [test] extra"


def test_the_reliability_tests_run_without_hypothesis(tmp_path):
    """With hypothesis not importable, only the fuzz tests are skipped: the other tests of
    tests/test_reliability.py are collected and would run."""
    blocked = tmp_path / "blocked"
    (blocked / "hypothesis").mkdir(parents=True)
    (blocked / "hypothesis" / "__init__.py").write_text(
        "raise ImportError('hypothesis is blocked for this test')\n")
    got = _pytest(["-p", "no:hypothesispytest", "--collect-only", "-q",
                   "tests/test_reliability.py"], cwd=ROOT,
                  env_extra={"PYTHONPATH": str(blocked)})
    collected = [line for line in got.stdout.splitlines() if "::" in line]
    assert got.returncode == 0, got.stdout + got.stderr
    assert len(collected) >= 30, got.stdout + got.stderr


def _mini_suite(tmp_path: Path) -> Path:
    """A test directory with the project's conftest and a module skipped whole."""
    d = tmp_path / "suite"
    d.mkdir()
    (d / "conftest.py").write_text((ROOT / "tests" / "conftest.py").read_text())
    (d / "test_whole.py").write_text(
        "import pytest\npytest.importorskip('no_such_package_bumpyline')\n\n"
        "def test_a():\n    pass\n")
    (d / "test_each.py").write_text(
        "import pytest\n\n@pytest.mark.skip(reason='nothing')\ndef test_a():\n    pass\n\n"
        "@pytest.mark.skip(reason='nothing')\ndef test_b():\n    pass\n")
    (d / "test_some.py").write_text(
        "import pytest\n\ndef test_a():\n    pass\n\n"
        "@pytest.mark.skip(reason='nothing')\ndef test_b():\n    pass\n\n"
        "@pytest.mark.slow\ndef test_c():\n    pass\n")
    (d / "test_slow.py").write_text(
        "import pytest\n\n@pytest.mark.slow\ndef test_a():\n    pass\n")
    return d


def test_ci_fails_when_a_test_module_is_skipped_whole(tmp_path):
    d = _mini_suite(tmp_path)
    plain = _pytest(["-q", "."], cwd=d, env_extra={"CI": ""})
    assert plain.returncode == 0, plain.stdout + plain.stderr
    in_ci = _pytest(["-q", "."], cwd=d, env_extra={"CI": "true"})  # on by default in CI
    assert in_ci.returncode != 0, in_ci.stdout + in_ci.stderr
    strict = _pytest(["-q", "--no-skipped-modules", "."], cwd=d)
    assert strict.returncode != 0, strict.stdout + strict.stderr
    text = strict.stdout + strict.stderr
    assert "test_whole.py" in text and "test_each.py" in text, text
    # a module with a test that ran, or whose tests all wait for --runslow, is fine
    assert "skipped whole: test_some.py" not in text, text
    assert "skipped whole: test_slow.py" not in text, text


def test_ci_runs_the_suite_with_the_module_skip_check():
    """.ci/run sets CI=true, which turns the check on, and runs exactly the README's command."""
    text = (ROOT / ".ci" / "run").read_text()
    assert 'export CI="${CI:-true}"' in text
    command = 'pip install ".[test]" && python -m pytest -q'
    assert text.rstrip().splitlines()[-1] == command
    assert command in (ROOT / "README.md").read_text()
