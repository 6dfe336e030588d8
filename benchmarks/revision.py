"""The engine of another git revision, importable beside the current one.

    engine = load_engine("6fc2026")          # that revision's engine.py, _kernel.py, scenario.py
    old = engine.Scenario(**fields)          # that revision's Scenario
    run = engine.simulate(old, progress=False)

`git show REV:src/bumpyline/{_kernel,engine,scenario}.py` is written into a private package
`bumpyline_rev_<sha>` under ~/.cache/bumpyline/revisions (written once, so numba's cache of
the compiled kernel stays valid between runs), which is put on sys.path and imported.  The
old engine is driven with its own packing and its own Scenario: `old_scenario` converts a
current Scenario (or a dict of fields) into it, keeping only the fields that revision knows.
Used by benchmarks/bench_kernel.py (side-by-side timings) and
benchmarks/make_kernel_reference.py (the fixed-scenario reference of tests/test_kernel.py).
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FILES = ("_kernel.py", "engine.py", "scenario.py")


def resolve(rev: str) -> str:
    """The full commit hash of `rev` in this repository."""
    out = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--verify", f"{rev}^{{commit}}"],
                         check=True, capture_output=True, text=True)
    return out.stdout.strip()


def kernel_files(sha: str) -> tuple[str, ...]:
    """The compiled kernel's modules (src/bumpyline/_kernel*.py) at commit `sha`."""
    out = subprocess.run(["git", "-C", str(REPO), "ls-tree", "--name-only", sha,
                          "src/bumpyline/"], check=True, capture_output=True, text=True).stdout
    return tuple(sorted(Path(f).name for f in out.split()
                        if Path(f).name.startswith("_kernel") and f.endswith(".py")))


def package_files(sha: str) -> tuple[str, ...]:
    """Every module of the package at commit `sha` (paths under src/bumpyline/): the engine
    imports its siblings (the driver, the analysis, the codec, ...) relative to the package, so
    a private copy needs them all."""
    out = subprocess.run(["git", "-C", str(REPO), "ls-tree", "-r", "--name-only", sha,
                          "src/bumpyline/"], check=True, capture_output=True, text=True).stdout
    return tuple(sorted(str(Path(f).relative_to("src/bumpyline")) for f in out.split()
                        if f.endswith(".py")))


def load_engine(rev: str):
    """Import the engine module of git revision `rev` (a private copy of its package)."""
    sha = resolve(rev)
    name = f"bumpyline_rev_{sha[:12]}"
    if name + ".engine" in sys.modules:
        return sys.modules[name + ".engine"]
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    root = cache / "bumpyline" / "revisions"
    pkg = root / name
    pkg.mkdir(parents=True, exist_ok=True)
    for fname in sorted(set(FILES) | set(kernel_files(sha)) | set(package_files(sha))):
        text = subprocess.run(["git", "-C", str(REPO), "show", f"{sha}:src/bumpyline/{fname}"],
                              check=True, capture_output=True, text=True).stdout
        path = pkg / fname
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:  # keep the mtime numba's cache keys on
            path.write_text(text)
    init = pkg / "__init__.py"
    if not init.exists():
        init.write_text(f'"""bumpyline\'s engine at {sha}, for comparisons."""\n')
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    engine = importlib.import_module(name + ".engine")
    engine.REVISION = sha
    return engine


def old_scenario(engine, scenario_or_fields):
    """The revision's Scenario with the same fields (those that revision does not know dropped)."""
    fields = (scenario_or_fields if isinstance(scenario_or_fields, dict)
              else scenario_or_fields.to_dict())
    known = {f.name for f in dataclasses.fields(engine.Scenario)}
    return engine.Scenario(**{k: v for k, v in fields.items() if k in known})
