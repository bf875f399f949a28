"""wmrjax: NN-based indirect adaptive backstepping control of a wheeled mobile robot in JAX.

Reproduces Mohareri, Dhaouadi & Rad (Neurocomputing 2012).  Importing wmrjax turns on
`jax_enable_x64` so that float64 research runs are available; a config's `[sim] dtype` chooses
the dtype of a run (float32 for speed).
"""

import jax

jax.config.update("jax_enable_x64", True)

from .config import Config, ConfigError, load, to_problem  # noqa: E402
from .rollout import Problem, run  # noqa: E402

__all__ = ["Config", "ConfigError", "Problem", "load", "run", "to_problem"]
__version__ = "0.1.0"
