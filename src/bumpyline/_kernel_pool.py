"""A cold loop's compiled pieces compiled at the same time in helper processes, through numba's cache.

Contract: `with compiling(loop, args):` is around the first call of a kernel loop (a numba
dispatcher) with `args` in a process (`_kernel_entry.Entry`).  Once `use(planner)` named the
module that knows the loops' groups (`bumpyline._kernel_warm`; the run driver names it), when
numba's cache lacks the loop for those arguments' types (its first run after installing, or
after the kernel's source changed) and more than one process may compile (`processes()`), it
starts helper processes (``python -c``, with this process's `sys.path` and numba's cache
directory) and hands them, and this process, the planner's jobs in turn: the groups of the
loop's callees, then the record's passes a run calls after the loop.  A helper's compile lands
in numba's on-disk cache (the pieces are ``cache=True``), from which this process loads it
instead of compiling it.  This process takes the callee jobs that are ready (their own
callees compiled) until none is, then compiles the loop, in which a callee that a helper is
compiling waits for it and then loads (numba looks each callee up in its cache: `meeting`),
and a callee nobody took is compiled where it is met; the helpers go on with the record's
passes while the loop compiles and the run goes on.  `settle()` (the end of a kernel run:
`_driver.drive`) compiles here the passes no helper has taken, waits for the helpers' and ends
them.  Every failure (a helper that cannot start, fails a job, dies or hangs for HANG_S) only
leaves the job's pieces to be compiled here, as without helpers, with the same result: the
compiled code is the same wherever it was compiled.  A KeyboardInterrupt, or the end of the
process, ends the helpers.  `BUMPYLINE_COMPILE_JOBS` sets how many processes compile at once
(1: no helpers); by default the CPUs this process may use, at most 3 (more do not pay: the
loop's own compile, a third of the whole, waits for its callees and cannot be shared).
Imports nothing from the package.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import pickle
import subprocess
import sys
import threading
import time

__all__ = ["processes", "use", "compiling", "settle", "abandon", "ENV"]

ENV = "BUMPYLINE_COMPILE_JOBS"
#: A helper job that has not answered in this long is given up (its helper ended).
HANG_S = 600.0

TODO, TAKEN, DONE, FAILED = "todo", "taken", "done", "failed"

#: The helper process: reads its sys.path and the loop (kind, constants, argument types), then
#: job names, one a line; answers "ready" once it can compile, then "done <s> <name>" or
#: "fail <error> <name>" for each job.
HELPER = r"""
import sys
def main():
    import importlib, json, os, pickle, time
    inp, out = sys.stdin.buffer, sys.stdout
    sys.path[:] = json.loads(inp.readline())
    module, kernel_file, kind, consts, argtypes = pickle.loads(inp.read(int(inp.readline())))
    warm = importlib.import_module(module)
    if os.path.realpath(warm.SOURCE) != kernel_file:
        out.write("fail another source\n")
        out.flush()
        return
    jobs = {j.name: j for j in warm.plan(kind, consts, argtypes, skip_done=False)}
    out.write("ready\n")
    out.flush()
    while True:
        name = inp.readline().decode().strip()
        if not name:
            return
        start = time.perf_counter()
        try:
            jobs[name].run()
            out.write(f"done {time.perf_counter() - start:.2f} {name}\n")
        except Exception as e:
            out.write(f"fail {type(e).__name__} {name}\n")
        out.flush()
main()
"""


def processes() -> int:
    """How many processes may compile at once: `BUMPYLINE_COMPILE_JOBS` (1 or less, or not a
    number: no helpers), else the CPUs this process may use, at most 3."""
    value = os.environ.get(ENV, "").strip()
    if value:
        try:
            return max(1, int(value))
        except ValueError:
            return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return min(cpus, 3)


class Pool:
    """The jobs of one cold loop, taken in turn by this process (`work`, and the loop's own
    compile: `meeting`) and the helpers (a thread each, `_feed`)."""

    def __init__(self, jobs, payload, helpers):
        self.jobs = jobs
        self.state = {j.name: TODO for j in jobs}
        self.owner = {}
        self.cond = threading.Condition()
        self.procs, self.threads = [], []
        self.helped, self.failed = [], []
        self.taken_at = {}
        self.claim = False
        self.pid = os.getpid()  # a forked child inherits the pool, not its helpers
        env = {**os.environ, ENV: "1"}
        from numba import config

        if config.CACHE_DIR:
            env["NUMBA_CACHE_DIR"] = config.CACHE_DIR
        head = json.dumps(sys.path).encode() + b"\n"
        body = pickle.dumps(payload)
        for _ in range(helpers):
            try:
                proc = subprocess.Popen([sys.executable, "-c", HELPER], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                        env=env, close_fds=True)
                proc.stdin.write(head + f"{len(body)}\n".encode() + body)
                proc.stdin.flush()
            except OSError:
                break
            self.procs.append(proc)
            thread = threading.Thread(target=self._feed, args=(proc,), daemon=True,
                                      name="bumpyline compile helper")
            self.threads.append(thread)
        for thread in self.threads:
            thread.start()

    # ---- the jobs
    def _finished(self, name):
        return self.state.get(name, DONE) in (DONE, FAILED)

    def _pick(self, owner, after=True):
        """The first job to do (`after`: the record's passes too) whose dependencies are
        finished, marked as taken by `owner` ("main", "helper"), or None."""
        for j in self.jobs:
            if self.state[j.name] == TODO and (after or not j.after) \
                    and all(self._finished(d) for d in j.deps):
                self.state[j.name] = TAKEN
                self.owner[j.name] = owner
                self.taken_at[j.name] = time.monotonic()
                return j
        return None

    def _end(self, job, ok, helper):
        with self.cond:
            if self.state[job.name] == TAKEN:  # not already failed (`_hung`)
                self.state[job.name] = DONE if ok else FAILED
                if helper:
                    (self.helped if ok else self.failed).append(job.name)
            self.cond.notify_all()

    def _run(self, job):
        try:
            job.run()
            ok = True
        except Exception:  # noqa: BLE001 - the loop's compile says what is wrong
            ok = False
        self._end(job, ok, False)

    def work_callees(self):
        """Take the loop's callee jobs here while one is ready (its dependencies finished);
        the rest are the helpers' or, met in the loop's compile, this process's."""
        while True:
            with self.cond:
                job = self._pick("main", after=False)
                if job is None:
                    self.claim = True
                    return
            self._run(job)

    def work_all(self):
        """Take every job left here, and wait for the helpers' until all are finished."""
        while True:
            with self.cond:
                if all(self._finished(j.name) for j in self.jobs):
                    return
                job = self._pick("main")
                if job is None:
                    if not self._hung():
                        self.cond.wait(0.5)
                    continue
            self._run(job)

    def _hung(self):
        """End the helpers if one of their jobs has not come back within HANG_S (their jobs
        are then failed: compiled here)."""
        now = time.monotonic()
        busy = [n for n, t in self.taken_at.items()
                if self.state[n] == TAKEN and self.owner[n] == "helper"]
        if any(now - self.taken_at[n] > HANG_S for n in busy):
            self._kill()
            for n in busy:
                self.state[n] = FAILED
                self.failed.append(n)
            return True
        return False

    def _meet(self, names):
        """This process is about to compile a piece of the jobs `names` (numba looks it up in
        its cache): wait for those a helper is compiling (the piece then loads from the
        cache); in the loop's own compile (`claim`), those nobody took are this process's,
        compiled where they are met (before, a job here may meet a piece of another job)."""
        with self.cond:
            for n in names:
                if self.state[n] == TODO and self.claim:
                    self.state[n], self.owner[n] = TAKEN, "met"
            while any(self.state[n] == TAKEN and self.owner[n] == "helper" for n in names):
                if self._hung():
                    break
                self.cond.wait(0.5)

    @contextlib.contextmanager
    def meeting(self):
        """While in it, a piece of a job that numba looks up in its cache waits for the
        helper compiling it (`_meet`)."""
        owners = {}
        for j in self.jobs:
            for d in j.covers:
                owners.setdefault(d, []).append(j.name)
        patched = []
        try:
            for d, names in owners.items():
                cache = getattr(d, "_cache", None)
                if cache is None or "load_overload" in vars(cache):
                    continue
                load = cache.load_overload

                def waiting(sig, target_context, load=load, names=tuple(names)):
                    self._meet(names)
                    return load(sig, target_context)

                cache.load_overload = waiting
                patched.append(cache)
            yield
        finally:
            for cache in patched:
                del cache.load_overload
            with self.cond:  # the jobs met in the loop's compile are compiled with it
                for n, s in self.state.items():
                    if s == TAKEN and self.owner[n] == "met":
                        self.state[n] = DONE
                self.cond.notify_all()

    # ---- the helpers
    def _feed(self, proc):
        """Hand the helper `proc` one job after the other while there are jobs to do."""
        job = None
        try:
            if proc.stdout.readline().strip() != b"ready":
                return
            while True:
                with self.cond:
                    job = self._pick("helper")
                    while job is None and any(s == TODO for s in self.state.values()):
                        self.cond.wait()
                        job = self._pick("helper")
                if job is None:
                    return
                proc.stdin.write(job.name.encode() + b"\n")
                proc.stdin.flush()
                reply = proc.stdout.readline().decode()
                self._end(job, reply.startswith("done "), True)
                job = None
                if not reply:
                    return
        except (OSError, ValueError):
            pass
        finally:
            if job is not None:
                self._end(job, False, True)
            with self.cond:  # the jobs left to this helper's dependants: done elsewhere
                self.cond.notify_all()
            try:
                proc.stdin.close()
            except OSError:
                pass
            try:
                proc.wait(HANG_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def _kill(self):
        for proc in self.procs:
            try:
                proc.kill()
            except OSError:
                pass

    def finish(self):
        """Do here the jobs no helper took, wait for the helpers' and end them."""
        self.work_all()
        for thread in self.threads:
            thread.join(HANG_S)
        self._kill()
        for proc in self.procs:
            proc.wait()

    def abandon(self):
        self._kill()
        for thread in self.threads:
            thread.join(5.0)

    def describe(self):
        """What the helpers did, for the line that says the loop was compiled."""
        n = len(self.procs)
        procs = f"{n} helper process{'es' if n > 1 else ''}"
        if not self.helped:
            why = "failed" if self.failed else "took no job"
            return f"without help ({procs} started, {why}: compiled here)"
        text = f"with {procs}"
        if self.failed:
            text += f" ({len(self.failed)} of their jobs failed and were compiled here)"
        return text


_ACTIVE = None
_PLANNER = None


def use(planner):
    """Compile cold loops with helpers from now on, in the groups of the module `planner`
    (`loop_variant(loop)`, `plan(kind, consts, argtypes, skip_done)`, `cached(dispatcher,
    sig)`, and `SOURCE`, a source file a helper must import from the same place); None: no
    helpers."""
    global _PLANNER
    _PLANNER = planner


def _start(loop, args):
    """A Pool with its helpers started for the cold `loop` called with `args`, or None."""
    global _ACTIVE
    settle()
    warm = _PLANNER
    if warm is None or processes() < 2:
        return None
    try:
        variant = warm.loop_variant(loop)
        if variant is None:
            return None
        argtypes = tuple(loop.typeof_pyval(a) for a in args)
        if warm.cached(loop, argtypes):
            return None  # the loop loads from the cache
        jobs = warm.plan(*variant, argtypes)
        payload = (warm.__name__, os.path.realpath(warm.SOURCE), *variant, argtypes)
    except Exception:  # noqa: BLE001 - never fail a run on it: the loop compiles as without
        return None
    pool = Pool(jobs, payload, processes() - 1)
    if not pool.procs:
        return None
    _ACTIVE = pool
    return pool


@contextlib.contextmanager
def compiling(loop, args):
    """Around the first call of `loop` with `args` in this process (see the module): yields
    the Pool (for `Pool.describe`) or None when no helper is used."""
    pool = _start(loop, args)
    if pool is None:
        yield None
        return
    try:
        with pool.meeting():
            pool.work_callees()
            yield pool
    except BaseException:
        abandon()
        raise


def settle():
    """Finish the active pool's jobs (the record's passes) and end its helpers."""
    global _ACTIVE
    pool, _ACTIVE = _ACTIVE, None
    if pool is not None and pool.pid == os.getpid():
        try:
            pool.finish()
        except BaseException:
            pool.abandon()
            raise


def abandon():
    """End the active pool's helpers at once (a KeyboardInterrupt, the process's end)."""
    global _ACTIVE
    pool, _ACTIVE = _ACTIVE, None
    if pool is not None and pool.pid == os.getpid():
        pool.abandon()


atexit.register(abandon)
