"""bumpyline: a single ball moving down a bumpy inclined line of fixed balls.

The reference implementation of S. Dippel, G. G. Batrouni and D. E. Wolf, "Collision-induced
friction in the motion of a single particle on a bumpy inclined line", Phys. Rev. E 54, 6845
(1996): a 2D soft-sphere engine, the paper's measurements and its e_n = 0 theory.

    >>> from bumpyline import Scenario, simulate
    >>> run = simulate(Scenario(phi=2.25, sin_theta=0.08))      # doctest: +SKIP
    >>> run.regime, run.mean_velocity, run.impacts               # doctest: +SKIP

The names below are imported on first use (PEP 562), so that ``import bumpyline`` does not
pay for numba and the compiled kernel: ``bumpyline --help`` and ``bumpyline theory`` never
load them.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING

if TYPE_CHECKING:                    # what static tools (and the API reference) read
    from .engine import IMPACT_DTYPE, MODEL_VERSION, WINDOW_DTYPE, Run, build_line, simulate
    from .scenario import ParameterError, Scenario

from ._version import __version__

__citation__ = """@article{dippel1996collision,
  author  = {Dippel, S. and Batrouni, G. G. and Wolf, D. E.},
  title   = {Collision-induced friction in the motion of a single particle on a bumpy inclined line},
  journal = {Phys. Rev. E},
  volume  = {54},
  pages   = {6845--6856},
  year    = {1996},
  doi     = {10.1103/PhysRevE.54.6845}
}"""

#: public name -> the module that defines it
_LAZY = {
    "Scenario": "scenario", "ParameterError": "scenario",
    "Run": "engine", "simulate": "engine", "build_line": "engine",
    "IMPACT_DTYPE": "engine", "WINDOW_DTYPE": "engine", "MODEL_VERSION": "engine",
}

__all__ = [
    "Scenario", "ParameterError", "Run", "simulate", "build_line",
    "IMPACT_DTYPE", "WINDOW_DTYPE", "MODEL_VERSION", "__version__", "__citation__",
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
    elif not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f".{name}", __name__)     # bumpyline.engine, ...
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value          # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
