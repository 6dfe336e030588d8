"""The groups of a kernel loop's compiled pieces that can be compiled apart, at the same time.

Contract: `plan(kind, consts, argtypes)` lists the jobs (`Job`) that compile, for one of the
kernels' loops (`loop_variant(loop)`: its kernel, "2d" or "3d", and the compile-time
constants of its copy), everything the loop's own compile would compile on an empty numba
cache except the loop itself, for the numba types `argtypes` of the loop's arguments, and
the record's passes (`bumpyline._kernel_tables`, and the 2D `elastic_energy`) that a run uses
after the loop, for the types a run gives them.  A job compiles (or loads from numba's cache,
``cache=True``) the pieces it `covers` with exactly the signatures the loop's compile would
give them: each loop callee is typed by a warm-up function that calls it with arguments built
by the same expressions as where the loop (or the flight) calls it, so that numba, typing the
warm-up, compiles the callee for those types; the warm-up itself is only typed (`typed_only`),
never compiled.  `deps` name the jobs that compile a job's own callees: it must start after
them, or it would compile them again.  The jobs come in the order that shortens the compile
most when two or more processes take them in turn (the longest chains first: the hybrid's
flight family), the record's passes (`after`) last.  `bumpyline._kernel_pool` runs them in
helper processes; tests/test_kernel_warm.py checks that they stay in step with the loops.
"""

from __future__ import annotations

from collections.abc import Callable
from types import FunctionType
from typing import NamedTuple

import numpy as np
from numba import njit, types

from . import _kernel as k2
from . import _kernel3d as k3
from . import _kernel_physics as kp
from . import _kernel_tables as kt

__all__ = ["Job", "plan", "loop_variant", "typed_only", "record_passes", "cached", "SOURCE"]

#: A helper process must import the kernels from this same file (`bumpyline._kernel_pool`).
SOURCE = k2.__file__


class Job(NamedTuple):
    """A group of compiled pieces: `run()` compiles them (or loads them from the cache)."""
    name: str
    deps: tuple
    run: Callable[[], None]
    covers: tuple
    after: bool = False  # needed only after the loop (the record's passes)


# ============================================================================ typing only
_TYPE_ONLY = None


def _type_only_class():
    """A numba compiler pipeline that stops after type inference (no lowering, no LLVM)."""
    global _TYPE_ONLY
    if _TYPE_ONLY is None:
        from numba.core.compiler import CompilerBase, DefaultPassBuilder
        from numba.core.compiler_machinery import AnalysisPass, register_pass
        from numba.core.typed_passes import NopythonTypeInference

        @register_pass(mutates_CFG=False, analysis_only=True)
        class _Typed(AnalysisPass):
            _name = "bumpyline_typed_only"

            def __init__(self):
                AnalysisPass.__init__(self)

            def run_pass(self, state):
                state.cr = state.typemap  # the pipeline ends here, with the types
                return False

        class TypeOnly(CompilerBase):
            def define_pipelines(self):
                pm = DefaultPassBuilder.define_untyped_pipeline(self.state)
                pm.add_pass(NopythonTypeInference, "nopython frontend")
                pm.add_pass(_Typed, "typed only")
                pm.finalize()
                return [pm]

        _TYPE_ONLY = TypeOnly
    return _TYPE_ONLY


def typed_only(pyfunc, argtypes):
    """Type the Python function `pyfunc` for `argtypes` as numba's nopython mode would: every
    numba dispatcher it calls is compiled (or loaded from the cache) for the types of the
    call; `pyfunc` itself is not compiled."""
    from numba.core import compiler, registry

    target = registry.cpu_target
    target.typing_context.refresh()
    target.target_context.refresh()
    flags = compiler.Flags()
    flags.nrt = True
    compiler.compile_extra(target.typing_context, target.target_context, pyfunc,
                           tuple(argtypes), None, flags, {}, pipeline_class=_type_only_class())


def _warm(name, fn, argtypes, covers, deps, pieces, consts):
    """A job typing the warm-up `fn` for the loop's `argtypes`, with the kernel's `pieces`
    and the loop copy's `consts` among its globals (as `bumpyline._kernel._compiled_loop`
    makes the loops); `covers` names pieces (or holds dispatchers)."""
    warm = FunctionType(fn.__code__, {**fn.__globals__, **pieces, **consts}, fn.__name__)
    covers = tuple(pieces[c] if isinstance(c, str) else c for c in covers)
    return Job(name, tuple(deps), lambda: typed_only(warm, argtypes), covers)


# ============================================================================ the 2D loops
#: The warm-ups' globals that each job sets (`_variant`): the loop copy's compile-time
#: constants, the kernel's pieces by their names in `PIECES`, and the variant of a callee the
#: loop calls (flight, separate, short_step); these are unused.
scheme = section = short = hybrid = None
event = False
flight = separate = short_step = None
imp_room = event_buffers = load = store = deepest_overlap = checked = None
short_count = track_klo = flight_onset = first_contact = collide = substeps = None
load3 = scratch3 = store3 = rebuild = scan_events3 = close_window3 = flight_onset3 = None
first_contact3 = separate3 = collide3 = flight3 = None


def _small_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """The 2D loop's own small callees, called as the loop calls them."""
    reach = prm[k2.P_R] + prm[k2.P_RL]
    dt = prm[k2.P_DT]
    inv_dt = 1.0 / dt
    imp_room(prm, imp)
    ended, ended_row, hit_k, hit_t = event_buffers(prm)
    (X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight, step, n_active,
     klo, n_imp, n_win) = load(st, ist)
    store(st, ist, X, Y, P, t, W, E, last_end, liftoff_x, last_fast, contact_time, max_flight,
          step, n_active, klo, n_imp, n_win)
    k = klo - 1 if klo > 0 else 0
    k2.record_impact(imp, n_imp, t, k, t, t, t, t, t, t)
    deepest_overlap(line_x, k, t, t, reach)
    if section:
        k2.section_steps(sec, ist, line_x, X, Y, P, -1.0, 0.0, t, dt, reach, n_active)
    if short:
        short_count(prm, line_x, klo, X[0], Y[0], X[1] * inv_dt, Y[1] * inv_dt, reach)
    return checked(st, ist, step)


@njit(inline="always")
def _buffers_2d(prm):
    """`_event_buffers`'s arrays (ended, ended_row, hit_k, hit_t), made as it makes them, so
    that a job compiles none of the small job's pieces."""
    slots = int(prm[k2.P_SLOTS])
    return (np.empty(slots, dtype=np.int64), np.empty(slots, dtype=np.int64),
            np.empty(slots, dtype=np.int64), np.empty(slots))


@njit(inline="always")
def _gear_2d(st):
    """`_load`'s X, Y, P (the Gear 6-tuples) and t, read as it reads them."""
    return ((st[0], st[1], st[2], st[3], st[4], st[5]),
            (st[6], st[7], st[8], st[9], st[10], st[11]),
            (st[12], st[13], st[14], st[15], st[16], st[17]), st[k2.S_T])


def _separate_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """The cut at the separation (`separate`: `_separate` or its section variant)."""
    dt = prm[k2.P_DT]
    ended, ended_row, hit_k, hit_t = _buffers_2d(prm)
    X, Y, P, t = _gear_2d(st)
    n_ended = np.int64(0)
    return separate(st, ist, prm, line_x, imp, sec, X, Y, P, t, ended, ended_row, n_ended, dt)


def _onset_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """A flight's contact onset, called as `_flight` calls it."""
    ended, ended_row, hit_k, hit_t = _buffers_2d(prm)
    n_hits = ist[k2.I_NIMP]
    v = st[k2.S_T]
    flight_onset(st, ist, prm, line_x, active_row, imp, hit_k, hit_t, n_hits, v, v, v, v)


def _contact_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """A flight's first contact, called as `_flight` calls it."""
    ended, ended_row, hit_k, hit_t = _buffers_2d(prm)
    klo = ist[k2.I_KLO]
    v = st[k2.S_T]
    return first_contact(line_x, klo, v, v, v, v, v, v, v, v, v, hit_k, hit_t)


def _fly_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """The rest of `_flight`'s callees (the parabola, the window ends), called as it calls
    them."""
    gx, gy, dt = prm[k2.P_GX], prm[k2.P_GY], prm[k2.P_DT]
    x0, y0, p0, t = st[k2.S_X], st[k2.S_Y], st[k2.S_P], st[k2.S_T]
    klo = track_klo(line_x, ist[k2.I_KLO], x0)
    kp.first_reach(x0, x0, gx)
    if section:
        k2.section_flight(sec, ist, line_x, x0, y0, x0, y0, p0, gx, gy, t, t, t)
    return kp.fly((x0, y0, p0), (x0, y0, p0), (gx, gy, 0.0), 2,
                  (st[k2.S_WSUM_VX], st[k2.S_WSUM_VY], st[k2.S_WSUM_W]), win, ist[k2.I_NWIN],
                  st[k2.S_WTIME], st[k2.S_WCONTACT], t, t, t, dt), klo


def _collide_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """The event integrator's collision, called as `_flight_event` calls it."""
    v = st[k2.S_T]
    return collide(st, ist, prm, line_x, imp, ist[k2.I_KLO], v, v, v)


def _flight_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """The exact flight (`flight`: `_flight` or a variant), called as the loop calls it."""
    ended, ended_row, hit_k, hit_t = _buffers_2d(prm)
    return flight(st, ist, prm, line_x, active_row, imp, win, sec, hit_k, hit_t)


def _substeps_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """The short contacts' sub-steps, called as `_short_step` calls them."""
    hybrid = scheme == k2.SCHEME_HYBRID
    rec_imp = (int(prm[k2.P_RECORD]) & k2.RECORD_IMPACTS) != 0
    ended, ended_row, hit_k, hit_t = _buffers_2d(prm)
    X, Y, P, t = _gear_2d(st)
    W = (st[k2.S_WSUM_VX], st[k2.S_WSUM_VY], st[k2.S_WSUM_W], st[k2.S_WTIME], st[k2.S_WCONTACT])
    E = (st[k2.S_DISS_N], st[k2.S_DISS_T], st[k2.S_PN_PREV], st[k2.S_PT_PREV])
    v = st[k2.S_LAST_END]
    n_active, klo, n_imp, m = ist[k2.I_NACTIVE], ist[k2.I_KLO], ist[k2.I_NIMP], ist[k2.I_SUBM]
    contact_time = last_end = liftoff_x = max_flight = v
    return substeps(m, X, Y, P, t, E, W, contact_time, n_active, n_imp, last_end, liftoff_x,
                    max_flight, klo, line_x, active_row, imp, ended, ended_row, prm, rec_imp,
                    hybrid)


def _short_step_2d(st, ist, prm, line_x, active_row, imp, win, sec, max_steps):
    """A step in sub-steps (`short_step`: `_short_step` or its section variant), called as the
    loop calls it."""
    hybrid = scheme == k2.SCHEME_HYBRID
    ended, ended_row, hit_k, hit_t = _buffers_2d(prm)
    m = ist[k2.I_SUBM]
    return short_step(st, ist, prm, line_x, active_row, imp, win, sec, ended, ended_row, m,
                      hybrid)


def _plan_2d(consts, argtypes):
    sch, sec, ev, sh = consts["scheme"], consts["section"], consts["event"], consts["short"]
    c = dict(scheme=sch, section=sec, event=ev, short=sh)
    pieces = k2.PIECES
    small = ("small", _small_2d, ["imp_room", "event_buffers", "load", "store",
                                  "deepest_overlap", "checked", k2.record_impact]
             + ([k2.section_steps] if sec else []) + (["short_count"] if sh else []), ())
    if sch != k2.SCHEME_HYBRID:
        groups = [small]
    else:
        c["flight"] = pieces["flight" + ("_event" if ev else "") + ("_section" if sec else "")]
        c["separate"] = pieces["separate_section" if sec else "separate"]
        groups = [("onset", _onset_2d, ["flight_onset"], ()),
                  ("contact", _contact_2d, ["first_contact"], ()),
                  ("fly", _fly_2d, ["track_klo", kp.first_reach, kp.fly]
                   + ([k2.section_flight] if sec else []), ())]
        if ev:
            groups.append(("collide", _collide_2d, ["collide"], ()))
        groups += [("flight", _flight_2d, [c["flight"]],
                    ("onset", "contact", "fly") + (("collide",) if ev else ())),
                   ("separate", _separate_2d, [c["separate"]], ()),
                   small]
    if sh:  # the variant with the short-contact sub-steps
        c["separate"] = pieces["separate_section" if sec else "separate"]
        c["short_step"] = pieces["short_step_section" if sec else "short_step"]
        groups.append(("substeps", _substeps_2d, ["substeps"], ()))
        if sch != k2.SCHEME_HYBRID:  # the hybrid's groups already hold the separation
            groups.append(("separate", _separate_2d, [c["separate"]], ()))
        groups.append(("short step", _short_step_2d, [c["short_step"]],
                       ("substeps", "separate", "small")))
    return [_warm(name, fn, argtypes, covers, deps, pieces, c)
            for name, fn, covers, deps in groups]


# ============================================================================ the 3D loops
def _small_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """The 3D loop's own small callees, called as the loop calls them."""
    rec_imp = prm[k3.P_RECORD] != 0.0
    Q = np.zeros(k3.Q_SIZE)  # `_gear_load`'s
    F, N = load3(st, ist)
    (step, n_active, n_imp, n_win, n_flight, n_nb, nb_wide, nb_builds) = N
    t = F[0]
    tmp_i, tmp_f, fl_i, fl_f, hit_i, hit_t, ended, ended_row = scratch3(nb_i, nb_f)
    store3(st, ist, F, N)
    wide = Q[2] < prm[k3.P_Z_LO]
    n_nb = rebuild(Q[0], Q[1], wide, prm, sx, sy, cell_start, nb_i, nb_f, n_nb, tmp_i, tmp_f)
    for i in range(n_nb):
        k3.record_impact3(imp, n_imp, t, nb_i[i, 0], nb_f[i, 0], nb_f[i, 1], t, t, t, t, t, t, t,
                          t, t, t, t, t)
    scan_events3(n_nb, (Q[0], Q[1], Q[2], t, t, t, t, t, t), t, t, nb_i, nb_f, imp, ended,
                 ended_row, n_imp, n_active, t, t, t, t, t, t, rec_imp, (t, t, t, t, t, t, t))
    return close_window3(win, n_win, t, t, t, Q, t, t, t)


@njit(inline="always")
def _scratch_3d(nb_i, nb_f):
    """`_scratch3`'s arrays, made as it makes them, so that a job compiles none of the small
    job's pieces."""
    n = nb_i.shape[0]
    return (np.empty_like(nb_i), np.empty_like(nb_f), np.empty_like(nb_i), np.empty_like(nb_f),
            np.empty(n, dtype=np.int64), np.empty(n), np.empty(n, dtype=np.int64),
            np.empty(n, dtype=np.int64))


def _onset_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """A flight's contact onset, called as `_flight3` calls it."""
    Q = np.zeros(k3.Q_SIZE)
    tmp_i, tmp_f, fl_i, fl_f, hit_i, hit_t, ended, ended_row = _scratch_3d(nb_i, nb_f)
    n_hits = ist[k3.I_NIMP]
    v = st[k3.S_T]
    return flight_onset3(st, ist, prm, Q, sx, sy, cell_start, nb_i, nb_f, imp, fl_i, fl_f,
                         hit_i, hit_t, n_hits, v, (v, v, v, v, v, v), tmp_i, tmp_f)


def _contact_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """A flight's first contact, called as `_flight3` calls it."""
    Q = np.zeros(k3.Q_SIZE)
    tmp_i, tmp_f, fl_i, fl_f, hit_i, hit_t, ended, ended_row = _scratch_3d(nb_i, nb_f)
    v = st[k3.S_T]
    ncand = ist[k3.I_NNB]
    return first_contact3(Q[0], Q[1], Q[2], v, v, v, v, v, v, v, v,
                          (v, v, min(Q[1], v), max(Q[1], v)), fl_f, ncand, hit_i, hit_t)


def _gather_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """The flight's candidates, gathered as `_flight3` gathers them."""
    Q = np.zeros(k3.Q_SIZE)
    tmp_i, tmp_f, fl_i, fl_f, hit_i, hit_t, ended, ended_row = _scratch_3d(nb_i, nb_f)
    hw = prm[k3.P_HW]
    seg = prm[k3.P_SEG]
    return k3.gather(Q[0], Q[1], hw + seg, prm, sx, sy, cell_start, fl_i, fl_f)


def _fly_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """The rest of `_flight3`'s callees (the parabola, the window ends), called as it calls
    them."""
    gx, gz, dt = prm[k3.P_GX], prm[k3.P_GZ], prm[k3.P_DT]
    Q = np.zeros(k3.Q_SIZE)
    t = st[k3.S_T]
    kp.first_reach(Q[0], t, gx)
    w = k3.Q_WSUM
    return kp.fly((Q[0], Q[1], Q[2], Q[3], Q[4], Q[5]), (t, t, t, t, t, t),
                  (gx, 0.0, gz, 0.0, 0.0, 0.0), 3,
                  (Q[w], Q[w + 1], Q[w + 2], Q[w + 3], Q[w + 4], Q[w + 5]), win,
                  ist[k3.I_NWIN], st[k3.S_WTIME], st[k3.S_WCONTACT], t, t, t, dt)


def _separate_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """The cut at the separation, called as the loop calls it."""
    Q = np.zeros(k3.Q_SIZE)
    tmp_i, tmp_f, fl_i, fl_f, hit_i, hit_t, ended, ended_row = _scratch_3d(nb_i, nb_f)
    n_ended = np.int64(0)
    return separate3(st, Q, prm, nb_f, imp, ended, ended_row, n_ended)


def _collide_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """The event integrator's collision, called as the loop calls it."""
    Q = np.zeros(k3.Q_SIZE)
    collide3(st, ist, prm, Q, nb_i, nb_f, imp)


def _flight_3d(st, ist, prm, sx, sy, cell_start, nb_i, nb_f, imp, win, max_steps):
    """The exact flight, called as the loop calls it."""
    Q = np.zeros(k3.Q_SIZE)
    tmp_i, tmp_f, fl_i, fl_f, hit_i, hit_t, ended, ended_row = _scratch_3d(nb_i, nb_f)
    return flight3(st, ist, prm, Q, sx, sy, cell_start, nb_i, nb_f, imp, win, fl_i, fl_f,
                   hit_i, hit_t, tmp_i, tmp_f)


def _plan_3d(consts, argtypes):
    small = ("small", _small_3d, ["load3", "scratch3", "store3", "rebuild", k3.record_impact3,
                                  "scan_events3", "close_window3"], ())
    if not consts["hybrid"]:
        groups = [small]
    else:
        groups = [("onset", _onset_3d, ["flight_onset3"], ()),
                  ("contact", _contact_3d, ["first_contact3"], ()),
                  ("gather", _gather_3d, [k3.gather], ()),
                  ("fly", _fly_3d, [kp.first_reach, kp.fly], ()),
                  ("flight", _flight_3d, ["flight3"], ("onset", "contact", "gather", "fly")),
                  ("separate", _separate_3d, ["separate3"], ())]
        if consts["event"]:
            groups.append(("collide", _collide_3d, ["collide3"], ()))
        groups.append(small)
    return [_warm(name, fn, argtypes, covers, deps, k3.PIECES, {})
            for name, fn, covers, deps in groups]


# ============================================================================ the record's passes
_F8, _I8 = types.float64, types.int64
_F1C, _F1A, _F2C, _I1C = types.float64[::1], types.float64[:], types.float64[:, ::1], \
    types.int64[::1]

#: The record's passes a run calls after the loop, with the signatures a run gives them
#: (numba's types of the arrays `bumpyline.codec`, `bumpyline.analysis` and the engine pass),
#: in groups of under a second of compile; those marked "2d" or "3d" only on that kernel's
#: geometry (the line's record, the plane's diffusion).
_PASSES = (
    ("record: rounding", ((kt.column_max_abs, (_F2C,), None),
                          (kt.round_columns, (_F2C, _F1C, _F2C), None))),
    ("record: window ends", ((kt.window_ends, (_F2C, _F2C, _I8, _I8, _I8, _I8), None),
                             (kt.first_at_least, (_F1A, _F8), None))),
    ("record: bins", ((kt.midpoint_bin_index, (_F1C, _F1C, _I8, _I8), None),
                      (kt.bin_index, (_F1C, _F1A, _I8, _I8), "2d"))),
    ("record: sums", ((kt.binned_sums, (_I1C, _F1C, _F1C, _I8), None),
                      (kt.batch_sums, (_I1C, _F1A, _F1A, _I8, _I8), None))),
    ("record: thirds", ((kt.thirds, (_F1A, _F1A, _F1A, _F8, _F8), None),)),
    ("record: weights", ((kt.weighted, (_F1A,) * 5, None), (kt.min_max, (_F1A,), None))),
    ("record: diffusion", ((kt.drift_free_squares, (_F1C, _I8, _F8, _F1C), "3d"),)),
    ("record: line", ((kt.shifted_copy, (_F2C, _F2C, _I8, _F8), "2d"),
                      (k2.elastic_energy, (_F8,) * 5 + (_F1C, _I8), "2d"))),
)


def record_passes(kind):
    """The record's passes a run on the `kind` kernel's geometry ("2d", "3d") calls after the
    loop, in groups: [(name, ((dispatcher, signature), ...))]."""
    groups = []
    for name, pairs in _PASSES:
        pairs = tuple((d, s) for d, s, only in pairs if only in (None, kind))
        if pairs:
            groups.append((name, pairs))
    return groups


def _compile_all(pairs):
    for disp, sig in pairs:
        disp.compile(sig)


def cached(disp, sig):
    """True when numba's cache holds `disp` for `sig` (False when it cannot tell)."""
    try:
        cache = disp._cache
        key = cache._index_key(tuple(sig), disp.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's private cache layout: never fail a run on it
        return False


def _passes_jobs(kind, skip_done):
    """The record's passes as jobs; `skip_done`: only those neither compiled in this process
    nor in numba's cache."""
    jobs = []
    for name, pairs in record_passes(kind):
        if skip_done:
            pairs = tuple((d, s) for d, s in pairs
                          if tuple(s) not in d.signatures and not cached(d, s))
        if pairs:
            jobs.append(Job(name, (), lambda pairs=pairs: _compile_all(pairs),
                            tuple(d for d, _ in pairs), True))
    return jobs


# ============================================================================ entry points
def loop_variant(loop):
    """(kernel, compile-time constants) of a kernel loop (a dispatcher `_compiled_loop` made),
    or None for another function."""
    glob = getattr(loop.py_func, "__globals__", {})
    if loop.py_func.__module__ == k2.__name__:
        return "2d", {k: glob[k] for k in ("scheme", "section", "event", "short")}
    if loop.py_func.__module__ == k3.__name__:
        return "3d", {k: glob[k] for k in ("hybrid", "event")}
    return None


def plan(kind, consts, argtypes, skip_done=True):
    """The jobs compiling what the loop of `kind` ("2d", "3d") with `consts` calls, for its
    argument types `argtypes`, in the order to take them, then the record's passes
    (`skip_done`: those not yet compiled in this process nor in numba's cache)."""
    jobs = (_plan_2d if kind == "2d" else _plan_3d)(consts, tuple(argtypes))
    return jobs + _passes_jobs(kind, skip_done)
