"""The cold compile in parallel: the groups of `bumpyline._kernel_warm` compile exactly what the
loops' own compiles would (so that a loop compiled after them compiles none of them again), the
record's passes they list are those a run calls, and `bumpyline._kernel_pool` hands the jobs to
helper processes and falls back to compiling here when a helper cannot start, fails or dies,
with the same results (docs/architecture.md, "The cold compile").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from bumpyline import Scenario, _kernel, _kernel3d, _kernel_pool, _kernel_warm, simulate


@pytest.fixture(scope="module")
def argtypes():
    """The loops' argument types, by kernel, as a run calls them."""
    simulate(Scenario(integrator="gear", line_balls=2), progress=False)
    simulate(Scenario(integrator="gear", line_balls=2, geometry="plane", lattice="triangular"),
             progress=False)
    return {"2d": _kernel.advance.plain.signatures[0], "3d": _kernel3d.advance.signatures[0]}


def _loops(kind):
    if kind == "3d":
        return [loop for loop, _ in _kernel3d.advance.loops.values()]
    out = []
    for adv in (_kernel.advance, _kernel.advance_section):
        for entry in (adv.plain, adv.short):
            out += [loop for loop, _ in entry.loops.values() if loop not in out]
    return out


def _plain(loop):
    consts = _kernel_warm.loop_variant(loop)[1]
    return not consts.get("section") and not consts.get("short")


LOOPS = [pytest.param(kind, loop.py_func.__name__, id=f"{kind}-{loop.py_func.__name__}",
                      marks=() if _plain(loop) else pytest.mark.slow)
         for kind in ("2d", "3d") for loop in _loops(kind)]


_TYPED = set()


def _type_callees(pieces):
    """Type each of `pieces` the loop's typing gave a signature, for that signature, until no
    piece gets a new one: a callee numba loaded from its cache (with its own callees' code in
    it) leaves them untyped, and a compile of it would type them so."""
    while True:
        todo = [(d, s) for d in pieces for s in d.signatures if (d, s) not in _TYPED]
        if not todo:
            return
        for d, s in todo:
            _TYPED.add((d, s))
            _kernel_warm.typed_only(d.py_func, s)


@pytest.mark.parametrize("kind, name", LOOPS)
def test_the_groups_compile_the_loops_callees_with_the_loops_types(argtypes, kind, name):
    # type the loop (its callees compile, or load from the cache, with the loop's types),
    # then run the groups here: they must add no signature (a second one would be compiled
    # again by the loop after the helpers') and cover only pieces the loop calls
    loop = next(loop for loop in _loops(kind) if loop.py_func.__name__ == name)
    types = argtypes[kind]
    _kernel_warm.typed_only(loop.py_func, types)
    jobs = [j for j in _kernel_warm.plan(*_kernel_warm.loop_variant(loop), types) if not j.after]
    _type_callees({d for j in jobs for d in j.covers})
    assert jobs and all(j.covers for j in jobs)
    names = [j.name for j in jobs]
    assert len(set(names)) == len(names)
    assert all(d in names for j in jobs for d in j.deps)
    before = {d: list(d.signatures) for j in jobs for d in j.covers}
    assert all(before.values()), [d.py_func.__name__ for d, s in before.items() if not s]
    for j in jobs:
        j.run()
    changed = [d.py_func.__name__ for d, sigs in before.items() if d.signatures != sigs]
    assert not changed, f"the groups compile other signatures than the loop of {changed}"


PASSES = """
import json, sys
from bumpyline import Scenario, simulate, _kernel_warm
from bumpyline import _kernel_tables as kt, _kernel as k2
kind = sys.argv[1]
for integ in ("gear", "hybrid"):
    kw = dict(geometry="plane", lattice="triangular") if kind == "3d" else {}
    # the plane's diffusion needs some length of run
    simulate(Scenario(integrator=integ, line_balls=40 if kind == "3d" else 3, **kw),
             progress=False)
ran = sorted([n, str(s)] for n in kt.__all__ + ["elastic_energy"]
             for s in getattr(kt, n, k2.elastic_energy).signatures)
listed = sorted([d.py_func.__name__, str(tuple(s))]
                for _, pairs in _kernel_warm.record_passes(kind) for d, s in pairs)
print(json.dumps([ran, listed]))
"""


@pytest.mark.parametrize("kind", ["2d", "3d"])
def test_the_record_passes_are_those_a_run_calls_with_its_types(kind):
    # in a fresh process (the suite's own calls give them other types): a run's calls of the
    # record's passes, on the line or the plane, are exactly the listed ones
    env = {**os.environ, _kernel_pool.ENV: "1"}
    out = subprocess.run([sys.executable, "-c", PASSES, kind], capture_output=True, text=True,
                         env=env, check=True)
    ran, listed = json.loads(out.stdout.strip().splitlines()[-1])
    assert ran == listed


# ---------------------------------------------------------------------- the pool's machinery
PLANNER = """
import os, time
from typing import NamedTuple

SOURCE = __file__
LOG, MARK, PARENT = {log!r}, {mark!r}, {parent}


class Job(NamedTuple):
    name: str
    deps: tuple
    run: object
    covers: tuple
    after: bool = False


class Cache:  # numba's cache of a dispatcher: the loop's compile looks each callee up in it
    def load_overload(self, sig, target_context):
        return None


class Piece:
    def __init__(self):
        self._cache = Cache()


def loop_variant(loop):
    return ("fake", {{}})


def cached(loop, argtypes):
    return False


def _job(name, how):
    def run():
        start = time.time()
        if os.getpid() != PARENT:  # in a helper
            open(MARK, "a").close()
            if how == "die":
                os._exit(3)
            if how == "fail":
                raise RuntimeError("failed in a helper")
        elif how == "wait":  # here: until a helper has a job
            while not os.path.exists(MARK) and time.time() - start < 60:
                time.sleep(0.02)
        time.sleep(0.2)
        with open(LOG, "a") as f:
            f.write(f"{{name}} {{os.getpid()}} {{start}} {{time.time()}}\\n")
    return run


def plan(kind, consts, argtypes, skip_done=True):
    how = {how!r}
    return [Job("a", (), _job("a", how.get("a")), (Piece(),)),
            Job("b", (), _job("b", how.get("b")), (Piece(),)),
            Job("c", ("a", "b"), _job("c", how.get("c")), (Piece(),)),
            Job("e", (), _job("e", how.get("e")), (Piece(),)),
            Job("d", (), _job("d", how.get("d")), (Piece(),), True)]
"""


class _FakeLoop:
    @staticmethod
    def typeof_pyval(value):
        return value


def _planner(tmp_path, monkeypatch, how=None):
    log, mark = tmp_path / "log.txt", tmp_path / "helper.txt"
    (tmp_path / "fake_planner.py").write_text(
        PLANNER.format(log=str(log), mark=str(mark), parent=os.getpid(), how=how or {}))
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    planner = importlib.import_module("fake_planner")
    importlib.reload(planner)
    monkeypatch.setattr(_kernel_pool, "_PLANNER", planner)
    monkeypatch.setenv(_kernel_pool.ENV, "2")
    return log


def _ran(log):
    rows = [line.split() for line in log.read_text().splitlines()] if log.exists() else []
    assert len({r[0] for r in rows}) == len(rows), "a job ran twice"
    return {name: (int(pid), float(t0), float(t1)) for name, pid, t0, t1 in rows}


def _helper_busy(pool):
    """The loop's callee jobs a helper is compiling."""
    return [j.name for j in pool.jobs if not j.after and pool.state[j.name] == "taken"
            and pool.owner[j.name] == "helper"]


def test_the_jobs_go_to_a_helper_and_here_each_once_after_their_dependencies(tmp_path,
                                                                              monkeypatch):
    log = _planner(tmp_path, monkeypatch, {"a": "wait"})
    with _kernel_pool.compiling(_FakeLoop(), (1, 2)) as pool:
        assert pool is not None and len(pool.procs) == 1
        # the loop's compile: each callee looked up in numba's cache waits for the helper
        # compiling it, then loads; one nobody took is compiled here, where it is met
        for job in pool.jobs:
            if not job.after:
                job.covers[0]._cache.load_overload((), None)
                assert pool.state[job.name] != "todo"
        assert not _helper_busy(pool)
        met = {n for n, o in pool.owner.items() if o == "met"}
    assert all(pool.state[j.name] == "done" for j in pool.jobs if not j.after)
    _kernel_pool.settle()
    ran = _ran(log)
    assert set(ran) | met == {"a", "b", "c", "d", "e"} and not set(ran) & met
    assert any(pid != os.getpid() for pid, _, _ in ran.values()), "no job ran in a helper"
    if "c" in ran:
        assert ran["c"][1] >= max(ran["a"][2], ran["b"][2] if "b" in ran else 0.0)
    assert all(p.returncode is not None for p in pool.procs)
    assert "with 1 helper process" in pool.describe()
    assert all("load_overload" not in vars(j.covers[0]._cache) for j in pool.jobs)


@pytest.mark.parametrize("how", ["die", "fail"])
def test_a_helper_that_dies_or_fails_leaves_its_job_to_this_process(tmp_path, monkeypatch,
                                                                     how):
    # a helper that fails its job (or dies in it): the job is marked failed, the loop's compile
    # then compiles its pieces itself; nothing waits for it and the helper is ended
    log = _planner(tmp_path, monkeypatch, {"a": "wait", "b": how, "c": how, "d": how, "e": how})
    with _kernel_pool.compiling(_FakeLoop(), (1,)) as pool:
        for job in pool.jobs:
            job.covers[0]._cache.load_overload((), None)
        assert not _helper_busy(pool)
    _kernel_pool.settle()
    assert pool.failed and "failed" in pool.describe()
    assert {pid for pid, _, _ in _ran(log).values()} == {os.getpid()}
    assert all(p.returncode is not None for p in pool.procs)


def test_no_helper_when_turned_off_or_when_none_can_start(tmp_path, monkeypatch):
    _planner(tmp_path, monkeypatch)
    monkeypatch.setenv(_kernel_pool.ENV, "1")
    with _kernel_pool.compiling(_FakeLoop(), (1,)) as pool:
        assert pool is None
    monkeypatch.setenv(_kernel_pool.ENV, "2")
    monkeypatch.setattr(sys, "executable", str(tmp_path / "no-such-python"))
    with _kernel_pool.compiling(_FakeLoop(), (1,)) as pool:
        assert pool is None
    monkeypatch.setattr(_kernel_pool, "_PLANNER", None)
    with _kernel_pool.compiling(_FakeLoop(), (1,)) as pool:
        assert pool is None


def test_an_interrupt_ends_the_helpers(tmp_path, monkeypatch):
    _planner(tmp_path, monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        with _kernel_pool.compiling(_FakeLoop(), (1,)) as pool:
            raise KeyboardInterrupt
    for p in pool.procs:
        p.wait(10)
    assert _kernel_pool._ACTIVE is None


# ---------------------------------------------------------------------- a real cold compile
COLD = """
import sys
import numpy as np
from bumpyline import Scenario, simulate, _kernel_pool
if sys.argv[2] == "broken":
    _kernel_pool.HELPER = "import sys; sys.exit(3)"
run = simulate(Scenario(integrator=sys.argv[1], line_balls=3), progress=False)
np.savez(sys.argv[3], impacts=run.impacts, windows=run.windows)
"""


@pytest.mark.parametrize("helper", ["working", pytest.param("broken", marks=pytest.mark.slow)])
def test_a_cold_compile_with_helpers_gives_the_same_run(tmp_path, helper):
    # from an empty numba cache, with a helper (or one that dies at once: the fallback), the
    # run is the one of the suite's own compile, bit for bit, and stderr says how it compiled
    out = tmp_path / "run.npz"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), _kernel_pool.ENV: "2"}
    proc = subprocess.run([sys.executable, "-c", COLD, "gear", helper, str(out)],
                          capture_output=True, text=True, env=env, check=True)
    said = proc.stderr
    assert "compiled the 2D kernel's gear loop" in said, said
    assert ("with 1 helper process" in said) == (helper == "working"), said
    got = np.load(out)
    run = simulate(Scenario(integrator="gear", line_balls=3), progress=False)
    for name, ref in (("impacts", run.impacts), ("windows", run.windows)):
        assert got[name].dtype == ref.dtype and got[name].tobytes() == ref.tobytes(), name
    assert said.count("bumpyline: compiled") == 1
