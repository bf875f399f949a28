"""The best fixed gains, the baseline every adaptive verdict is judged against.

`tuned_gains` tunes them for one protocol (the best of the law's grid, then `wmrjax tune`'s
Adam steps); `grid_mse` runs a batch of fixed gains; `held_fixed` reruns each adaptive run's
final gains held fixed from t = 0, to tell adaptation from a better fixed gain.
"""

from __future__ import annotations

import dataclasses
import itertools

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import config as C
from ..progress import Bar
from ..rollout import sweep_over
from .tune import tune

TUNE_STEPS = 30
TUNING = dict(  # the [tune] section of that tuning: the gains on this run's MSE alone
    params=("controller.gains",), steps=TUNE_STEPS, learning_rate=0.05, weight_smc_u=0.0,
    weight_smc_w=0.0, weight_smoothness=0.0, train_references=(), held_out_references=(),
    initial_poses=(),
)  # fmt: skip


@eqx.filter_jit
def grid_mse(pb, K):
    """The MSE of pb at each row of K (M, 3) as its initial gains, in one sweep."""
    return sweep_over(pb, lambda p: p.gains.K0, K, log=False).metrics.mse


def held_fixed(fixed: C.Config, rows: list) -> None:
    """Set `fixed_final_mse` on every seed of η-study `rows`: the MSE of its final gains held
    fixed from t = 0 on `fixed` (a fixed-gain config), None for a seed that diverged."""
    per = [p for r in rows for p in r["per_seed"]]
    K = [p["final_gains"] for p in per if p["finite"]]
    mse = iter(np.asarray(grid_mse(C.to_problem(fixed), jnp.asarray(K))).tolist() if K else [])
    for p in per:
        p["fixed_final_mse"] = next(mse) if p["finite"] else None


def tuned_gains(cfg: C.Config, bar: Bar | None = None) -> dict:
    """The best fixed gains for this very run (the Table 1 sinusoid on this platform): the best
    MSE of the law's grid (`laws.AbstractLaw.tune_grid`), then `TUNE_STEPS` Adam steps of
    `wmrjax tune` (log space) from there.  Tuned on the run it is judged on: the strongest
    fixed baseline, an oracle for this protocol."""
    fixed = dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, enabled=False))
    pb = C.to_problem(fixed)
    axes = C.LAWS[cfg.controller.law].tune_grid(cfg.controller.gains)
    grid = np.array(list(itertools.product(*axes.values())))
    bar = bar or Bar()
    bar.expect(1)
    mse = np.asarray(grid_mse(pb, jnp.asarray(grid, pb.gains.K0.dtype)))
    bar.step()
    mse = np.where(np.isfinite(mse), mse, np.inf)
    best = grid[int(np.argmin(mse))]
    start = dataclasses.replace(
        fixed, controller=dataclasses.replace(fixed.controller, gains=tuple(map(float, best)))
    )
    start = dataclasses.replace(start, tune=dataclasses.replace(start.tune, **TUNING))
    t = tune(start, bar=bar)
    K = tuple(float(k) for k in t["tuned"]["controller.gains"])
    if t["status"] != "ok" or t["history"][-1]["mse"] > float(mse.min()):
        K = tuple(float(k) for k in best)  # the gradient steps did not improve on the grid
    edge = [n for n, v, b in zip(axes, axes.values(), best) if b in (v[0], v[-1])]
    return dict(
        grid=list(axes), grid_size=len(grid), grid_best=best.tolist(),
        grid_mse=float(mse.min()), on_edge=edge, steps=TUNE_STEPS, gains=list(K),
    )  # fmt: skip
