"""Every figure of the paper, regenerated from bumpyline's simulations and theory.

One module per figure (docs/figures.md, "One module per figure"), each with
``data(quick=False, runner=None)`` (the numbers, from runs in a store), ``plot(data, ax=None)``
(returns the axes) and ``make(outdir, quick=False, runner=None, data=None)`` (writes
OUTDIR/figNN.png and .pdf and returns the paths); its docstring names the paper's figure, its
parameters and the trend the paper reports.  Modules also carry TITLE, CAPTION, PAPER (what
the paper reports), CLAIMS (the numbers of the claims in `bumpyline.report` they back),
``plan(quick, runner)`` (the runs they need, for prefetching) and ``measured(data)`` (one line
per finding, for the report).

`FIGURES` maps a figure's key ("2" ... "14", "kn", "dt") to its module name; `get(key)`
imports it.  Nothing here imports matplotlib until a figure is plotted.

    >>> from bumpyline.figures import get                       # doctest: +SKIP
    >>> fig7 = get("7")
    >>> d = fig7.data(quick=True)
    >>> fig7.make("out/", data=d)                               # out/fig07.png, fig07.pdf
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ..scenario import ParameterError

__all__ = ["FIGURES", "get", "resolve", "keys", "PAPER_FIGURES", "BEYOND", "LONG_STUDIES",
           "FIGURES_3D", "keys_3d"]

#: key -> module (in the order of the paper, then the two studies beyond it)
FIGURES = {
    "2": "fig02_velocity_vs_inclination",
    "3": "fig03_square_law",
    "4": "fig04_phase_diagram",
    "5": "fig05_impact_velocities",
    "6": "fig06_flight_times",
    "7": "fig07_impact_angles",
    "8": "fig08_peak_positions",
    "9": "fig09_successive_angles",
    "10": "fig10_disorder_angles",
    "11": "fig11_material",
    "12": "fig12_theory",
    "13": "fig13_theta_ab",
    "14": "fig14_size_scaling",
    "kn": "beyond_kn",
    "dt": "beyond_dt",
    "bifurcation": "beyond_bifurcation",
    "basins": "beyond_basins",
    "hysteresis": "beyond_hysteresis",
    "bouncing": "beyond_bouncing",
    "braking": "beyond_braking",
}
#: The 3D study (`bumpyline reproduce --3d`; docs/plane.md, "The 3D study"): key -> module
FIGURES_3D = {
    "3d-velocity": "plane_velocity",
    "3d-material": "plane_material",
    "3d-diffusion": "plane_diffusion",
    "3d-phase": "plane_phase",
    "3d-size": "plane_size",
    "3d-stopping": "plane_stopping",
    "3d-paths": "plane_paths",
    "3d-animation": "plane_animation",
}
PAPER_FIGURES = tuple(k for k in FIGURES if k.isdigit())
BEYOND = ("kn", "dt", "bifurcation", "basins", "hysteresis", "bouncing", "braking")
#: Studies beyond the paper that `bumpyline reproduce` builds only with --beyond (long).
LONG_STUDIES = ("bifurcation", "basins", "hysteresis", "bouncing", "braking")

_ALIASES = {"3a": "3", "3b": "3", "11a": "11", "11b": "11", "beyond_kn": "kn",
            "beyond_dt": "dt", "k_n": "kn", "beyond_bifurcation": "bifurcation",
            "beyond_basins": "basins", "beyond_hysteresis": "hysteresis",
            "beyond_bouncing": "bouncing", "beyond_braking": "braking"}


def keys() -> tuple[str, ...]:
    return tuple(FIGURES)


def keys_3d() -> tuple[str, ...]:
    """The figures of the 3D study, in order."""
    return tuple(FIGURES_3D)


def resolve(key) -> str:
    """The canonical key of a figure: "7", "07", "fig07", "3a", "11b", "kn", "beyond_dt" ...,
    or of the 3D study: "3d-velocity" (also its module name, "plane_velocity") ..."""
    k = str(key).strip().lower()
    if k in FIGURES_3D:
        return k
    for key3, module in FIGURES_3D.items():
        if k == module:
            return key3
    if k.startswith("fig"):
        k = k[3:]
    k = k.lstrip("0") if k.rstrip("ab").isdigit() else k
    k = _ALIASES.get(k, k)
    if k not in FIGURES:
        raise ParameterError(f"Unknown figure {key!r}; the figures are "
                             f"{', '.join(FIGURES)} (also 3a, 3b, 11a, 11b), and of the 3D "
                             f"study {', '.join(FIGURES_3D)}.")
    return k


def get(key) -> ModuleType:
    """The module of a figure (imported on demand)."""
    k = resolve(key)
    return importlib.import_module(f"{__name__}.{FIGURES_3D.get(k) or FIGURES[k]}")
