#!/usr/bin/env python3
"""LAMMPS reference runs for the bumpy-line model (Dippel, Batrouni & Wolf, PRE 1996).

One soft ball (radius R = phi*r, mass M = 4/3 pi R^3 rho, moment of inertia of a
*sphere* 2/5 M R^2) moves down a line of frozen balls of radius r whose centres
are at y = 0, x_k = k * 2r(1+epsilon).  The frame is the paper's: x along the
line (downhill), gravity (g sin theta, -g cos theta).

The model is mapped onto ``pair_style gran/hooke`` (no shear history, so no
tangential spring), see docs/lammps.md for the derivation:

    pair_style gran/hooke  k_n  0.0  gamma_n/M  gamma_s/M  mu  1
    fix freeze on the line balls  ->  meff = M for every ball/line contact
    no ``limit_damping``          ->  the normal force is not clipped at zero

Only the standard library is used, so this file runs outside the package's
environment too.  Usable as a module (``run_lammps``, ``restitution_test``,
``benchmark_ns_per_step``) and as a CLI::

    python benchmarks/lammps/lammps_ref.py --phi 2.25 --sin-theta 0.08 --n-line 40 --json
    python benchmarks/lammps/lammps_ref.py --restitution --json
    python benchmarks/lammps/lammps_ref.py --bench --n-line 40 --steps 20000 --repeat 3 --json

LAMMPS is run as one serial process (one MPI rank, OMP_NUM_THREADS=1).  The
binary is taken from $LAMMPS_BIN, else the first of lmp, lmp_serial, lmp_mpi on
PATH (Debian's ``lammps`` package installs /usr/bin/lmp).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

G = 9.81

__all__ = [
    "derived_parameters",
    "find_lammps",
    "lammps_version",
    "run_lammps",
    "restitution_test",
    "benchmark_ns_per_step",
]


# --------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------

def derived_parameters(phi=2.25, e_n=0.7, k_n=2e6, gamma_s=100.0, r=5e-3, rho=7800.0):
    """Ball mass, inertia, contact time, damping and the LAMMPS coefficients."""
    if not 0.0 < e_n <= 1.0:
        raise ValueError("e_n must be in (0, 1]")
    R = phi * r
    M = 4.0 / 3.0 * math.pi * R**3 * rho
    J = 0.4 * M * R**2
    w0 = math.sqrt(k_n / M)
    ln_e = math.log(e_n)
    beta = -ln_e * w0 / math.sqrt(math.pi**2 + ln_e**2)
    gamma_n = 2.0 * M * beta                     # kg/s, paper's convention
    t_c = math.pi / math.sqrt(w0**2 - beta**2)   # duration of a binary contact
    tau_s = 2.0 * M / (7.0 * gamma_s) if gamma_s > 0 else math.inf  # slip relaxation (sphere)
    dt_default = min(t_c / 50.0, tau_s / 10.0)
    return {
        "R": R,
        "M": M,
        "J": J,
        "w0": w0,
        "beta": beta,
        "gamma_n": gamma_n,
        "t_c": t_c,
        "tau_s": tau_s,
        "dt_default": dt_default,
        # LAMMPS gran/hooke coefficients are per unit effective mass (1/s);
        # with the partner frozen meff = M exactly.
        "lmp_gamma_n": gamma_n / M,   # = 2*beta
        "lmp_gamma_t": gamma_s / M,
    }


# --------------------------------------------------------------------------
# LAMMPS binary
# --------------------------------------------------------------------------

def find_lammps(binary=None):
    """Path of the LAMMPS executable (argument, $LAMMPS_BIN, lmp, lmp_serial, lmp_mpi)."""
    candidates = [binary] if binary else []
    if os.environ.get("LAMMPS_BIN"):
        candidates.append(os.environ["LAMMPS_BIN"])
    candidates += ["lmp", "lmp_serial", "lmp_mpi"]
    for c in candidates:
        p = shutil.which(c) if c else None
        if p:
            return p
    raise FileNotFoundError(
        "LAMMPS executable not found (apt-get install lammps, or set LAMMPS_BIN)"
    )


def _env():
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = "1"   # one rank (no mpirun), one thread
    return env


def lammps_version(binary=None):
    """Version string as printed by the binary, e.g. '29 Sep 2021 - Update 2'."""
    return _lammps_version(find_lammps(binary))


@functools.cache
def _lammps_version(exe):
    out = subprocess.run([exe, "-h"], capture_output=True, text=True, env=_env(),
                         stdin=subprocess.DEVNULL, timeout=60).stdout
    m = re.search(r"Simulator - (.+?)\s*\n", out)
    return m.group(1).strip() if m else "unknown"


def _run_deck(deck_path, workdir, binary=None, timeout=None):
    exe = find_lammps(binary)
    cmd = [exe, "-nocite", "-in", str(deck_path), "-log", "log.lammps", "-screen", "screen.txt"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, env=_env(),
                          stdin=subprocess.DEVNULL, timeout=timeout)
    wall = time.perf_counter() - t0
    log = Path(workdir, "log.lammps")
    text = log.read_text() if log.exists() else ""
    if proc.returncode != 0 or "ERROR" in text:
        tail = "\n".join((text or proc.stdout + proc.stderr).splitlines()[-30:])
        raise RuntimeError(f"LAMMPS failed (rc={proc.returncode}) in {workdir}:\n{tail}")
    return text, wall


_LOOP_RE = re.compile(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def _loop_times(log_text):
    """[(loop_time_s, steps, atoms)] for each run in the log."""
    return [(float(a), int(c), int(d)) for a, b, c, d in _LOOP_RE.findall(log_text)]


def _read_ave_time(path):
    rows = []
    for line in Path(path).read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        rows.append([float(v) for v in line.split()])
    return rows


# --------------------------------------------------------------------------
# input decks
# --------------------------------------------------------------------------

def _write_data(path, atoms, box, ntypes=2):
    """atoms: list of (type, diameter, density, x, y).  Atom 1 must be the moving ball."""
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = box
    lines = [
        "bumpyline: moving ball (type 2, id 1) on a line of frozen balls (type 1)",
        "",
        f"{len(atoms)} atoms",
        f"{ntypes} atom types",
        "",
        f"{xlo!r} {xhi!r} xlo xhi",
        f"{ylo!r} {yhi!r} ylo yhi",
        f"{zlo!r} {zhi!r} zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    for i, (t, d, dens, x, y) in enumerate(atoms, start=1):
        lines.append(f"{i} {t} {d!r} {dens!r} {x!r} {y!r} 0.0")
    Path(path).write_text("\n".join(lines) + "\n")


def _common_header(data_file, skin, p, k_n, mu, gamma_s, limit_damping, ball_mass):
    ld = " limit_damping" if limit_damping else ""
    # dampflag = 1 keeps the tangential damping; with gamma_s = 0 the tangential
    # force vanishes anyway.
    return f"""\
# generated by benchmarks/lammps/lammps_ref.py
units           si
dimension       2
boundary        f m p
atom_style      sphere
atom_modify     map array
comm_modify     vel yes
newton          off
read_data       {data_file}

# masses: sphere mass for the ball (2d LAMMPS still models spheres, set explicitly);
# the line balls are frozen, their mass never enters (meff = M).
set             atom 1 mass {ball_mass!r}
group           line type 1
group           ball type 2

pair_style      gran/hooke {k_n!r} 0.0 {p['lmp_gamma_n']!r} {p['lmp_gamma_t']!r} {mu!r} 1{ld}
pair_coeff      * *

neighbor        {skin!r} bin
neigh_modify    delay 0 every 1 check yes exclude type 1 1

fix             frz line freeze
fix             int ball nve/sphere
fix             e2d all enforce2d
"""


def _line_geometry(n_line, r, R, epsilon, extra_top):
    spacing = 2.0 * r * (1.0 + epsilon)
    xs = [k * spacing for k in range(n_line)]
    margin = R + r
    box = (
        (xs[0] - margin - r, xs[-1] + margin + r),
        (-r - 0.5 * r, R + r + extra_top),
        (-0.5 * r, 0.5 * r),
    )
    return spacing, xs, box


# --------------------------------------------------------------------------
# main reference run
# --------------------------------------------------------------------------

def run_lammps(phi=2.25, sin_theta=0.08, e_n=0.7, mu=0.13, k_n=2e6, gamma_s=100.0,
               r=5e-3, rho=7800.0, epsilon=0.0, n_line=40, vx0=0.3, vy0=0.0,
               omega0=0.0, dt=None, t_end=None, transient_balls=20, workdir=None,
               window=500, skin=None, end_margin_balls=4, snapshot_every=None,
               sample_every=1, binary=None, limit_damping=False, keep=None,
               timeout=None):
    """Run the moving ball down a line of ``n_line`` frozen balls in LAMMPS.

    Returns a dict with mean_velocity (m/s; mean of ``window``-step averages of
    v_x for windows whose mean x lies past line ball ``transient_balls`` and
    before the halt position), velocity_std (std of those window means), steps,
    simulated_time, wall_time (subprocess), loop_time (LAMMPS "Loop time"),
    ns_per_step (loop_time/steps), the windows themselves and run metadata.

    The run stops at ``t_end`` or when the ball centre passes
    x_{n_line-1-end_margin_balls} (``fix halt``), whichever comes first.
    Default dt = min(t_c/50, tau_s/10); default t_end = time to cross
    n_line-5 balls at 0.1 m/s.
    """
    if n_line < 3:
        raise ValueError("n_line must be >= 3")
    p = derived_parameters(phi, e_n, k_n, gamma_s, r, rho)
    R, M = p["R"], p["M"]
    if dt is None:
        dt = p["dt_default"]
    spacing = 2.0 * r * (1.0 + epsilon)
    if t_end is None:
        t_end = max(n_line - 5, 1) * spacing / 0.1
    nsteps = max(1, int(math.ceil(t_end / dt)))
    if skin is None:
        skin = r
    if window % sample_every:
        raise ValueError("window must be a multiple of sample_every")
    if snapshot_every is None:
        snapshot_every = window
    cos_theta = math.sqrt(1.0 - sin_theta**2)

    spacing, xs, box = _line_geometry(n_line, r, R, epsilon, extra_top=2.0 * R)
    x_halt = xs[max(0, n_line - 1 - end_margin_balls)]
    x_transient = xs[0] + transient_balls * spacing

    own_tmp = workdir is None
    wd = Path(tempfile.mkdtemp(prefix="bumpyline_lmp_")) if own_tmp else Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        atoms = [(2, 2.0 * R, rho, xs[0], R + r)]
        atoms += [(1, 2.0 * r, rho, x, 0.0) for x in xs]
        _write_data(wd / "line.data", atoms, box)
        nrep = window // sample_every
        deck = _common_header("line.data", skin, p, k_n, mu, gamma_s, limit_damping, M)
        deck += f"""
# gravity in the line frame: (g sin theta, -g cos theta)
fix             grav ball gravity {G!r} vector {sin_theta!r} {-cos_theta!r} 0.0

velocity        ball set {vx0!r} {vy0!r} 0.0 units box
set             atom 1 omega 0.0 0.0 {omega0!r}

variable        bx  equal x[1]
variable        by  equal y[1]
variable        bvx equal vx[1]
variable        bvy equal vy[1]
compute         om ball property/atom omegaz
variable        bom equal c_om[1]

# window averages of the ball's state ({window} steps, sampled every {sample_every})
fix             win ball ave/time {sample_every} {nrep} {window} v_bx v_bvx v_bvy file win.txt format " %.12g"
# instantaneous snapshots every {snapshot_every} steps
fix             snap ball ave/time {snapshot_every} 1 {snapshot_every} v_bx v_by v_bvx v_bvy v_bom file snap.txt format " %.12g"

# stop when the ball nears the end of the finite line
fix             stop ball halt {window} v_bx > {x_halt!r} error continue

timestep        {dt!r}
thermo_style    custom step time v_bx v_by v_bvx v_bvy v_bom
thermo_modify   norm no
thermo          0
run             {nsteps}
"""
        (wd / "in.line").write_text(deck)
        log, wall = _run_deck(wd / "in.line", wd, binary, timeout)
        loops = _loop_times(log)
        if not loops:
            raise RuntimeError(f"no 'Loop time' line in {wd / 'log.lammps'}")
        loop_time, steps, natoms = loops[-1]

        wins = _read_ave_time(wd / "win.txt") if (wd / "win.txt").exists() else []
        snaps = _read_ave_time(wd / "snap.txt") if (wd / "snap.txt").exists() else []
        sel = [w for w in wins if x_transient <= w[1] <= x_halt]
        vxs = [w[2] for w in sel]
        mean_v = statistics.fmean(vxs) if vxs else float("nan")
        std_v = statistics.stdev(vxs) if len(vxs) > 1 else float("nan")
        # displacement-based estimate over the same stretch, for cross-checking
        if len(sel) >= 2:
            v_disp = (sel[-1][1] - sel[0][1]) / ((sel[-1][0] - sel[0][0]) * dt)
        else:
            v_disp = float("nan")
        final = snaps[-1] if snaps else None
        result = {
            "engine": "lammps",
            "lammps_version": lammps_version(binary),
            "lammps_binary": find_lammps(binary),
            "phi": phi, "sin_theta": sin_theta, "e_n": e_n, "mu": mu, "k_n": k_n,
            "gamma_s": gamma_s, "r": r, "rho": rho, "epsilon": epsilon, "n_line": n_line,
            "vx0": vx0, "vy0": vy0, "omega0": omega0,
            "dt": dt, "t_end": t_end, "steps_requested": nsteps,
            "transient_balls": transient_balls, "window_steps": window,
            "sample_every": sample_every,
            "mean_velocity": mean_v,
            "velocity_std": std_v,
            "mean_velocity_displacement": v_disp,
            "n_windows": len(vxs),
            "steps": steps,
            "simulated_time": steps * dt,
            "halted": steps < nsteps,
            "x_transient": x_transient,
            "x_halt": x_halt,
            "final_state": (dict(zip(("step", "x", "y", "vx", "vy", "omega"), final))
                            if final else None),
            "wall_time": wall,
            "loop_time": loop_time,
            "ns_per_step": loop_time / steps * 1e9 if steps else float("nan"),
            "natoms": natoms,
            "derived": p,
            "limit_damping": limit_damping,
            "workdir": str(wd) if not own_tmp or keep else None,
        }
        if keep:
            result["windows"] = wins
        return result
    finally:
        if own_tmp and not keep:
            shutil.rmtree(wd, ignore_errors=True)


# --------------------------------------------------------------------------
# restitution check
# --------------------------------------------------------------------------

def restitution_test(phi=2.25, e_n=0.7, k_n=2e6, gamma_s=100.0, r=5e-3, rho=7800.0,
                     v_in=0.3, dt=None, dt_factor=50.0, limit_damping=False,
                     workdir=None, binary=None):
    """Head-on drop onto a single frozen ball, no gravity, mu = 0.

    Returns v_out/v_in measured after the contact ends, which must equal e_n
    for an unclipped linear spring-dashpot (up to the integration error).
    """
    p = derived_parameters(phi, e_n, k_n, gamma_s, r, rho)
    R, M = p["R"], p["M"]
    if dt is None:
        dt = p["t_c"] / dt_factor
    gap = 0.5 * v_in * dt            # first contact after half a step
    y0 = R + r + gap
    # run: approach + contact + a margin
    nsteps = int(math.ceil((gap / v_in + 2.0 * p["t_c"]) / dt)) + 10
    own_tmp = workdir is None
    wd = Path(tempfile.mkdtemp(prefix="bumpyline_lmp_e_")) if own_tmp else Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        box = ((-3 * R, 3 * R), (-2 * r, y0 + 4 * R), (-0.5 * r, 0.5 * r))
        atoms = [(2, 2.0 * R, rho, 0.0, y0), (1, 2.0 * r, rho, 0.0, 0.0)]
        _write_data(wd / "drop.data", atoms, box)
        deck = _common_header("drop.data", r, p, k_n, 0.0, gamma_s, limit_damping, M)
        deck += f"""
velocity        ball set 0.0 {-v_in!r} 0.0 units box
variable        by  equal y[1]
variable        bvx equal vx[1]
variable        bvy equal vy[1]
timestep        {dt!r}
thermo_style    custom step v_by v_bvx v_bvy
thermo_modify   norm no format float %.15g
thermo          0
run             {nsteps}
print           "FINAL_STATE ${{by}} ${{bvx}} ${{bvy}}"
"""
        (wd / "in.drop").write_text(deck)
        log, wall = _run_deck(wd / "in.drop", wd, binary)
        m = re.findall(r"^FINAL_STATE (\S+) (\S+) (\S+)", log, re.M)
        y, vx, vy = (float(v) for v in m[-1])
        if y <= R + r:
            raise RuntimeError("ball still in contact at the end of the restitution run")
        return {
            "e_n": e_n,
            "measured": vy / v_in,
            "rel_error": vy / v_in / e_n - 1.0,
            "v_in": v_in,
            "v_out": vy,
            "vx_out": vx,
            "dt": dt,
            "t_c_over_dt": p["t_c"] / dt,
            "limit_damping": limit_damping,
            "steps": nsteps,
        }
    finally:
        if own_tmp:
            shutil.rmtree(wd, ignore_errors=True)


# --------------------------------------------------------------------------
# timing
# --------------------------------------------------------------------------

def benchmark_ns_per_step(n_line=40, steps=20000, repeat=3, sample=True, binary=None, **kw):
    """Median LAMMPS ns/step ("Loop time"/steps) over ``repeat`` runs of ``steps`` steps.

    ``sample=True`` times the full reference deck (window averages sampled every
    step, as run_lammps does); ``sample=False`` uses snapshots only every 500
    steps (``sample_every=500``) to show the cost of the force loop alone.
    """
    p = derived_parameters(kw.get("phi", 2.25), kw.get("e_n", 0.7), kw.get("k_n", 2e6),
                           kw.get("gamma_s", 100.0), kw.get("r", 5e-3), kw.get("rho", 7800.0))
    dt = kw.pop("dt", None) or p["dt_default"]
    runs = []
    for _ in range(repeat):
        res = run_lammps(n_line=n_line, dt=dt, t_end=steps * dt * (1 - 1e-9),
                         sample_every=1 if sample else 500, binary=binary, **kw)
        runs.append(res)
    ns = sorted(r_["ns_per_step"] for r_ in runs)
    return {
        "n_line": n_line,
        "steps": runs[0]["steps"],
        "sample_every_step": sample,
        "ns_per_step_median": statistics.median(ns),
        "ns_per_step_all": ns,
        "wall_time_all": [r_["wall_time"] for r_ in runs],
        "lammps_version": runs[0]["lammps_version"],
    }


# --------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------

def _main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--phi", type=float, default=2.25)
    ap.add_argument("--sin-theta", type=float, default=0.08)
    ap.add_argument("--e-n", type=float, default=0.7)
    ap.add_argument("--mu", type=float, default=0.13)
    ap.add_argument("--k-n", type=float, default=2e6)
    ap.add_argument("--gamma-s", type=float, default=100.0)
    ap.add_argument("--r", type=float, default=5e-3)
    ap.add_argument("--rho", type=float, default=7800.0)
    ap.add_argument("--epsilon", type=float, default=0.0)
    ap.add_argument("--n-line", type=int, default=40)
    ap.add_argument("--vx0", type=float, default=0.3)
    ap.add_argument("--vy0", type=float, default=0.0)
    ap.add_argument("--omega0", type=float, default=0.0)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--transient-balls", type=int, default=20)
    ap.add_argument("--window", type=int, default=500)
    ap.add_argument("--workdir", default=None, help="keep deck, log and outputs here")
    ap.add_argument("--limit-damping", action="store_true",
                    help="clip the normal force at zero (NOT the paper's model)")
    ap.add_argument("--lammps", default=None, help="LAMMPS executable")
    ap.add_argument("--restitution", action="store_true",
                    help="head-on drop test: measured v_out/v_in vs e_n")
    ap.add_argument("--bench", action="store_true", help="median ns/step of short runs")
    ap.add_argument("--steps", type=int, default=20000, help="steps per --bench run")
    ap.add_argument("--repeat", type=int, default=3, help="runs per --bench")
    ap.add_argument("--no-sample", action="store_true",
                    help="--bench without per-step sampling of the ball state")
    ap.add_argument("--json", action="store_true", help="print JSON")
    a = ap.parse_args(argv)

    if a.restitution:
        out = {"lammps_version": lammps_version(a.lammps), "runs": []}
        for fac in (50.0, 200.0, 1000.0):
            out["runs"].append(restitution_test(phi=a.phi, e_n=a.e_n, k_n=a.k_n,
                                                gamma_s=a.gamma_s, r=a.r, rho=a.rho,
                                                dt_factor=fac, limit_damping=a.limit_damping,
                                                binary=a.lammps))
    elif a.bench:
        out = benchmark_ns_per_step(n_line=a.n_line, steps=a.steps, repeat=a.repeat,
                                    sample=not a.no_sample, binary=a.lammps, phi=a.phi,
                                    sin_theta=a.sin_theta, e_n=a.e_n, mu=a.mu, k_n=a.k_n,
                                    gamma_s=a.gamma_s, r=a.r, rho=a.rho, epsilon=a.epsilon,
                                    dt=a.dt)
    else:
        out = run_lammps(phi=a.phi, sin_theta=a.sin_theta, e_n=a.e_n, mu=a.mu, k_n=a.k_n,
                         gamma_s=a.gamma_s, r=a.r, rho=a.rho, epsilon=a.epsilon,
                         n_line=a.n_line, vx0=a.vx0, vy0=a.vy0, omega0=a.omega0, dt=a.dt,
                         t_end=a.t_end, transient_balls=a.transient_balls,
                         workdir=a.workdir, window=a.window, binary=a.lammps,
                         limit_damping=a.limit_damping)
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        if a.restitution:
            for r_ in out["runs"]:
                print(f"t_c/dt={r_['t_c_over_dt']:7.1f}  v_out/v_in={r_['measured']:.6f}"
                      f"  (e_n={r_['e_n']}, rel.err {r_['rel_error']:+.2e})")
        elif a.bench:
            print(f"n_line={out['n_line']}  {out['ns_per_step_median']:.0f} ns/step "
                  f"(median of {len(out['ns_per_step_all'])} x {out['steps']} steps)")
        else:
            print(f"mean_velocity={out['mean_velocity']:.5f} m/s  std={out['velocity_std']:.5f}"
                  f"  windows={out['n_windows']}  steps={out['steps']}"
                  f"  t={out['simulated_time']:.3f} s  {out['ns_per_step']:.0f} ns/step"
                  f"  halted={out['halted']}")
    return 0


if __name__ == "__main__":
    sys.exit(_main())
