"""Table 1 of the paper (Sec. 5) and its reproduction.

`table1(cfg)` runs the config twice, as written (NN-adaptive) and with adaptation off (fixed
gains), computes MSE, SMC_u, SMC_ω (Eq. 64–66) and their PI (Eq. 67), and sets the paper's values
beside them.  It adds a learning-rate study: the same adaptive run with η scaled by decades, for
the config's Jacobian source and for the exact one, because the paper's η = 0.9 is tied to its
units and its Jacobian, neither of which the paper gives.

The paper's numbers come from an experiment on the ERA-MOBI robot whose parameters, sample time
and trajectory formula are unknown, so a simulation can reproduce the direction and size of the
results, not the digits.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import io, rollout
from ..config import Config, to_problem
from ..jacobians import label
from ..metrics import PI
from ..progress import Bar
from .run import simulate
from .study import SEEDS, grid_mse
from .tune import tune

PAPER_TABLE1 = {
    "mse": (0.1335, 0.0545, 59.18),
    "smc_u": (465.034, 424.847, 8.64),
    "smc_w": (1872.5, 1990.1, -6.28),
}
INDEX_NAMES = {"mse": "MSE [m²]", "smc_u": "SMC_u", "smc_w": "SMC_ω"}
CAVEAT = (
    "The paper's values come from the ERA-MOBI robot, whose parameters, sample time and "
    "trajectory formula are not given: this simulation can reproduce the direction and size "
    "of the results, not the digits."
)
ETA_SCALES = (1.0, 10.0, 100.0, 1000.0, 10000.0)
TUNE_GRID = dict(  # 6 × 7 × 6 = 252 fixed-gain runs around the paper's (1, 120, 3)
    K_x=(0.25, 0.5, 1.0, 2.0, 4.0, 8.0),
    K_y=(5.0, 10.0, 20.0, 40.0, 80.0, 120.0, 240.0),
    K_theta=(0.5, 1.0, 2.0, 3.0, 6.0, 12.0),
)
TUNE_STEPS = 30


def fixed_variant(cfg: Config) -> Config:
    return dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, enabled=False))


def source_variant(cfg: Config, source: str) -> Config:
    return dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, jacobian=source))


@eqx.filter_jit
def _eta_sweep(pb, scales, seeds):
    """Every (η scale, network seed) pair as members of one `rollout.sweep`."""
    etas = pb.gains.law.eta * scales[:, None]
    return rollout.sweep_over(pb, lambda p: (p.gains.law.eta, p.seed), (etas, seeds), log=False)


def eta_study(cfg: Config, scales=ETA_SCALES, seeds=SEEDS, bar: Bar | None = None) -> list[dict]:
    """The adaptive run with η × scale, for the config's source and the exact one (an oracle).
    A source that learns (the network) runs every seed of `seeds`; its row holds seed 0's
    numbers and `per_seed`; the exact source has no seed (no network, and no noise here)."""
    rows, bar = [], bar or Bar()
    sources = dict.fromkeys([cfg.adaptation.jacobian, "exact"])
    bar.expect(len(sources))
    for source in sources:
        pb = to_problem(source_variant(cfg, source))
        ks = seeds if source == "nn" else (int(pb.seed),)
        S, E = np.meshgrid(np.asarray(scales, float), np.asarray(ks), indexing="ij")
        out = _eta_sweep(
            pb, jnp.asarray(S.ravel(), pb.Ts.dtype), jnp.asarray(E.ravel(), pb.seed.dtype)
        )
        met = {k: np.asarray(v).reshape(S.shape) for k, v in out.metrics._asdict().items()}
        K = np.asarray(out.final.K).reshape(*S.shape, 3)
        bar.step()
        for i, s in enumerate(scales):
            per = [
                dict(
                    seed=int(k),
                    mse=float(met["mse"][i, j]),
                    smc_u=float(met["smc_u"][i, j]),
                    smc_w=float(met["smc_w"][i, j]),
                    finite=bool(met["finite"][i, j]) and bool(np.isfinite(met["mse"][i, j])),
                    final_gains=K[i, j].tolist(),
                )
                for j, k in enumerate(ks)
            ]
            rows.append(
                dict(per[0], source=source, eta_scale=s, per_seed=per,
                     eta=(np.asarray(cfg.adaptation.eta) * s).tolist())
            )  # fmt: skip
    return rows


def tuned_gains(cfg: Config, bar: Bar | None = None) -> dict:
    """The best fixed gains for this very run (the Table 1 sinusoid on this platform): the best
    MSE of `TUNE_GRID`, then `TUNE_STEPS` Adam steps of `wmrjax tune` (log space) from there.
    Tuned on the run it is judged on: the strongest fixed baseline, an oracle for this protocol."""
    fixed = fixed_variant(cfg)
    pb = to_problem(fixed)
    grid = np.array(list(itertools.product(*TUNE_GRID.values())))
    bar = bar or Bar()
    bar.expect(1)
    mse = np.asarray(grid_mse(pb, jnp.asarray(grid, pb.gains.K0.dtype)))
    bar.step()
    mse = np.where(np.isfinite(mse), mse, np.inf)
    best = grid[int(np.argmin(mse))]
    start = dataclasses.replace(
        fixed, controller=dataclasses.replace(fixed.controller, gains=tuple(map(float, best)))
    )
    start = dataclasses.replace(
        start,
        tune=dataclasses.replace(
            start.tune,
            params=("controller.gains",),
            steps=TUNE_STEPS,
            learning_rate=0.05,
            weight_smc_u=0.0,
            weight_smc_w=0.0,
            weight_smoothness=0.0,
            train_references=(),
            held_out_references=(),
            initial_poses=(),
        ),
    )
    t = tune(start, bar=bar)
    K = tuple(float(k) for k in t["tuned"]["controller.gains"])
    if t["status"] != "ok" or t["history"][-1]["mse"] > float(mse.min()):
        K = tuple(float(k) for k in best)  # the gradient steps did not improve on the grid
    edge = [n for n, v, b in zip(TUNE_GRID, TUNE_GRID.values(), best) if b in (v[0], v[-1])]
    return dict(
        grid=list(TUNE_GRID), grid_size=len(grid), grid_best=best.tolist(),
        grid_mse=float(mse.min()), on_edge=edge, steps=TUNE_STEPS, gains=list(K),
    )  # fmt: skip


def table1(cfg: Config, study: bool = True, bar: Bar | None = None) -> dict:
    bar = bar or Bar()
    bar.expect(3)  # the fixed, adaptive and tuned runs (the grid, tuning and η study add theirs)
    fixed = simulate(fixed_variant(cfg))
    bar.step()
    adaptive = simulate(cfg)
    bar.step()
    tg = tuned_gains(cfg, bar)
    tuned_cfg = fixed_variant(cfg)
    tuned_cfg = dataclasses.replace(
        tuned_cfg, controller=dataclasses.replace(tuned_cfg.controller, gains=tuple(tg["gains"]))
    )
    tuned = simulate(tuned_cfg)
    bar.step()
    rows = {}
    for k, (pf, pa, ppi) in PAPER_TABLE1.items():
        f, a, t = fixed["metrics"][k], adaptive["metrics"][k], tuned["metrics"][k]
        rows[k] = dict(
            paper_fixed=pf, paper_adaptive=pa, paper_PI=ppi, fixed=f, adaptive=a, PI=PI(f, a),
            tuned_fixed=t, PI_tuned=PI(t, a),
        )  # fmt: skip
    result = dict(
        config=cfg.source,
        rows=rows,
        caveat=CAVEAT,
        fixed_gains=list(cfg.controller.gains),
        adaptive_final_gains=adaptive["metrics"]["final_gains"],
        tuned_gains=tg,
        diverged_at=dict(
            fixed=fixed["diverged_at"], adaptive=adaptive["diverged_at"], tuned=tuned["diverged_at"]
        ),
        status="ok" if fixed["status"] == adaptive["status"] == "ok" else "diverged",
        jacobian=cfg.adaptation.jacobian,
        eta=list(cfg.adaptation.eta),
        logs=dict(fixed=fixed["log"], adaptive=adaptive["log"], tuned=tuned["log"]),
    )
    if study:
        result["eta_study"] = eta_study(cfg, bar=bar)
        for r in result["eta_study"]:
            r["PI"] = {k: PI(rows[k]["fixed"], r[k]) if r["finite"] else None for k in rows}
            for p in r["per_seed"]:
                p["PI"] = {k: PI(rows[k]["fixed"], p[k]) if p["finite"] else None for k in rows}
    return result


def markdown(res: dict) -> str:
    src = res["jacobian"]
    lines = [
        f"Table 1 reproduction ({res['config']}; adaptive: {label(src)} Jacobian, "
        f"η = {res['eta']})",
        "",
        "| index | paper fixed | paper NN-adaptive | paper PI | sim fixed | sim adaptive "
        "| sim PI |",
        "|---|---|---|---|---|---|---|",
    ]
    at = res["diverged_at"]

    def cell(run, x):
        return "diverged" if at.get(run) is not None else f"{x:.6g}"

    for k, r in res["rows"].items():
        pi = "—" if any(v is not None for v in at.values()) else f"{r['PI']:.2f} %"
        lines.append(
            f"| {INDEX_NAMES[k]} | {r['paper_fixed']:g} | {r['paper_adaptive']:g} | "
            f"{r['paper_PI']:.2f} % | {cell('fixed', r['fixed'])} | "
            f"{cell('adaptive', r['adaptive'])} | {pi} |"
        )
    g = ", ".join(f"{x:.4g}" for x in res["adaptive_final_gains"])
    lines += ["", f"Fixed gains {tuple(res['fixed_gains'])}; adaptive gains at the end: ({g})."]
    tg = res["tuned_gains"]
    K = ", ".join(f"{x:.4g}" for x in tg["gains"])
    lines += [
        "",
        f"Against the best fixed gains for this run, K = ({K}): the best MSE of a "
        f"{tg['grid_size']}-point grid, ("
        + ", ".join(f"{x:g}" for x in tg["grid_best"])
        + ")"
        + (f", on the grid's edge in {', '.join(tg['on_edge'])}" if tg["on_edge"] else "")
        + f", then {tg['steps']} steps of `wmrjax tune` (tuned on the run it is judged on: "
        "the strongest fixed baseline)",
        "",
        "| index | sim fixed, paper K | sim fixed, tuned K | sim adaptive | PI vs paper K "
        "| PI vs tuned K |",
        "|---|---|---|---|---|---|",
    ]

    def pi(r, key, runs):
        return "—" if any(at.get(x) is not None for x in runs) else f"{r[key]:.2f} %"

    for k, r in res["rows"].items():
        lines.append(
            f"| {INDEX_NAMES[k]} | {cell('fixed', r['fixed'])} | "
            f"{cell('tuned', r['tuned_fixed'])} | {cell('adaptive', r['adaptive'])} | "
            f"{pi(r, 'PI', ('fixed', 'adaptive'))} | {pi(r, 'PI_tuned', ('tuned', 'adaptive'))} |"
        )
    if any(t is not None for t in at.values()):
        lines.append("")
    for run, t in at.items():
        if t is not None:
            lines.append(
                f"**The {dict(fixed='fixed-gain', adaptive='adaptive', tuned='tuned')[run]} run "
                "diverged at "
                f"t = {t:g} s** (its state went non-finite): "
                "its indices and every PI against it are undefined."
            )
    lines += ["", f"_{CAVEAT}_"]
    if "eta_study" in res:
        lines += [
            "",
            "Learning-rate study: the adaptive run with η × scale (PI against the fixed-gain "
            "run above). A learning source (nn) runs network seeds "
            f"{SEEDS[0]}–{SEEDS[-1]}: each cell is the median (min … max) over the seeds that "
            "stayed finite, with how many diverged, and the final gains are the first seed's; "
            "the exact source (an oracle) has no seed here.",
            "",
            "| source | η scale | MSE | PI MSE | PI SMC_u | PI SMC_ω | final gains |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in res["eta_study"]:
            per = r.get("per_seed", [r])
            ok = [q for q in per if q["finite"]]
            if not ok:
                every = " (every seed)" if len(per) > 1 else ""
                lines.append(f"| {label(r['source'])} | {r['eta_scale']:g} | diverged{every} |||||")
                continue
            g = ", ".join(f"{x:.3g}" for x in r["final_gains"]) if r["finite"] else "diverged"
            mse = np.median([q["mse"] for q in ok])
            cells = " | ".join(_over_seeds(per, k) for k in ("mse", "smc_u", "smc_w"))
            lines.append(
                f"| {label(r['source'])} | {r['eta_scale']:g} | {mse:.4g} | {cells} | ({g}) |"
            )
    return "\n".join(lines) + "\n"


def _over_seeds(per: list, k: str) -> str:
    """PI(k) as 'median % (lo … hi; d of n diverged)' over the seeds that stayed finite, or the
    one seed's 'x %'."""
    v = np.asarray([p["PI"][k] for p in per if p["finite"]], float)
    if len(per) == 1:
        return f"{v[0]:.1f} %"
    d = len(per) - len(v)
    tail = f"; {d} of {len(per)} diverged" if d else ""
    return f"{np.median(v):.1f} % ({v.min():.1f} … {v.max():.1f}{tail})"


def run(cfg: Config, workdir: Path, study: bool = True, quiet: bool = True) -> dict:
    """`wmrjax table1`: DIR/table1.json, table1.md and the two runs' logs.npz."""
    workdir = Path(workdir)
    with Bar("table1", quiet) as bar:
        res = table1(cfg, study=study, bar=bar)
    logs = res.pop("logs")
    res["markdown"] = markdown(res)
    io.write_json(workdir / "table1.json", dict(res, provenance=io.provenance()))
    io.write_text(workdir / "table1.md", res["markdown"])
    io.write_npz(
        workdir / "logs.npz",
        {f"{run}_{k}": v for run, log in logs.items() for k, v in log.items()},
    )
    return dict(res, workdir=workdir)


def report(res: dict) -> str:
    return res["markdown"] + f"wrote {res['workdir']}/table1.json, table1.md, logs.npz"
