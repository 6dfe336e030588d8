"""Beyond the paper (1): how much does v̄ depend on the spring constant k_n?

The paper (sec. II) says k_n = 2e6 N/m gives "a collision time of the order of 1e-5 s"; with
its own masses (steel, R = Phi x 5 mm) the collision time is t_c = 2.6e-4 s at Phi = 1.5 and
longer for larger balls (`Scenario.collision_time`): a t_c of 1e-5 s would take k_n of order
1e9-1e10 N/m.  So we ask how v̄ changes with k_n from 2e6 to 2e9 N/m, for two inclinations in
region B (Phi = 2.25, epsilon = 0, e_n = 0.7, mu = 0.13):

* at the paper's fixed gamma_s = 100 kg/s;
* with gamma_s raised as sqrt(k_n / 2e6) x 100 kg/s.  Contact forces at a given impact
  velocity grow like sqrt(k_n M), so this keeps the slip velocity mu |F_n| / gamma_s below
  which F_s is viscous rather than Coulomb at the same value: F_s stays as close to true
  Coulomb friction as at k_n = 2e6 (the paper's requirement on gamma_s, sec. II).

The hybrid integrator makes stiff contacts affordable (its MD steps only cover contacts).
v̄ is the mean over the launch velocities that reach a steady state B: the preset's, or in
quick mode the 0.3 m/s launch alone (`launches`; both inclinations lie in mid-B, where v̄ does
not depend on the launch, and the stiff contacts make every run costly).
"""

from __future__ import annotations

import math

import numpy as np

from . import _common as common

KEY = "kn"
OUTPUTS = ("beyond_kn",)
TITLE = "Beyond the paper: v̄ against k_n"
CAPTION = ("Phi = 2.25, epsilon = 0, sin theta = 0.05 and 0.08; k_n = 2e6 ... 2e9 N/m; gamma_s = "
           "100 kg/s, or 100 sqrt(k_n / 2e6) kg/s.")
PAPER = ("The paper fixes k_n = 2e6 N/m and claims t_c ~ 1e-5 s; it does not study k_n. "
         "(An independent engine shows v̄ moving by several percent over 2e6-2e9 N/m at "
         "gamma_s = 100.)")
CLAIMS = ()

PHI = 2.25
SIN_THETAS = (0.05, 0.08)
MODES = ("gamma_s = 100 kg/s", "gamma_s ∝ sqrt(k_n)")


def gamma_s_for(k_n: float, mode: str) -> float:
    return 100.0 if mode == MODES[0] else 100.0 * math.sqrt(k_n / 2e6)


def launches(quick: bool) -> tuple:
    """Launch velocities, m/s: the preset's; in quick mode its middle one (0.3 m/s), near the
    steady v̄, which settles soonest."""
    p = common.preset(quick)
    return p.launches[1:2] if quick else p.launches


def _bases(quick, runner):
    p = common.preset(quick)
    return {(mode, kn): runner.scenario(phi=PHI, k_n=kn, gamma_s=gamma_s_for(kn, mode),
                                        line_balls=p.line_balls)
            for mode in MODES for kn in p.kn_values}


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as r:
        return [(s, False) for b in _bases(quick, r).values()
                for s in common.curve_scenarios(b, SIN_THETAS, launches(quick))]


def data(quick: bool = False, runner=None) -> dict:
    p = common.preset(quick)
    kn = np.array(p.kn_values)
    v = {}
    with common.borrowed(runner) as r:
        bases = _bases(quick, r)
        for mode in MODES:
            for s in SIN_THETAS:
                v[(mode, s)] = np.array([
                    common.velocity_curve(r, bases[(mode, x)], [s], launches(quick))["v"][0]
                    for x in kn])
    change = {key: float((vals[-1] - vals[0]) / vals[0]) for key, vals in v.items()}
    span = {key: common.rel_spread(vals) for key, vals in v.items()}
    from ..scenario import Scenario

    tc = {phi: Scenario(phi=phi).collision_time for phi in (1.5, 2.25, 3.0, 4.0)}
    # k_n that would give t_c = 1e-5 s (t_c ~ 1/sqrt(k_n) up to the damping)
    kn_for_1e5 = {phi: 2e6 * (t / 1e-5) ** 2 for phi, t in tc.items()}
    return {"figure": "beyond_kn", "quick": quick, "phi": PHI, "sin_thetas": list(SIN_THETAS),
            "k_n": kn, "modes": list(MODES), "v": v, "change": change, "span": span,
            "collision_time": tc, "kn_for_tc_1e-5": kn_for_1e5,
            "collision_time_kn": {x: Scenario(phi=PHI, k_n=x).collision_time for x in kn}}


def plot(data: dict, ax=None):
    fig, ax = common.new_axes(ax, figsize=(5.8, 4.2))
    for k, s in enumerate(data["sin_thetas"]):
        for mode, ls, mk in zip(data["modes"], ("-", "--"), ("o", "s")):
            vals = data["v"][(mode, s)]
            ax.plot(data["k_n"], vals / vals[0], ls=ls, marker=mk, color=f"C{k}", ms=4,
                    label=f"sin θ = {s:g}, {mode} (v̄ = {vals[0]:.3f} m/s at 2e6)")
    ax.set_xscale("log")
    ax.axhline(1.0, color="0.5", lw=0.6)
    ax.set_xlabel(r"$k_n$ (N/m)")
    ax.set_ylabel(r"$\bar v(k_n) / \bar v(2\cdot 10^6$ N/m$)$")
    ax.set_title(rf"Beyond the paper: $\bar v$ against $k_n$, $\Phi$ = {data['phi']:g}",
                 fontsize="medium")
    ax.legend(fontsize="x-small")
    return common.finish(fig, ax)


make = common.maker(data, plot, common.make_single, "beyond_kn", figsize=(5.8, 4.2))


def measured(data: dict) -> list[str]:
    lines = []
    for (mode, s), ch in data["change"].items():
        lines.append(f"sin theta = {s:g}, {mode}: v̄ changes by {100 * ch:+.1f} % from k_n = 2e6 to "
                     f"{data['k_n'][-1]:.0e} N/m (range over k_n {100 * data['span'][(mode, s)]:.1f} %).")
    tc = data["collision_time"]
    lines.append("Collision time at k_n = 2e6 N/m: " + ", ".join(
        f"Phi = {phi:g}: {1e6 * t:.0f} µs" for phi, t in tc.items())
        + f" -- {min(tc.values()) / 1e-5:.0f} to {max(tc.values()) / 1e-5:.0f} times the paper's "
          "1e-5 s; t_c = 1e-5 s would need k_n ≈ " + ", ".join(
            f"{k:.1e}" for k in data["kn_for_tc_1e-5"].values()) + " N/m.")
    return lines
