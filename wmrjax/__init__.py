"""wmrjax: NN-based indirect adaptive backstepping control of a wheeled mobile robot in JAX.

Reproduces Mohareri, Dhaouadi & Rad (Neurocomputing 2012).  Importing wmrjax changes no global
setting; call `wmrjax.setup()` once for float64 and one CPU device per core (see `_setup`).
"""

from ._setup import setup
from .config import Config, ConfigError, load, to_problem
from .rollout import Problem, run

__all__ = ["Config", "ConfigError", "Problem", "load", "run", "setup", "to_problem"]
__version__ = "0.1.0"
