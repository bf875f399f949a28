"""wmrjax: NN-based indirect adaptive backstepping control of a wheeled mobile robot in JAX.

Reproduces Mohareri, Dhaouadi & Rad (Neurocomputing 2012).  The flow:

    configs/*.toml ──load──▶ Config ──to_problem──▶ Problem ──run──▶ Rollout ──study──▶ files
     (TOML, --set)          (validated,        (a pytree: the variant   (metrics,     (studies/:
                             every key in       types platform, gains,   final, log)   run, table1,
                             config.KEYS)       source, sensor; array                  sweep, tune,
                                                leaves traced)                         ...)

- `load(path, overrides)` reads and checks a config (`ConfigError`: one line, file and key);
- `to_problem(cfg)` builds the `Problem` from the key registry (`config.KEYS`, `variants`);
- `run(pb, log=True, record=(), checkpoint=False)` is one `lax.scan` of Fig. 3's period; jit,
  vmap and grad it as any pure function; `sweep(varying, fixed)` and `sweep_over(pb, where,
  values)` give vmap's result for many members, computed in one loop with the member axis last
  (`members`), as the sweeps and studies run them;
- each study (`wmrjax.studies`) has `run(spec, workdir) -> Result` and `report(Result) -> str`.

Importing wmrjax changes no global setting; call `wmrjax.setup()` once for float64 and the
compilation cache, and `setup(cpu_tuning=True)` for the CPU tuning the CLI runs with (`_setup`).
"""

from ._setup import setup
from .config import Config, ConfigError, load, to_problem
from .rollout import Problem, Rollout, run, sweep, sweep_over

__all__ = [
    "Config", "ConfigError", "Problem", "Rollout", "load", "run", "setup", "sweep", "sweep_over",
    "to_problem",
]  # fmt: skip
__version__ = "0.1.0"
