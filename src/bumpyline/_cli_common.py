"""What the parts of the `bumpyline` command share: the parser class, the exit statuses and
the options of a Scenario.  Imported by `bumpyline.cli` and the ``_cli_*`` parts; it imports
no part itself, so the command has no import cycle."""

from __future__ import annotations

import argparse
import dataclasses

from .scenario import ParameterError, Scenario

__all__ = ["Parser", "EXIT_USAGE", "EXIT_INTERRUPTED", "MODEL_OPTIONS", "ANALYSIS_OPTIONS",
           "add_scenario_options", "add_analysis_options", "analysis_from_args",
           "scenario_from_args", "check_workers", "field_help"]

#: Bad input of any kind: one line on stderr.
EXIT_USAGE = 2
#: Ctrl-C (128 + SIGINT, as a shell reports it): one line on stderr; completed runs are kept.
EXIT_INTERRUPTED = 130


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2."""

    def error(self, message):  # noqa: D102
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def field_help(name: str) -> str:
    """The default of a Scenario field, for --help."""
    for f in dataclasses.fields(Scenario):
        if f.name == name:
            return f"default {f.default!r}"
    return ""


# option name -> (Scenario field, type, help)
MODEL_OPTIONS = [
    ("--phi", "phi", float, "size ratio Phi = R/r"),
    ("--r", "r", float, "line-ball radius r, m"),
    ("--e-n", "e_n", float, "normal restitution e_n, in (0, 1]"),
    ("--mu", "mu", float, "Coulomb friction coefficient"),
    ("--k-n", "k_n", float, "normal spring constant, N/m"),
    ("--gamma-s", "gamma_s", float, "tangential damping, kg/s"),
    ("--rho", "rho", float, "density of the ball, kg/m^3"),
    ("--g", "g", float, "gravitational acceleration, m/s^2"),
    ("--seed", "seed", int, "seed of the disordered line"),
    ("--vx0", "vx0", float, "launch velocity along the line, m/s"),
    ("--vy0", "vy0", float, "launch velocity normal to the line, m/s"),
    ("--omega0", "omega0", float, "launch angular velocity, rad/s"),
    ("--lift0", "lift0", float, "launch height above just-contact on top of line ball 0, m "
     "(negative: an overlap)"),
    ("--dt", "dt", float, "timestep, s (default: min(t_c/50, tau_eff/10))"),
    ("--integrator", "integrator", str, "gear (the paper's), verlet, or hybrid (exact flights)"),
    ("--inertia", "inertia", str, "sphere or disc"),
    ("--line-balls", "line_balls", int, "stop after passing this many line balls"),
    ("--max-time", "max_time", float, "stop after this much simulated time, s"),
    ("--window", "window", int, "timesteps per averaging window"),
]

# option name -> (AnalysisSettings field, type, help): how the record is analysed
ANALYSIS_OPTIONS = [
    ("--transient-line-balls", "transient_line_balls", int,
     "line balls of transient (default 20)"),
    ("--drift-tol", "drift_tol", float, "relative drift of v_x that counts (default 0.05)"),
    ("--energy-tol", "energy_tol", float,
     "largest energy balance error, of the energy turned over (default 0.01)"),
]


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    """Options for every Scenario field; unset options keep the Scenario's defaults."""
    g = p.add_argument_group("model and run parameters (SI units; defaults: the paper's)")
    incl = g.add_mutually_exclusive_group()
    incl.add_argument("--sin-theta", type=float, help="sine of the inclination (default 0.08)")
    incl.add_argument("--theta-deg", type=float, help="inclination in degrees")
    space = g.add_mutually_exclusive_group()
    space.add_argument("--epsilon", type=float, help="regular gap / 2r (default 0)")
    space.add_argument("--epsilon-max", type=float, help="disordered line: gaps uniform in [0, max]")
    for opt, name, typ, text in MODEL_OPTIONS:
        g.add_argument(opt, dest=name, type=typ, help=f"{text} ({field_help(name)})")


def add_analysis_options(p: argparse.ArgumentParser) -> None:
    """Options of the analysis of the record (bumpyline.analysis.AnalysisSettings)."""
    g = p.add_argument_group("analysis of the record (docs/model.md)")
    for opt, name, typ, text in ANALYSIS_OPTIONS:
        g.add_argument(opt, dest=name, type=typ, help=text)


def analysis_from_args(args: argparse.Namespace):
    """The AnalysisSettings from parsed options (the defaults where none is given)."""
    from .analysis import AnalysisSettings

    kw = {name: getattr(args, name) for _, name, _, _ in ANALYSIS_OPTIONS
          if getattr(args, name, None) is not None}
    return AnalysisSettings(**kw)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the Scenario from parsed options (raises ParameterError on bad values)."""
    kw = {}
    for _, name, _, _ in MODEL_OPTIONS:
        v = getattr(args, name, None)
        if v is not None:
            kw[name] = v
    for name in ("sin_theta", "epsilon", "epsilon_max"):
        v = getattr(args, name, None)
        if v is not None:
            kw[name] = v
    if getattr(args, "theta_deg", None) is not None:
        return Scenario.from_theta_deg(args.theta_deg, **kw)
    return Scenario(**kw)


def check_workers(value):
    """--workers as given (None: all cores), refused below 1."""
    if value is not None and value < 1:
        raise ParameterError(f"--workers must be at least 1. Got {value} instead.")
    return value
