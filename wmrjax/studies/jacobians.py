"""`wmrjax jacobians`: the nominal-model, analytic (Eq. 52) and network sources against the exact
one (an oracle) along a run that evaluates every source each period (`compare`).

The network's Jacobian depends on its initial weights and its excitation, and the run (when the
network drives the gains) on it, so the comparison runs every seed network.seed … +seeds−1 in one
vmapped call and reports each statistic's median and range over them; the figure shows the
config's own seed and says where it ranks."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import io, plots
from ..adaptation import gain_gradient
from ..config import LAWS, Config
from ..laws import AbstractLaw, Kanayama
from .result import Result
from .run import simulate_seeds
from .study import over_seeds, rank


def compare(log: dict, gamma, law: AbstractLaw | None = None) -> dict:
    """How `analytic` and `nn` compare with `exact` along a run logged with every source.

    Per period: the relative Frobenius error ‖J − J_exact‖/‖J_exact‖; the gain gradient each J
    would give (Eq. 37, with the run's own e_p(k), e_p(k+1), θ(k+1) and its law's ∂v_c/∂K, the
    default Kanayama's); the cosine between that gradient and the exact one; and, per gain,
    whether the update has the exact one's sign.
    """
    law = Kanayama() if law is None else law
    Je = np.asarray(log["J_exact"])
    e_p, s = np.asarray(log["e_p"]), np.asarray(log["s"])
    B = jax.vmap(law.dvc_dK)(*(jnp.asarray(log[k][:-1]) for k in ("e_p", "v_r", "w_r", "K")))
    grad = jax.vmap(gain_gradient, in_axes=(0, 0, 0, 0, None))

    def g(J):
        return np.asarray(grad(e_p[1:], s[1:, 2], J[:-1], B, jnp.asarray(gamma)))

    ge = g(Je)
    out = {}
    for name in [k[2:] for k in log if k.startswith("J_") and k != "J_exact"]:
        J = np.asarray(log[f"J_{name}"])
        rel = np.linalg.norm(J - Je, axis=(1, 2)) / np.linalg.norm(Je, axis=(1, 2))
        gs = g(J)
        cos = np.sum(gs * ge, 1) / (np.linalg.norm(gs, axis=1) * np.linalg.norm(ge, axis=1))
        live = np.linalg.norm(ge, axis=1) > 0
        same = np.sign(gs) == np.sign(ge)
        out[name] = dict(
            rel_frobenius_median=float(np.median(rel)),
            rel_frobenius_mean=float(np.mean(rel)),
            rel_frobenius_p90=float(np.percentile(rel, 90)),
            gradient_cosine_median=float(np.median(cos[live])),
            gradient_cosine_mean=float(np.mean(cos[live])),
            same_sign_share=dict(
                zip(
                    (k.replace("θ", "theta") for k in law.gains),
                    np.mean(same[live], 0).round(6).tolist(),
                )
            ),
            gradient_norm_ratio_median=float(
                np.median(np.linalg.norm(gs[live], axis=1) / np.linalg.norm(ge[live], axis=1))
            ),
        )
    return out


def spread(per_seed: list[dict]) -> dict:
    """{source: {statistic: {median, min, max}}} of `compare` over seeds (a share per
    gain likewise)."""
    out = {}
    for name in per_seed[0]:
        one = {}
        for stat, v in per_seed[0][name].items():
            if isinstance(v, dict):
                one[stat] = {g: over_seeds([s[name][stat][g] for s in per_seed]) for g in v}
            else:
                one[stat] = over_seeds([s[name][stat] for s in per_seed])
        out[name] = one
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class JacobiansResult(Result):
    """`wmrjax jacobians`' result, DIR/jacobians.json."""

    FILE = "jacobians.json"
    config: str
    N: int  # periods
    seeds: list
    stats: dict  # `spread` of `compare` over the seeds
    per_seed: dict  # seed -> `compare`
    status: dict  # seed -> ok or diverged
    diverged: list  # the seeds that diverged
    shown: str  # which seed the figure shows, and its rank


def run(cfg: Config, workdir: Path, seeds: int = 5) -> JacobiansResult:
    workdir = Path(workdir)
    ids = [cfg.network.seed + i for i in range(seeds)]
    runs = simulate_seeds(cfg, ids, record_jacobians=True)
    law = LAWS[cfg.controller.law]()
    per_seed = [compare(r["log"], cfg.adaptation.gamma, law) for r in runs]
    nn = [s["nn"]["rel_frobenius_median"] for s in per_seed] if "nn" in per_seed[0] else None
    where = (
        f"network seed {ids[0]}, rank {rank(nn[0], nn)} of {len(ids)} by the network's median error"
        if nn
        else f"network seed {ids[0]}"
    )
    out = JacobiansResult(
        workdir=workdir,
        config=cfg.source,
        N=cfg.N,
        seeds=ids,
        stats=spread(per_seed),
        per_seed=dict(zip(map(str, ids), per_seed)),
        status={str(i): r["status"] for i, r in zip(ids, runs)},
        diverged=[i for i, r in zip(ids, runs) if r["status"] != "ok"],
        shown=where,
    )
    out.write()
    io.write_figure(
        workdir / "jacobians.png",
        plots.jacobian_figure(runs[0]["log"], f"J = ∂q(k+1)/∂v_c(k) by source (Eq. 34), {where}"),
    )
    return out


def _s(m: dict, fmt: str) -> str:
    """median (min … max), or one number where the seeds agree to the digits shown."""
    med, lo, hi = (format(m[k], fmt) for k in ("median", "min", "max"))
    return med if lo == hi else f"{med} ({lo} … {hi})"


def report(res: JacobiansResult) -> str:
    ids = res.seeds
    first = next(iter(res.stats.values()), {"same_sign_share": {}})
    gains = "; ".join(g.replace("theta", "θ") for g in first["same_sign_share"])
    lines = [
        f"{res.config}: Jacobian sources against exact (an oracle) over {res.N} periods; "
        f"median (min … max) over network seeds {ids[0]}–{ids[-1]}",
        f"  {'source':<9} {'rel. Frobenius error (median)':<30} {'gradient cosine (median)':<26} "
        f"same sign {gains}",
    ]
    for name, s in res.stats.items():
        sh = "; ".join(_s(v, ".0%") for v in s["same_sign_share"].values())
        lines.append(
            f"  {name:<9} {_s(s['rel_frobenius_median'], '.3g'):<30} "
            f"{_s(s['gradient_cosine_median'], '.3f'):<26} {sh}"
        )
    if res.diverged:
        lines.append(
            f"  diverged, so their statistics take in non-finite samples: seeds {res.diverged}"
        )
    lines.append(f"  the figure shows {res.shown}")
    lines.append(f"wrote {res.workdir}/jacobians.json, jacobians.png")
    return "\n".join(lines)
