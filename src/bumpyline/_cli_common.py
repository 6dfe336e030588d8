"""What the parts of the `bumpyline` command share: the parser class, the exit statuses and
the options of a Scenario.  Imported by `bumpyline.cli` and the ``_cli_*`` parts; it imports
no part itself, so the command has no import cycle."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import stat
import tempfile
from pathlib import Path

from .scenario import ParameterError, Scenario

__all__ = ["Parser", "EXIT_USAGE", "EXIT_INTERRUPTED", "MODEL_OPTIONS", "ANALYSIS_OPTIONS",
           "PLANE_OPTIONS", "option_of",
           "add_scenario_options", "add_analysis_options", "analysis_from_args",
           "scenario_from_args", "check_workers", "field_help", "MAX_WORKERS_PER_CORE",
           "Output", "check_outputs", "check_out_dir", "check_store_path", "check_store_name_option", "plot_suffixes", "CSV_SUFFIXES",
           "NETCDF_SUFFIXES", "XYZ_SUFFIXES", "print_json", "print_notes", "UsageError"]

#: Bad input of any kind: one line on stderr.
EXIT_USAGE = 2
#: Ctrl-C (128 + SIGINT, as a shell reports it): one line on stderr; completed runs are kept.
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A command line argparse refuses: `bumpyline`'s ``main`` prints it and returns 2."""


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error raises `UsageError` (one line, exit status 2 from ``main``)
    instead of calling ``sys.exit``, and a negative number in any float notation (-3e-4,
    -.5, -1_000, -inf) is a value, not an option (argparse's own pattern knows only -3 and
    -3.5; the parser has no option that looks like a number)."""

    NEGATIVE_NUMBER = re.compile(
        r"^-(?:(?:[0-9][0-9_]*\.?[0-9_]*|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9_]+)?"
        r"|inf|infinity|nan)$", re.IGNORECASE)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self.NEGATIVE_NUMBER  # argparse's own, replaced

    def error(self, message):  # noqa: D102
        raise UsageError(f"{self.prog}: error: {message}")


def print_json(obj) -> None:
    """Print `obj` as JSON through the package's one sanitiser (NaN and inf as null), so that
    every ``--json`` of every command is JSON."""
    from ._json import jsonable

    print(json.dumps(jsonable(obj), indent=2, allow_nan=False))


def print_notes(notes) -> None:
    """Print a result's notes below its row of a table, one a line, indented by 8."""
    for note in notes:
        print(f"{'':8}note: {note}")


def field_help(name: str) -> str:
    """The default of a Scenario field, for --help."""
    for f in dataclasses.fields(Scenario):
        if f.name == name:
            return f"default {f.default!r}"
    return ""


# (Scenario field, type, help): the option of field f_g is --f-g
MODEL_OPTIONS = [
    ("phi", float, "size ratio Phi = R/r"),
    ("r", float, "line-ball radius r, m"),
    ("e_n", float, "normal restitution e_n, in (0, 1]"),
    ("mu", float, "Coulomb friction coefficient"),
    ("k_n", float, "normal spring constant, N/m"),
    ("gamma_s", float, "tangential damping, kg/s"),
    ("rho", float, "density of the ball, kg/m^3"),
    ("g", float, "gravitational acceleration, m/s^2"),
    ("seed", int, "seed of the disordered line or plane"),
    ("vx0", float, "launch velocity along the line, m/s"),
    ("vy0", float, "launch velocity normal to the line, m/s"),
    ("omega0", float, "launch angular velocity, rad/s"),
    ("lift0", float, "launch height above just-contact on top of line ball 0, m "
     "(negative: an overlap)"),
    ("dt", float, "timestep, s (default: min(t_c/50, tau_eff/10))"),
    ("integrator", str, "gear (the paper's), verlet, hybrid (exact flights), "
     "or event (event-driven: instantaneous collisions; docs/event.md)"),
    ("event_speed", float, "event only: an approach faster than this is an "
     "instantaneous collision, slower ones soft contacts, m/s (None: 0.1)"),
    ("beta0", float, "event only: tangential restitution of a sticking collision, in "
     "[-1, 1] (None: -exp(-t_c/tau_s), the soft model's)"),
    ("inertia", str, "sphere or disc"),
    ("line_balls", int, "stop after passing this many line balls"),
    ("max_time", float, "stop after this much simulated time, s"),
    ("window", int, "timesteps per averaging window"),
]

# (Scenario field, type, help): the plane (--geometry plane; docs/plane.md)
PLANE_OPTIONS = [
    ("lattice", str, "the plane's lattice: square or triangular (default "
     "triangular; none with --coverage)"),
    ("alpha_deg", float, "rotation of the lattice to the slope, degrees, in "
     "[0, 90) (default 0)"),
    ("coverage", float, "the disordered plane: the fraction of it covered by "
     "the spheres, drawn from --seed (up to 0.53 with --packing rsa, 0.85 with dense)"),
    ("packing", str, "how the disordered plane is made: rsa (random sequential "
     "addition, sparse; the default up to 0.53) or dense (a relaxed random monolayer; the "
     "default above)"),
    ("y0", float, "lateral offset of the launch on the plane, m (default 5e-4)"),
    ("vz0", float, "launch velocity along the plane's normal, m/s (default 0)"),
    ("runaway_hop", float, "a flight higher than this many R above R + r "
     "is a runaway (default 1)"),
    ("tile_length", float, "the disordered plane's tile along x, m "
     "(default 1024 sphere diameters)"),
    ("tile_width", float, "the disordered plane's tile across, m (default 64 "
     "sphere diameters)"),
]

# (AnalysisSettings field, type, help): how the record is analysed
ANALYSIS_OPTIONS = [
    ("transient_line_balls", int,
     "line balls of transient (default 20)"),
    ("drift_tol", float, "relative drift of v_x that counts (default 0.05)"),
    ("energy_tol", float,
     "largest energy balance error, of the energy turned over (default 0.01)"),
]


def option_of(name: str) -> str:
    """The command-line option of a Scenario or AnalysisSettings field: --f-g of f_g."""
    return "--" + name.replace("_", "-")


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    """Options for every Scenario field; unset options keep the Scenario's defaults."""
    g = p.add_argument_group("model and run parameters (SI units; defaults: the paper's)")
    incl = g.add_mutually_exclusive_group()
    incl.add_argument("--sin-theta", type=float, help="sine of the inclination (default 0.08)")
    incl.add_argument("--theta-deg", type=float, help="inclination in degrees")
    space = g.add_mutually_exclusive_group()
    space.add_argument("--epsilon", type=float, help="regular gap / 2r (default 0)")
    space.add_argument("--epsilon-max", type=float, help="disordered line: gaps uniform in [0, max]")
    for name, typ, text in MODEL_OPTIONS:
        opt = option_of(name)
        if name == "omega0":  # one value on the line, three on the plane
            g.add_argument(opt, dest=name, type=typ, nargs="+", metavar="W",
                           help=f"{text}: about z on the line; omega_x omega_y omega_z on the "
                                f"plane ({field_help(name)})")
            continue
        g.add_argument(opt, dest=name, type=typ, help=f"{text} ({field_help(name)})")
    pl = p.add_argument_group("the plane (3D; docs/plane.md): a sphere on an inclined plane "
                              "of fixed spheres; --line-balls counts spacings 2r(1+epsilon) "
                              "along x, --vy0 is lateral")
    pl.add_argument("--geometry", choices=("line", "plane"),
                    help="line (the paper's, default) or plane")
    for name, typ, text in PLANE_OPTIONS:
        pl.add_argument(option_of(name), dest=name, type=typ, help=text)


def add_analysis_options(p: argparse.ArgumentParser) -> None:
    """Options of the analysis of the record (bumpyline.analysis.AnalysisSettings)."""
    g = p.add_argument_group("analysis of the record (docs/model.md)")
    for name, typ, text in ANALYSIS_OPTIONS:
        g.add_argument(option_of(name), dest=name, type=typ, help=text)


def analysis_from_args(args: argparse.Namespace):
    """The AnalysisSettings from parsed options (the defaults where none is given)."""
    from .analysis import AnalysisSettings

    kw = {name: getattr(args, name) for name, _, _ in ANALYSIS_OPTIONS
          if getattr(args, name, None) is not None}
    return AnalysisSettings(**kw)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the Scenario from parsed options (raises ParameterError on bad values)."""
    names = ([n for n, _, _ in MODEL_OPTIONS] + ["sin_theta", "epsilon", "epsilon_max", "geometry"]
             + [n for n, _, _ in PLANE_OPTIONS])
    kw = {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
    if "omega0" in kw:
        w = kw["omega0"]
        if len(w) not in (1, 3):
            raise ParameterError(f"--omega0 takes one value (the line: about z) or three (the "
                                 f"plane: omega_x omega_y omega_z). Got {len(w)} instead.")
        kw["omega0"] = w[0] if len(w) == 1 else tuple(w)
    if getattr(args, "theta_deg", None) is not None:
        return Scenario.from_theta_deg(args.theta_deg, **kw)
    return Scenario(**kw)


#: --workers is refused beyond this many worker processes per core: the runs are CPU-bound,
#: so more processes than cores only share them, at about 100 MB of memory each (docs/sweeps.md).
MAX_WORKERS_PER_CORE = 4


def check_workers(value):
    """--workers as given (None: all cores), refused below 1 and above
    `MAX_WORKERS_PER_CORE` times the cores this process may use."""
    if value is None:
        return value
    try:
        cores = max(1, len(os.sched_getaffinity(0)))  # as bumpyline.sweep.default_workers
    except AttributeError:  # pragma: no cover - not Linux
        cores = max(1, os.cpu_count() or 1)
    most = MAX_WORKERS_PER_CORE * cores
    if not 1 <= value <= most:
        raise ParameterError(
            f"--workers must be an int in the range [1, {most}] ({MAX_WORKERS_PER_CORE} per "
            f"core, {cores} cores here: the runs are CPU-bound). Got {value} instead.")
    return value


# ---------------------------------------------------------------------- outputs
#: What the text writers produce, by the suffix a file name may have.
CSV_SUFFIXES = (".csv", ".txt")
NETCDF_SUFFIXES = (".nc", ".nc3", ".cdf", ".netcdf")
XYZ_SUFFIXES = (".xyz", ".extxyz")


def plot_suffixes() -> tuple[str, ...]:
    """The suffixes matplotlib can write (it picks the format from the suffix)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple("." + ext for ext in sorted(FigureCanvasBase.get_supported_filetypes()))


@dataclasses.dataclass(frozen=True)
class Output:
    """One file a command will write: the option that names it, the path, the suffixes its
    writer produces (None: any name), and whether a device or pipe (/dev/stdout) will do."""

    option: str
    path: str | None
    suffixes: tuple[str, ...] | None = None
    stream_ok: bool = False


def _writable_dir(directory: Path, option: str, value: str) -> None:
    """Refuse a directory this process cannot create files in: a file is made and removed
    (os.access would ask the permission bits, which root ignores and read-only mounts and
    /proc defeat)."""
    try:
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".bumpyline-probe-")
    except OSError as exc:
        raise ParameterError(f"{option} {value!r}: cannot write in the directory "
                             f"{str(directory)!r} ({exc.strerror or exc}).") from None
    os.close(fd)
    os.unlink(probe)


def _check_output(o: Output) -> None:
    value = o.path
    if value == "" or (isinstance(value, str) and not value.strip()):
        raise ParameterError(f"{o.option} needs a file name. Got {value!r} instead.")
    p = Path(value)
    try:
        st = p.stat()
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise ParameterError(f"{o.option} {value!r}: {exc.strerror or exc}.") from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise ParameterError(f"{o.option} must name a file; {value!r} is a directory.")
    stream = st is not None and not stat.S_ISREG(st.st_mode)
    if stream and o.stream_ok:
        return  # /dev/stdout, a named pipe: written as it is
    if o.suffixes is not None and p.suffix.lower() not in o.suffixes:
        raise ParameterError(f"{o.option} must end in one of {', '.join(o.suffixes)} (what its writer "
                             f"produces). Got {value!r} instead.")
    if stream:
        raise ParameterError(f"{o.option} must name a regular file. Got {value!r}, a device "
                             "or pipe.")
    parent = p.absolute().parent
    if not parent.is_dir():
        raise ParameterError(f"{o.option} {value!r}: the directory {str(parent)!r} does not "
                             "exist.")
    if st is not None:
        try:  # append mode: neither truncates nor changes the file
            open(p, "ab").close()
        except OSError as exc:
            raise ParameterError(f"{o.option} {value!r}: cannot write it "
                                 f"({exc.strerror or exc}).") from None
    else:
        _writable_dir(parent, o.option, value)


def _same(a: str, b: str) -> bool:
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(*outputs: Output, inputs: dict[str, str] | None = None) -> None:
    """Check every output of a command before any work, so that nothing computed is lost to
    a name the writer refuses afterwards.

    Each given path must be a non-empty name; not a directory; end in a suffix its writer
    produces; sit in an existing directory this process can write in (or be a writable file).
    No two outputs may be the same file, nor an output one of the `inputs` ({option: path},
    e.g. the store).  Raises ParameterError (one line) at the first fault.
    """
    given = [o for o in outputs if o.path is not None]
    for o in given:
        _check_output(o)
    named = [(o.option, o.path) for o in given]
    for i, (opt_a, a) in enumerate(named):
        for opt_b, b in named[i + 1:]:
            if _same(a, b):
                raise ParameterError(f"{opt_a} and {opt_b} name the same file {a!r}: one would "
                                     "overwrite the other.")
        for opt_b, b in (inputs or {}).items():
            if b is not None and _same(a, b):
                raise ParameterError(f"{opt_a} {a!r} is the {opt_b} file: writing it would "
                                     "destroy it.")


def check_out_dir(option: str, value: str) -> Path:
    """An output directory: an existing directory, or one that can be made (its nearest
    existing ancestor is a writable directory).  Returns it as a Path; creates nothing."""
    if value is None or not str(value).strip():
        raise ParameterError(f"{option} needs a directory name. Got {value!r} instead.")
    p = Path(value)
    if p.exists() and not p.is_dir():
        raise ParameterError(f"{option} must be a directory; {str(p)!r} is a file.")
    probe = p.absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ParameterError(f"{option} {value!r}: {str(probe)!r} is a file, so the directory "
                             "cannot be made.")
    _writable_dir(probe, option, value)
    return p


def check_store_name_option(option: str, value) -> None:
    """A store's name, to be read or written: refused in one line naming `option` unless
    it is a plain file name (`bumpyline.store.check_store_name`)."""
    from .store import STORE_NAME_RULE, check_store_name

    try:
        check_store_name(value)
    except ParameterError:
        raise ParameterError(f"{option} must be {STORE_NAME_RULE}. Got {value!r} instead."
                             ) from None


def check_store_path(option: str, value: str) -> None:
    """A store to be written: a file name (not a directory) in an existing directory this
    process can write in (SQLite keeps its -wal and -shm files beside the store)."""
    check_store_name_option(option, value)
    p = Path(value)
    if p.is_dir():
        raise ParameterError(f"{option} must name a store file; {value!r} is a directory.")
    parent = p.absolute().parent
    if not parent.is_dir():
        raise ParameterError(f"{option} {value!r}: the directory {str(parent)!r} does not "
                             "exist.")
    _writable_dir(parent, option, value)
