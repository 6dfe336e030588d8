"""bumpyline: a single ball moving down a bumpy inclined line of fixed balls.

The reference implementation of S. Dippel, G. G. Batrouni and D. E. Wolf, "Collision-induced
friction in the motion of a single particle on a bumpy inclined line", Phys. Rev. E 54, 6845
(1996): a 2D soft-sphere engine, the paper's measurements and its e_n = 0 theory.

    >>> from bumpyline import Scenario, simulate
    >>> run = simulate(Scenario(phi=2.25, sin_theta=0.08))      # doctest: +SKIP
    >>> run.regime, run.mean_velocity, run.impacts               # doctest: +SKIP
"""

from .engine import IMPACT_DTYPE, MODEL_VERSION, WINDOW_DTYPE, Run, build_line, simulate
from .scenario import ParameterError, Scenario

__version__ = "0.1.0"

__citation__ = """@article{dippel1996collision,
  author  = {Dippel, S. and Batrouni, G. G. and Wolf, D. E.},
  title   = {Collision-induced friction in the motion of a single particle on a bumpy inclined line},
  journal = {Phys. Rev. E},
  volume  = {54},
  pages   = {6845--6856},
  year    = {1996},
  doi     = {10.1103/PhysRevE.54.6845}
}"""

__all__ = [
    "Scenario", "ParameterError", "Run", "simulate", "build_line",
    "IMPACT_DTYPE", "WINDOW_DTYPE", "MODEL_VERSION", "__version__", "__citation__",
]
