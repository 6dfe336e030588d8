"""A kernel's entry point that compiles only the loop a run needs, and says so.

Contract: `Entry(what, loops, select)` is called like the compiled loops it holds
(`entry(st, ist, prm, ...)`); `select(prm)` names the loop of this run (its integrator), and
only that loop is compiled, or loaded from numba's cache, the first time it is used in a
process.  A numba function that dispatched between the loops itself would compile all of them
on its first call (its typing compiles every branch): from an empty cache that is each
integrator's compile time at once, on the first run after installing.  When a loop is
actually compiled (numba's cache did not have it), one line on stderr says which and how long
it took.  Before a loop compiles from an empty cache, its callees compile at the same time in
helper processes (`bumpyline._kernel_pool`, imported then), which the line also says.
Imports nothing else from the package.
"""

import sys
import time


class Entry:
    """Call the compiled loop `loops[select(prm)]`, compiling only that one when first used.

    `what` names the kernel on stderr ("the 2D kernel"); `loops` maps a key (an integrator's
    SCHEME_* value) to a numba dispatcher and a name ("gear").  `signatures` and `_cache`
    answer as a numba dispatcher's would (for `bumpyline.engine._will_compile`): the loops
    loaded in this process, and the cache of the first loop (the default integrator's).
    """

    def __init__(self, what, loops, select):
        self.what = what
        self.loops = loops
        self.select = select
        self.__doc__ = next(iter(loops.values()))[0].__doc__
        self._loaded = {}  # key -> the loop, once it is loaded in this process

    def __call__(self, st, ist, prm, *args):
        key = self.select(prm)
        loop = self._loaded.get(key)
        if loop is not None:  # a loaded loop: no look-up of its signatures (a few us)
            return loop(st, ist, prm, *args)
        loop, name = self.loops[key]
        if loop.signatures:
            self._loaded[key] = loop
            return loop(st, ist, prm, *args)
        from . import _kernel_pool

        start = time.perf_counter()
        with _kernel_pool.compiling(loop, (st, ist, prm, *args)) as pool:
            status = loop(st, ist, prm, *args)
        if sum(loop.stats.cache_misses.values()):
            helped = f", {pool.describe()}" if pool is not None else ""
            print(f"bumpyline: compiled {self.what}'s {name} loop in "
                  f"{time.perf_counter() - start:.1f} s{helped} (once: numba caches it for "
                  "later runs)", file=sys.stderr, flush=True)
        return status

    @property
    def signatures(self):
        return [s for loop, _ in self.loops.values() for s in loop.signatures]

    @property
    def _cache(self):
        return next(iter(self.loops.values()))[0]._cache
