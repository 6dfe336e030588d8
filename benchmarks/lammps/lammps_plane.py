#!/usr/bin/env python3
"""LAMMPS reference runs for the 3D model: a sphere on an inclined plane of frozen spheres.

The same mapping as the 2D deck (docs/lammps.md; `lammps_ref.py`), in 3D:

    pair_style gran/hooke  k_n  0.0  gamma_n/M  gamma_s/M  mu  1
    fix freeze on the plane's spheres  ->  meff = M for every ball/plane contact
    no ``limit_damping``               ->  the normal force is not clipped at zero
    fix nve/sphere (3D: J = 2/5 M R^2), fix gravity along (sin theta, 0, -cos theta)

The plane is a periodic box in x and y holding a whole number of the lattice's rectangular
cells (square: a x a, one sphere; triangular: a x a sqrt(3), two spheres), with a lattice
vector along the box's x.  A perfect lattice is the same whatever the number of cells, so the
box is only as large as LAMMPS's ghost communication wants (docs/plane.md, "LAMMPS").

A disordered plane (bumpyline's random planes, e.g. the dense one, docs/plane.md) is passed
as its tile: `plane` = {"centres": [(x, y), ...], "origin": (x0, y0), "size": (lx, ly)} (m,
`bumpyline.plane.Tile`'s centres, origin and rectangle), which becomes the periodic box
[x0, x0 + lx) x [y0, y0 + ly) itself, sphere 0 at the origin (the ball starts above it).

A lattice turned by alpha to the slope (bumpyline's `alpha_deg`) is run in the lattice's own
frame: the box stays the lattice's periodic cell, and the slope turns by -alpha instead
(gravity g (sin theta cos alpha, -sin theta sin alpha, -cos theta); the slope's axes are
e_x = (cos alpha, -sin alpha, 0) and e_y = (sin alpha, cos alpha, 0)), which is the same
physics: a rotated lattice in a rectangular box would not be periodic.  The ball starts just
in contact above plane sphere 0, offset by y0 along e_y, with velocity vx0 along e_x;
positions, velocities and the stop at `spacings` spacings are measured along e_x and e_y.

Usable as a module (``run_lammps_plane``) and as a CLI::

    python benchmarks/lammps/lammps_plane.py --lattice triangular --phi 2.25 --sin-theta 0.08 \
        --spacings 300 --json

Only the standard library is used (like lammps_ref.py, whose binary and deck helpers it uses).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lammps_ref as L  # noqa: E402

__all__ = ["run_lammps_plane", "plane_dt_default", "batch_mean_se"]


def plane_dt_default(lattice, phi=2.25, e_n=0.7, k_n=2e6, gamma_s=100.0, r=5e-3, rho=7800.0):
    """LAMMPS's dt on the plane: min(t_c/50, tau_s/(10 n_c), tau_n/(10 n_c)), s.

    n_c = 3 on the triangular lattice, 4 on the square one and on a disordered plane.  This
    was bumpyline's first 3D rule; bumpyline's default is now the fastest damped mode of the
    deepest pocket (docs/plane.md, "The timestep"), within 7 % of this at Phi = 2.25, so the
    two engines run independent discretisations of the same model.
    """
    p = L.derived_parameters(phi, e_n, k_n, gamma_s, r, rho)
    nc = 3 if lattice == "triangular" else 4
    tau_n = 1.0 / p["lmp_gamma_n"] if p["lmp_gamma_n"] > 0 else math.inf  # M / gamma_n
    return min(p["t_c"] / 50.0, p["tau_s"] / (10.0 * nc), tau_n / (10.0 * nc))


def batch_mean_se(t, pos, batches=10):
    """Mean velocity (pos[-1] - pos[0]) / (t[-1] - t[0]) and its standard error by batch
    means: the velocities (displacement / duration) of `batches` consecutive blocks."""
    n = len(t)
    if n < 2:
        return float("nan"), float("nan")
    mean = (pos[-1] - pos[0]) / (t[-1] - t[0])
    if n < 2 * batches + 1:
        return mean, float("inf")
    edges = [round(i * (n - 1) / batches) for i in range(batches + 1)]
    bm = [(pos[b] - pos[a]) / (t[b] - t[a]) for a, b in zip(edges[:-1], edges[1:])]
    return mean, statistics.stdev(bm) / math.sqrt(batches)


def _plane_cells(lattice, a):
    """Rectangular cell (lx, ly) of the lattice at alpha = 0 and its sphere positions."""
    if lattice == "square":
        return a, a, [(0.0, 0.0)]
    return a, a * math.sqrt(3.0), [(0.0, 0.0), (0.5 * a, 0.5 * math.sqrt(3.0) * a)]


def run_lammps_plane(lattice="triangular", phi=2.25, sin_theta=0.08, e_n=0.7, mu=0.13,
                     k_n=2e6, gamma_s=100.0, r=5e-3, rho=7800.0, epsilon=0.0, y0=5e-4,
                     vx0=0.3, dt=None, spacings=300, transient_spacings=20, window=500,
                     t_end=None, skin=None, workdir=None, binary=None, timeout=None,
                     keep=False, alpha_deg=0.0, plane=None):
    """Run the ball down the plane in LAMMPS until x passes `spacings` spacings.

    Returns a dict: mean_velocity_x = the displacement over the time between the first
    snapshot (every `window` steps) past `transient_spacings` spacings and the last one, its
    batch-means standard error (the velocities of 10 consecutive blocks), mean_velocity_y,
    the final unwrapped position, steps, simulated_time, wall_time, loop_time, ns_per_step,
    natoms, and the run's parameters; x, y and the velocities are along the slope's axes
    (the module docstring: `alpha_deg` turns the slope against the lattice).  With `plane`
    (a disordered tile, the module docstring) `lattice` is only the label "disordered".
    """
    p = L.derived_parameters(phi, e_n, k_n, gamma_s, r, rho)
    R, M = p["R"], p["M"]
    reach = R + r
    a = 2.0 * r * (1.0 + epsilon)
    if dt is None:
        dt = plane_dt_default(lattice, phi, e_n, k_n, gamma_s, r, rho)
    if t_end is None:
        t_end = spacings * a / 0.03  # a generous bound; the run halts at x_stop
    nsteps = max(1, int(math.ceil(t_end / dt)))
    if skin is None:
        skin = r
    if plane is not None:
        if alpha_deg != 0.0:
            raise ValueError("a disordered plane is isotropic: alpha_deg must be 0")
        x0b, y0b = (float(v) for v in plane["origin"])
        lx, ly = (float(v) for v in plane["size"])
        nx = ny = 1
        cx, cy, basis = lx, ly, [(float(x), float(y)) for x, y in plane["centres"]]
    else:
        cx, cy, basis = _plane_cells(lattice, a)
        # the box spans at least 3 (R + r) + skin each way (few ghost images, no self-contact)
        nx = max(3, math.ceil((3.0 * reach + skin) / cx))
        ny = max(2, math.ceil((3.0 * reach + skin) / cy))
        lx, ly = nx * cx, ny * cy
        x0b, y0b = -0.25 * a, -0.25 * a  # the box corner; sphere 0 at the origin
    cos_t = math.sqrt(1.0 - sin_theta**2)
    ca, sa = math.cos(math.radians(alpha_deg)), math.sin(math.radians(alpha_deg))
    z0 = math.sqrt(reach * reach - y0 * y0)
    x_stop = spacings * a
    x_tr = transient_spacings * a

    own_tmp = workdir is None
    wd = Path(tempfile.mkdtemp(prefix="bumpyline_lmp3d_")) if own_tmp else Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        atoms = [(2, 2.0 * R, rho, y0 * sa, y0 * ca, z0)]  # y0 along e_y
        for i in range(nx):
            for j in range(ny):
                for bx, by in basis:
                    atoms.append((1, 2.0 * r, rho, i * cx + bx, j * cy + by, 0.0))
        zlo, zhi = -2.0 * r, reach + 4.0 * R
        lines = ["bumpyline 3D: moving ball (type 2, id 1) on a plane of frozen spheres "
                 "(type 1)", "", f"{len(atoms)} atoms", "2 atom types", "",
                 f"{x0b!r} {x0b + lx!r} xlo xhi", f"{y0b!r} {y0b + ly!r} ylo yhi",
                 f"{zlo!r} {zhi!r} zlo zhi", "", "Atoms # sphere", ""]
        for k, (t, d, dens, x, y, z) in enumerate(atoms, start=1):
            lines.append(f"{k} {t} {d!r} {dens!r} {x!r} {y!r} {z!r}")
        (wd / "plane.data").write_text("\n".join(lines) + "\n")
        deck = f"""\
# generated by benchmarks/lammps/lammps_plane.py
units           si
dimension       3
boundary        p p m
atom_style      sphere
atom_modify     map array
comm_modify     vel yes
newton          off
read_data       plane.data

# the ball's mass set explicitly (a sphere); the plane is frozen, its mass never enters
set             atom 1 mass {M!r}
group           plane type 1
group           ball type 2

pair_style      gran/hooke {k_n!r} 0.0 {p['lmp_gamma_n']!r} {p['lmp_gamma_t']!r} {mu!r} 1
pair_coeff      * *

neighbor        {skin!r} bin
neigh_modify    delay 0 every 1 check yes exclude type 1 1

fix             frz plane freeze
fix             int ball nve/sphere
fix             grav ball gravity {L.G!r} vector {sin_theta * ca!r} {-sin_theta * sa!r} {-cos_t!r}

velocity        ball set {vx0 * ca!r} {-vx0 * sa!r} 0.0 units box
set             atom 1 omega 0.0 0.0 0.0

# along the slope's axes e_x = (cos alpha, -sin alpha), e_y = (sin alpha, cos alpha)
compute         pu ball property/atom xu yu
variable        bx  equal {ca!r}*c_pu[1][1]-({sa!r})*c_pu[1][2]
variable        by  equal {sa!r}*c_pu[1][1]+{ca!r}*c_pu[1][2]
variable        bz  equal z[1]
variable        bvx equal {ca!r}*vx[1]-({sa!r})*vy[1]
variable        bvy equal {sa!r}*vx[1]+{ca!r}*vy[1]

# snapshots of the unwrapped position every {window} steps: v = displacement / time
fix             snap ball ave/time {window} 1 {window} v_bx v_by v_bvx v_bvy file snap.txt format " %.12g"
fix             stop ball halt {window} v_bx > {x_stop!r} error continue

timestep        {dt!r}
thermo_style    custom step time v_bx v_by v_bz v_bvx v_bvy
thermo_modify   norm no
thermo          0
run             {nsteps}
print           "FINAL_STATE ${{bx}} ${{by}} ${{bz}} ${{bvx}} ${{bvy}}"
"""
        (wd / "in.plane").write_text(deck)
        log, wall = L._run_deck(wd / "in.plane", wd, binary, timeout)
        loops = L._loop_times(log)
        if not loops:
            raise RuntimeError(f"no 'Loop time' line in {wd / 'log.lammps'}")
        loop_time, steps, natoms = loops[-1]
        snaps = L._read_ave_time(wd / "snap.txt") if (wd / "snap.txt").exists() else []
        sel = [w for w in snaps if x_tr <= w[1] <= x_stop]
        ts = [w[0] * dt for w in sel]
        vx_mean, vx_se = batch_mean_se(ts, [w[1] for w in sel])
        vy_mean, vy_se = batch_mean_se(ts, [w[2] for w in sel])
        import re

        m = re.findall(r"^FINAL_STATE (\S+) (\S+) (\S+) (\S+) (\S+)", log, re.M)
        final = dict(zip(("x", "y", "z", "vx", "vy"), (float(v) for v in m[-1]))) if m else None
        return {
            "engine": "lammps",
            "lammps_version": L.lammps_version(binary),
            "lattice": lattice, "phi": phi, "sin_theta": sin_theta, "e_n": e_n, "mu": mu,
            "k_n": k_n, "gamma_s": gamma_s, "r": r, "rho": rho, "epsilon": epsilon, "y0": y0,
            "alpha_deg": alpha_deg,
            "vx0": vx0, "dt": dt, "spacings": spacings,
            "transient_spacings": transient_spacings, "window_steps": window,
            "mean_velocity_x": vx_mean, "mean_velocity_x_se": vx_se,
            "mean_velocity_y": vy_mean, "mean_velocity_y_se": vy_se,
            "n_snapshots": len(sel), "steps": steps, "simulated_time": steps * dt,
            "halted": steps < nsteps, "final_state": final, "box": [lx, ly],
            "cells": [nx, ny], "natoms": natoms, "wall_time": wall, "loop_time": loop_time,
            "ns_per_step": loop_time / steps * 1e9 if steps else float("nan"),
            "workdir": str(wd) if not own_tmp or keep else None,
        }
    finally:
        if own_tmp and not keep:
            shutil.rmtree(wd, ignore_errors=True)


def _main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lattice", choices=("square", "triangular"), default="triangular")
    ap.add_argument("--plane", metavar="FILE.json", default=None,
                    help="a disordered tile instead of a lattice: JSON with centres, origin "
                         "and size (m; the module docstring)")
    ap.add_argument("--phi", type=float, default=2.25)
    ap.add_argument("--sin-theta", type=float, default=0.08)
    ap.add_argument("--e-n", type=float, default=0.7)
    ap.add_argument("--mu", type=float, default=0.13)
    ap.add_argument("--epsilon", type=float, default=0.0)
    ap.add_argument("--y0", type=float, default=5e-4)
    ap.add_argument("--vx0", type=float, default=0.3)
    ap.add_argument("--alpha-deg", type=float, default=0.0,
                    help="the lattice turned by this angle to the slope, degrees")
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--spacings", type=int, default=300)
    ap.add_argument("--transient-spacings", type=int, default=20)
    ap.add_argument("--workdir", default=None)
    ap.add_argument("--lammps", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    plane = None
    if a.plane is not None:
        with open(a.plane) as fh:
            plane = json.load(fh)
    out = run_lammps_plane(lattice="disordered" if plane else a.lattice, plane=plane, phi=a.phi, sin_theta=a.sin_theta, e_n=a.e_n,
                           mu=a.mu, epsilon=a.epsilon, y0=a.y0, vx0=a.vx0, dt=a.dt,
                           spacings=a.spacings, transient_spacings=a.transient_spacings,
                           workdir=a.workdir, binary=a.lammps, alpha_deg=a.alpha_deg)
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"v_x = {out['mean_velocity_x']:.5f} +- {out['mean_velocity_x_se']:.5f} m/s  "
              f"v_y = {out['mean_velocity_y']:.5f}  steps={out['steps']}  "
              f"t={out['simulated_time']:.2f} s  {out['ns_per_step']:.0f} ns/step  "
              f"wall={out['wall_time']:.1f} s  final={out['final_state']}")
    return 0


if __name__ == "__main__":
    sys.exit(_main())
