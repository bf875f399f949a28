"""wmrjax: NN-based indirect adaptive backstepping control of a wheeled mobile robot in JAX.

Reproduces Mohareri, Dhaouadi & Rad (Neurocomputing 2012).  Importing wmrjax
- turns on `jax_enable_x64`, so that float64 research runs are available (a config's
  `[sim] dtype` chooses the dtype of a run; float32 for speed);
- on the CPU, exposes one JAX device per core (unless JAX_NUM_CPU_DEVICES, XLA_FLAGS or
  WMRJAX_CPU_DEVICES says otherwise, or jax was already started), because XLA runs one device's
  program on one core: sweeps shard their members over the devices, so they use every core.
"""

import os

import jax

jax.config.update("jax_enable_x64", True)


def _cpu_devices():
    n = os.environ.get("WMRJAX_CPU_DEVICES") or str(os.cpu_count() or 1)
    if "JAX_NUM_CPU_DEVICES" in os.environ or "device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    try:
        jax.config.update("jax_num_cpu_devices", int(n))
    except (RuntimeError, ValueError):  # the backend is already up, or n is not a number
        pass


_cpu_devices()

from .config import Config, ConfigError, load, to_problem  # noqa: E402
from .rollout import Problem, run  # noqa: E402

__all__ = ["Config", "ConfigError", "Problem", "load", "run", "to_problem"]
__version__ = "0.1.0"
