"""The kernel against its fixed-scenario reference, and the kernel's own guards.

tests/data/kernel_reference.npz holds the raw output (impact table, window table, final
state, energy counters) of the kernel of commit 6fc2026 (one stepping loop for all schemes) on
fixed scenarios: Gear, Verlet and the hybrid on region B (Phi = 2.25), Phi = 1.5, a line with
gaps (epsilon = 0.2), a disordered line, an elastic frictionless ball launched into a valley,
and a hopping ball near the top of region B.  It was written by
`python benchmarks/make_kernel_reference.py`, which drives that revision's own kernel.

How each quantity must match is stated in MATCH: "bits" where the restructured kernel keeps
the order of the floating-point operations (the whole trajectory then repeats bit for bit),
or a relative tolerance where it does not.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bumpyline import Scenario, simulate
from bumpyline import _kernel as K
from bumpyline.engine import SimulationError, _integrate

DATA = Path(__file__).parent / "data" / "kernel_reference.npz"
REF = np.load(DATA)
META = json.loads(str(REF["meta"]))
CASES = sorted(META["cases"])

#: How each recorded quantity must match the reference: "bits" (identical floats, NaN where
#: the reference has NaN) or a float, the largest difference relative to the largest
#: magnitude of that quantity in the case.  Every quantity is computed by the same
#: floating-point operations in the same order as in the reference kernel, so all are "bits".
MATCH = {
    **{f"impacts/{name}": "bits" for name in META["impact_columns"]},
    **{f"windows/{name}": "bits" for name in META["window_columns"]},
    **{f"st/{name}": "bits" for name in META["st_names"]},
    **{f"ist/{name}": "bits" for name in META["ist_names"]},
}


def _same(new, ref, how):
    new = np.asarray(new, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if new.shape != ref.shape:
        return False
    if how == "bits":
        return np.array_equal(new, ref, equal_nan=True)
    scale = np.nanmax(np.abs(ref)) if ref.size else 0.0
    return bool(np.all(np.isnan(new) == np.isnan(ref))
                and np.all(np.abs(np.nan_to_num(new - ref)) <= how * scale))


def _scenario(fields: dict) -> Scenario:
    """The reference case's scenario.  Its dt was chosen under the older, looser dt rule and
    is set past today's validation: the comparison is of the kernel's arithmetic, not of the
    default timestep (docs/model.md, "The timestep")."""
    fields = dict(fields)
    dt = fields.pop("dt", None)
    s = Scenario(**fields)
    if dt is not None:
        object.__setattr__(s, "dt", dt)
    return s


@pytest.fixture(scope="module")
def runs():
    out = {}
    for key in CASES:
        out[key] = _integrate(_scenario(META["cases"][key]["fields"]), progress=False)
    return out


@pytest.mark.parametrize("key", CASES)
def test_kernel_reproduces_the_reference(runs, key):
    raw = runs[key]
    assert raw.termination == META["cases"][key]["termination"]
    n_imp, n_win = int(raw.ist[K.I_NIMP]), int(raw.ist[K.I_NWIN])
    ref_imp, ref_win = REF[key + "/impacts"], REF[key + "/windows"]
    assert n_imp == len(ref_imp) and n_win == len(ref_win)
    bad = []
    for name in META["impact_columns"]:
        col = getattr(K, name)
        if not _same(raw.imp[:n_imp, col], ref_imp[:, META["impact_index"][name]],
                     MATCH[f"impacts/{name}"]):
            bad.append(f"impacts/{name}")
    for name in META["window_columns"]:
        col = getattr(K, name)
        if not _same(raw.win[:n_win, col], ref_win[:, META["window_index"][name]],
                     MATCH[f"windows/{name}"]):
            bad.append(f"windows/{name}")
    for group, arr, names in (("st", raw.st, META["st_names"]), ("ist", raw.ist,
                                                                 META["ist_names"])):
        ref = REF[f"{key}/{group}"]
        for i, name in enumerate(names):
            if not hasattr(K, name):
                continue  # a slot the new kernel no longer keeps
            if not _same(arr[getattr(K, name)], ref[i], MATCH[f"{group}/{name}"]):
                bad.append(f"{group}/{name}")
    assert not bad, f"{key}: differs from the reference in {', '.join(bad)}"


def test_reference_cases_cover_every_integrator_and_end_by_line_balls():
    integrators = {META["cases"][k]["fields"]["integrator"] for k in CASES}
    assert integrators == {"gear", "verlet", "hybrid"}
    assert all(META["cases"][k]["termination"] == "line_balls" for k in CASES)
    assert all("dt" in META["cases"][k]["fields"] for k in CASES)
    assert all(40 <= META["cases"][k]["fields"]["line_balls"] <= 200 for k in CASES)


# ----------------------------------------------------------------------------- the kernel's buffers
def test_hybrid_run_with_one_step_windows_and_a_small_window_table_finishes(monkeypatch):
    # A flight closes many one-step windows at once; with the table at its largest size the
    # request came back unchanged forever.  Now the windows merge until the flight fits.
    import bumpyline.engine as E

    full = simulate(Scenario(integrator="hybrid", window=1000, line_balls=200), progress=False)
    monkeypatch.setattr(E, "MAX_WINDOWS", 64)
    s = Scenario(integrator="hybrid", window=1, line_balls=200)
    run = simulate(s, progress=False)
    assert run.termination == "line_balls"
    assert len(run.windows) <= 64 and run.window_merges >= 10
    # no time is lost in the merges: the windows cover the run but for the open window,
    # which is shorter than the (doubled) window length
    covered = run.windows["duration"].sum()
    wtime = s.window * s.timestep * 2.0**run.window_merges
    assert run.simulated_time - wtime <= covered <= run.simulated_time * (1 + 1e-12)
    # and the motion is that of a run with long windows and no merge (the same to rounding:
    # a flight is integrated piece by piece between the windows it closes)
    assert full.window_merges == 0
    assert run.mean_vx == pytest.approx(full.mean_vx, rel=0.01)


def test_merged_windows_keep_the_exact_second_moment_of_vx(monkeypatch):
    # vx2 is the mean of the squared v_x of the `window`-step windows a row is made of: merged
    # by the engine it must equal that of the same run unmerged, not the square of the mean
    import bumpyline.engine as E

    s = Scenario(integrator="gear", window=20, line_balls=30)
    plain = simulate(s, progress=False).record.windows
    monkeypatch.setattr(E, "MAX_WINDOWS", 1024)
    merged = simulate(s, progress=False).record
    assert 3 <= merged.window_merges <= 6
    w = merged.windows
    # the first 1024 windows (20 steps each) were merged m times into the first 1024 / 2**m
    # rows (windows closed after a merge are longer: 20 * 2**k steps)
    n, rows = 1024, 1024 >> merged.window_merges

    def second_moment(ws):
        return float((ws["vx2"] * ws["duration"]).sum() / ws["duration"].sum())

    assert second_moment(w[:rows]) == pytest.approx(second_moment(plain[:n]), rel=1e-12)
    assert second_moment(w[:rows]) > float((w["vx"][:rows] ** 2 * w["duration"][:rows]).sum()
                                          / w["duration"][:rows].sum()) * (1 + 1e-6)


def test_merging_an_odd_number_of_windows_keeps_every_window():
    from bumpyline.engine import _merge_pairs

    rng = np.random.default_rng(2)
    w = rng.random((7, K.NW)) + 0.1
    m = _merge_pairs(w)
    assert len(m) == 3
    assert m[:, K.W_DUR].sum() == pytest.approx(w[:, K.W_DUR].sum())
    for c in (K.W_VX, K.W_VY, K.W_OMEGA, K.W_CONTACT):
        assert np.sum(m[:, c] * m[:, K.W_DUR]) == pytest.approx(np.sum(w[:, c] * w[:, K.W_DUR]))
    assert m[-1, K.W_T] == w[-1, K.W_T]  # the last window ends where the run's last did


def test_impact_table_starts_small_and_grows(monkeypatch):
    import bumpyline.engine as E

    big = E.initial_state(Scenario(line_balls=10**6))
    assert big.imp.shape[0] == E.MAX_INITIAL_IMPACT_ROWS  # not 8 rows per line ball
    assert E.initial_state(Scenario(line_balls=300)).imp.shape[0] == 2400
    s = Scenario(line_balls=200)
    run = simulate(s, progress=False)
    monkeypatch.setattr(E, "IMPACTS_PER_LINE_BALL", 0)  # 256 rows: the table grows thrice
    small = simulate(s, progress=False)
    assert len(small.impacts) > 4 * E.INITIAL_IMPACT_ROWS
    assert np.all(np.diff(small.impacts["t"]) >= 0)
    assert small.impacts.tobytes() == run.impacts.tobytes()  # growing changes nothing
    assert small.windows.tobytes() == run.windows.tobytes()


@pytest.mark.parametrize("integrator", ["gear", "verlet", "hybrid"])
def test_impact_recording_off_leaves_the_trajectory_unchanged(integrator):
    s = Scenario(integrator=integrator, line_balls=60)
    on = simulate(s, progress=False)
    off = simulate(s, progress=False, record_impacts=False)
    assert len(off.impacts) == 0 and math.isnan(off.impacts_per_line_ball)
    assert off.windows.tobytes() == on.windows.tobytes()
    assert off.final == on.final and off.steps == on.steps
    assert off.energy == on.energy


def _valley_drop(**kw):
    # dropped straight into a valley: two contacts start (and end) at the same instant
    return Scenario(sin_theta=0.0, start="valley", vx0=0.0, vy0=-0.05, max_time=0.004,
                    line_balls=1, **kw)


@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_event_buffers_that_overflow_raise(monkeypatch, integrator):
    import bumpyline.engine as E

    run = simulate(_valley_drop(integrator=integrator), progress=False)
    assert set(run.impacts["line_ball"][:2]) == {0, 1}  # two at once fit in the buffers
    small = E.initial_state

    def one_slot(*args, **kw):
        state = small(*args, **kw)
        state.prm[K.P_SLOTS] = 1
        return state

    monkeypatch.setattr(E, "initial_state", one_slot)
    if integrator == "hybrid":
        with pytest.raises(E.SimulationError, match="line balls started or ended a contact"):
            simulate(_valley_drop(integrator=integrator), progress=False)
    else:  # Gear keeps no per-step event list; one slot is enough
        again = simulate(_valley_drop(integrator=integrator), progress=False)
        assert again.impacts.tobytes() == run.impacts.tobytes()


def test_ctrl_c_propagates(monkeypatch):
    import bumpyline.engine as E

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(E.K, "advance", interrupted)
    with pytest.raises(KeyboardInterrupt):
        simulate(Scenario(line_balls=5), progress=False)


# ------------------------------------------------------------------------ runs that cannot go on
@pytest.mark.parametrize("integrator", ["gear", "verlet", "hybrid"])
def test_a_ball_passing_through_the_line_is_refused(integrator):
    # a launch straight down at 300 m/s overlaps 0.58 r in its first step; it used to end as
    # "C, runaway flight".  (A k_n too soft to hold the ball's weight, such as 20 N/m with
    # M g / k_n = 4.6 r, is refused by Scenario before any step: test_scenario.)
    with pytest.raises(SimulationError, match="passed through the line: k_n is too soft"):
        simulate(Scenario(vy0=-300.0, integrator=integrator), progress=False)


@pytest.mark.parametrize("integrator", ["gear", "hybrid"])
def test_hard_physical_contacts_are_accepted(integrator):
    # launched straight down at 10 m/s, the ball overlaps its line ball by about 0.26 r
    # (|v_n| sqrt(M / k_n)) and bounces back up: a hard contact, not a fall through the line
    s = Scenario(vy0=-10.0, line_balls=50, integrator=integrator)
    assert 0.2 < 10.0 * math.sqrt(s.mass / s.k_n) / s.r < K.OVERLAP_STOP
    down = _integrate(s)
    # it bounces off and flies down the line; never faster than its launch, it is not stopped
    # as a runaway (docs/model.md, "The runaway stop") and leaves the line in that flight
    assert down.termination == "line_balls" and down.st[K.S_STOP_OVERLAP] == 0.0
    bounce = simulate(s, progress=False).record.impacts
    assert len(bounce) >= 1 and bounce["v_n"][0] == pytest.approx(-10.0, rel=1e-3)
    # launched along the line at 3 m/s, 20 times the steady speed; a soft spring (k_n / 100)
    for kw in (dict(vx0=3.0, line_balls=100), dict(k_n=2e4, line_balls=100)):
        assert _integrate(Scenario(integrator=integrator, **kw)).termination in ("runaway",
                                                                                "line_balls")


def test_the_overlap_that_stops_a_run_is_beyond_the_limit():
    with pytest.raises(SimulationError) as err:
        simulate(Scenario(vy0=-300.0), progress=False)
    msg = str(err.value)
    overlap_in_r = float(msg.split(" m = ")[1].split(" r")[0])
    assert K.OVERLAP_STOP < overlap_in_r < 1.0  # stopped as soon as it was beyond


@pytest.mark.parametrize("integrator", ["gear", "verlet", "hybrid"])
@pytest.mark.parametrize("slot", ["velocity", "timestep"])
def test_a_non_finite_state_stops_the_kernel(integrator, slot):
    from bumpyline.engine import initial_state

    state = initial_state(Scenario(integrator=integrator, line_balls=20))
    if slot == "velocity":
        state.st[K.S_Y + 1] = math.nan
    else:
        state.prm[K.P_DT] = math.nan  # t would become NaN: the run would never reach max_time
    status = K.advance(state.st, state.ist, state.prm, state.line_x, state.active_row,
                       state.imp, state.win, state.sec, 1 << 20)
    assert status == K.NONFINITE  # at the latest when the call returns: no endless loop


def test_a_non_finite_state_raises(monkeypatch):
    import bumpyline.engine as E

    clean = E.initial_state

    def poisoned(*args, **kw):
        state = clean(*args, **kw)
        state.st[K.S_X + 1] = math.inf
        return state

    monkeypatch.setattr(E, "initial_state", poisoned)
    with pytest.raises(SimulationError, match="non-finite"):
        simulate(Scenario(line_balls=5), progress=False)


# ----------------------------------------------------------------------------- the section
@pytest.mark.parametrize("integrator", ["gear", "verlet", "hybrid"])
def test_section_in_flight_is_the_parabolas_crossings(integrator):
    # launched upward off the top of line ball 0, the ball flies over several line balls
    # before its first impact; in flight every scheme moves on the exact parabola, so the
    # crossings above the tops must be those of x(t) = vx0 t + g_x t^2 / 2 (to the round-off
    # of ~3e4 steps in the MD schemes: 1e-12 s and m, 1e-11 m/s)
    s = Scenario(vx0=0.3, vy0=1.0, line_balls=8, runaway_flight=1e3, integrator=integrator)
    run = simulate(s, progress=False, record_section=True)
    sec = run.section[run.section["t"] < run.impacts["t"][0]]
    assert len(sec) >= 5 and np.all(sec["direction"] == 1) and np.all(sec["contacts"] == 0)
    assert np.array_equal(sec["line_ball"], np.arange(1, len(sec) + 1))
    gx, gy = s.g * s.sin_theta, -s.g * math.sqrt(1 - s.sin_theta**2)
    x_k = run.line_x[run.line_origin + sec["line_ball"]]
    t = (-s.vx0 + np.sqrt(s.vx0**2 + 2 * gx * x_k)) / gx
    assert np.allclose(sec["t"], t, rtol=0, atol=1e-12)
    assert np.allclose(sec["v_x"], s.vx0 + gx * t, rtol=0, atol=1e-11)
    assert np.allclose(sec["v_y"], s.vy0 + gy * t, rtol=0, atol=1e-11)
    assert np.allclose(sec["height"], s.vy0 * t + 0.5 * gy * t * t, rtol=0, atol=1e-12)
    assert np.all(sec["omega"] == 0.0)


@pytest.mark.parametrize("kw", [dict(), dict(e_n=0.2, sin_theta=0.06)],
                         ids=["hopping over the tops", "rolling over the tops"])
def test_section_agrees_between_gear_and_hybrid_at_small_dt(kw):
    # at dt/32: the hopping ball's crossings are sensitive to its earlier impacts (at dt/8 the
    # fourth crossing differs by 1.6e-3 of the interval, at dt/32 by 4e-5)
    dt = Scenario(**kw).dt_default / 32
    g, h = (simulate(Scenario(line_balls=8, integrator=i, dt=dt, **kw), progress=False,
                     record_section=True).section[:4] for i in ("gear", "hybrid"))
    assert len(g) == len(h) == 4
    for name in ("line_ball", "direction", "contacts"):
        assert np.array_equal(g[name], h[name])
    assert np.all(g["contacts"] == (0 if not kw else 1))  # in flight / in contact
    interval = np.diff(h["t"]).mean()
    assert np.abs(g["t"] - h["t"]).max() < 1e-3 * interval
    v = np.abs(h["v_x"]).mean()
    assert np.abs(g["v_x"] - h["v_x"]).max() < 1e-3 * v
    assert np.abs(g["v_y"] - h["v_y"]).max() < 1e-3 * v
    assert np.abs(g["omega"] - h["omega"]).max() * 0.01125 < 1e-3 * v  # omega R, R = 2.25 r
    assert np.abs(g["height"] - h["height"]).max() < 1e-3 * 5e-3  # 0.1 % of r


@pytest.mark.parametrize("integrator", ["gear", "verlet", "hybrid"])
@pytest.mark.parametrize("kw", [dict(sin_theta=0.06, line_balls=400),
                                # launched uphill out of the first valley: back over two
                                # tops, then down the line
                                dict(start="valley", vx0=-0.3, sin_theta=0.06,
                                     line_balls=40)],
                         ids=["down 400 line balls", "there and back"])
def test_section_recording_leaves_the_trajectory_unchanged_and_walks_the_line(integrator, kw):
    s = Scenario(integrator=integrator, **kw)
    off = simulate(s, progress=False)
    on = simulate(s, progress=False, record_section=True)
    assert off.section is None
    assert on.impacts.tobytes() == off.impacts.tobytes()
    assert on.windows.tobytes() == off.windows.tobytes() and on.final == off.final
    sec = on.section
    assert np.all(np.diff(sec["t"]) > 0)
    if s.line_balls == 400:
        assert len(sec) >= 400 > 256  # more rows than the table's first 256: it grew
    else:
        assert np.any(sec["direction"] < 0) and np.any(sec["direction"] > 0)  # there and back
    # a walk along the line: each crossing starts where the last one left the ball
    k, d = sec["line_ball"], sec["direction"]
    before = np.where(d > 0, k - 1, k)  # the gap the ball was in: [line_ball - 1, line_ball]
    after = np.where(d > 0, k, k - 1)
    assert before[0] == 0 and np.array_equal(before[1:], after[:-1])
    assert after[-1] == on.line_balls_passed


def test_section_and_unrecorded_impacts_survive_the_store_encoding():
    from bumpyline.codec import decode_record, encode_record

    # 40 line balls: a v̄ needs 20 after the transient (docs/model.md, "Regimes")
    run = simulate(Scenario(line_balls=40), progress=False, record_section=True)
    back = decode_record(run.scenario, *encode_record(run.record))
    assert back.tables["section"].dtype == run.section.dtype
    assert back.tables["section"].tobytes() == run.section.tobytes()
    quiet = simulate(Scenario(line_balls=40), progress=False, record_impacts=False)
    assert len(quiet.impacts) == 0 and math.isnan(quiet.impacts_per_line_ball)
    assert math.isfinite(run.mean_velocity)
    assert quiet.mean_velocity == pytest.approx(run.mean_velocity, rel=1e-12)
    back = decode_record(quiet.scenario, *encode_record(quiet.record))
    assert back.impacts_recorded is False


def test_a_first_compile_is_recognised(tmp_path):
    # the engine prints "compiling the kernel (once)" on a terminal when the kernel is not in
    # numba's cache: an empty cache directory says so; the suite's own (warm) cache does not
    import os
    import subprocess
    import sys

    from bumpyline.engine import _will_compile

    simulate(Scenario(line_balls=2), progress=False)
    assert not _will_compile(K.advance)
    code = ("from bumpyline import engine, _kernel; "
            "print(engine._will_compile(_kernel.advance))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}, check=True)
    assert out.stdout.strip() == "True"
