"""Table 1 of the paper (Sec. 5) and its reproduction.

`table1(cfg)` runs the config twice, as written (NN-adaptive) and with adaptation off (fixed
gains), computes MSE, SMC_u, SMC_ω (Eq. 64–66) and their PI (Eq. 67), and sets the paper's values
beside them.  It adds a learning-rate study: the same adaptive run with η scaled by decades, for
the config's Jacobian source and for the exact one, because the paper's η = 0.9 is tied to its
units and its Jacobian, neither of which the paper gives.  Its page is `table1_md.markdown`.

The paper's numbers come from an experiment on the ERA-MOBI robot whose parameters, sample time
and trajectory formula are unknown, so a simulation can reproduce the direction and size of the
results, not the digits.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import io, rollout
from ..config import SOURCES, Config, to_problem, variants
from ..metrics import PI, envelope_use, envelope_warning
from ..progress import Bar
from .baseline import TUNING, held_fixed, tuned_gains
from .paper import PAPER_TABLE1
from .result import Result, optional
from .run import nudged, on_plant, simulate
from .study import SEEDS
from .table1_md import CAVEAT, INDEX_NAMES, READINGS, markdown
from .tune import pieces as tune_pieces
from .verdicts import chaos

ETA_SCALES = (1.0, 10.0, 100.0, 1000.0, 10000.0)


def fixed_variant(cfg: Config) -> Config:
    return dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, enabled=False))


def source_variant(cfg: Config, source: str) -> Config:
    return dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, jacobian=source))


@eqx.filter_jit
def _eta_sweep(pb, scales, seeds):
    """Every (η scale, network seed) pair as members of one `rollout.sweep`."""
    etas = pb.gains.law.eta * scales[:, None]
    return rollout.sweep_over(pb, lambda p: (p.gains.law.eta, p.seed), (etas, seeds), log=False)


def _on_plant(variant: Config, S, E, plant: str, bar: Bar) -> tuple[dict, np.ndarray]:
    """`_eta_sweep`'s metrics and final gains, one member after another on an outside plant."""
    met, K = {}, []
    for s, e in zip(S.ravel(), E.ravel()):
        c = dataclasses.replace(
            variant,
            adaptation=dataclasses.replace(
                variant.adaptation, eta=tuple(float(x) * s for x in variant.adaptation.eta)
            ),
            network=dataclasses.replace(variant.network, seed=int(e)),
        )
        r = on_plant(c, plant)
        for name in INDEX_NAMES:
            met.setdefault(name, []).append(np.nan if r["metrics"][name] is None else
                                            r["metrics"][name])  # fmt: skip
        met.setdefault("finite", []).append(r["finite"])
        K.append(r["metrics"]["final_gains"])
        bar.step()
    met = {k: np.asarray(v).reshape(S.shape) for k, v in met.items()}
    return met, np.asarray(K).reshape(*S.shape, -1)


def plant_runs(runs: list) -> list:
    """The (source, reading, config) triples an outside plant allows: not the oracle's."""
    return [r for r in runs if not SOURCES[r[0]].forward]


def eta_study(
    cfg: Config, scales=ETA_SCALES, seeds=SEEDS, bar: Bar | None = None, runs=None, plant=None
) -> list[dict]:
    """The adaptive run with η × scale for each of `runs`, (source, reading, config) triples
    (default `study_sources`: the network under both readings of Sec. 3.2, nominal, and exact,
    an oracle).  The network runs every seed of `seeds` (its row: seed 0's numbers and
    `per_seed`); a model-based source has none.  Each member also runs nudged (`run.nudged`:
    `mse_nudged`); on an outside `plant` one after another, not nudged, the oracle left out."""
    rows, bar = [], bar or Bar()
    runs = study_sources(cfg) if runs is None else runs
    if plant:
        runs = plant_runs(runs)
    bar.expect(members(runs, scales, seeds) if plant else len(runs))
    for source, reading, variant in runs:
        pb = to_problem(variant)
        ks = seeds if source == "nn" else (int(pb.seed),)
        S, E = np.meshgrid(np.asarray(scales, float), np.asarray(ks), indexing="ij")
        if plant:
            met, K = _on_plant(variant, S, E, plant, bar)
        else:
            args = (jnp.asarray(S.ravel(), pb.Ts.dtype), jnp.asarray(E.ravel(), pb.seed.dtype))
            out, again = _eta_sweep(pb, *args), _eta_sweep(nudged(pb), *args)  # chaos test
            met = {k: np.asarray(v).reshape(S.shape) for k, v in out.metrics._asdict().items()}
            met["mse_nudged"] = np.asarray(again.metrics.mse).reshape(S.shape)
            K = np.asarray(out.final.K).reshape(*S.shape, -1)
            bar.step()
        for i, s in enumerate(scales):
            per = [
                dict(
                    seed=int(seed),
                    **{name: float(met[name][i, j]) for name in INDEX_NAMES},
                    finite=bool(met["finite"][i, j]) and bool(np.isfinite(met["mse"][i, j])),
                    final_gains=K[i, j].tolist(),
                    mse_nudged=float(met["mse_nudged"][i, j]) if "mse_nudged" in met else None,
                )
                for j, seed in enumerate(ks)
            ]
            rows.append(
                dict(per[0], source=source, reading=reading, eta_scale=s, per_seed=per,
                     eta=(np.asarray(cfg.adaptation.eta) * s).tolist())
            )  # fmt: skip
    return rows


def members(runs: list, scales, seeds) -> int:  # the members of `eta_study` over `runs`
    return sum(len(scales) * (len(seeds) if r[0] == "nn" else 1) for r in runs)


def study_sources(cfg: Config) -> list[tuple]:
    """(source, network reading or None, config) of every Jacobian source a study sets beside
    the config's own: the network under both readings, nominal and exact, where the platform
    defines them."""
    platform = variants(cfg)["platform"]
    out = []
    for source in dict.fromkeys((cfg.adaptation.jacobian, "nn", "nominal", "exact")):
        if not SOURCES[source].applies_to(platform):
            continue
        if source != "nn":
            out.append((source, None, source_variant(cfg, source)))
            continue
        nn = source_variant(cfg, "nn")
        for reading in dict.fromkeys((nn.network.inputs, *READINGS)):
            out.append(
                (source, reading, dataclasses.replace(
                    nn, network=dataclasses.replace(nn.network, inputs=reading)))
            )  # fmt: skip
    return out


def own_sources(cfg: Config) -> list[tuple]:
    """`study_sources` cut to the config's own source (with its reading) and the oracle."""
    runs = study_sources(cfg)
    return [r for r in runs if r[0] in (cfg.adaptation.jacobian, "exact")
            and r[1] in (None, cfg.network.inputs)]  # fmt: skip


def pieces(cfg: Config, study: bool = True, plant=None) -> int:
    """The progress bar's pieces of `table1`: its three runs, the grid, the tuning's, and each
    source of the two η studies (each member, on an outside plant)."""
    n = 3 + 1 + tune_pieces(dataclasses.replace(cfg.tune, **TUNING))
    if not study:
        return n
    if plant:
        own = plant_runs(own_sources(cfg))
        return n + members(plant_runs(study_sources(cfg)), ETA_SCALES, SEEDS) + members(
            own, ETA_SCALES, SEEDS)  # fmt: skip
    return n + len(study_sources(cfg)) + len(own_sources(cfg))


def table1(
    cfg: Config,
    study: bool = True,
    bar: Bar | None = None,
    scales=ETA_SCALES,
    seeds=SEEDS,
    plant: str | None = None,
) -> dict:
    """The fixed, adaptive and tuned runs and, with `study`, the η studies (`eta_study` over
    `scales` and network `seeds`, from the paper's gains and from the tuned ones).  With
    `plant`, every run is on that outside plant; the gains are tuned on the config's platform
    (the model a user has), then run on the plant."""
    bar = bar or Bar()
    bar.expect(3)  # the fixed, adaptive and tuned runs (the grid, tuning and η study add theirs)
    sim = runner(plant)
    fixed = sim(fixed_variant(cfg))
    bar.step()
    adaptive = sim(cfg)
    bar.step()
    tg = tuned_gains(cfg, bar)
    tuned_cfg = fixed_variant(cfg)
    tuned_cfg = dataclasses.replace(
        tuned_cfg, controller=dataclasses.replace(tuned_cfg.controller, gains=tuple(tg["gains"]))
    )
    tuned = sim(tuned_cfg)
    bar.step()
    rows = {}
    for k in INDEX_NAMES:
        pf, pa, ppi = PAPER_TABLE1.get(k, (None, None, None))
        f, a, t = fixed["metrics"][k], adaptive["metrics"][k], tuned["metrics"][k]
        rows[k] = dict(
            paper_fixed=pf, paper_adaptive=pa, paper_PI=ppi, fixed=f, adaptive=a, PI=_pi(f, a),
            tuned_fixed=t, PI_tuned=_pi(t, a),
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
        reading=cfg.network.inputs,
        eta=list(cfg.adaptation.eta),
        transient=cfg.metrics.transient,
        nominal_error=cfg.adaptation.nominal_error,
        seeds=list(seeds),
        plant=plant or "simulated",
        torque=torque(cfg),
        logs=dict(fixed=fixed["log"], adaptive=adaptive["log"], tuned=tuned["log"]),
    )
    env = [envelope_use(r["log"], cfg.platform.envelope, cfg.sim.control_period)
           for r in (fixed, adaptive, tuned)]  # fmt: skip
    if env[0] is not None:  # the platform states the range its model was identified over
        result["envelope"] = max(env, key=lambda e: e["share"])
    if study:
        result["eta_study"] = eta_study(cfg, scales, seeds, bar=bar, plant=plant)
        # one change at a time against the strongest baseline: adaptation started from the
        # tuned gains, against those gains held fixed
        start = dataclasses.replace(
            cfg, controller=dataclasses.replace(cfg.controller, gains=tuple(tg["gains"]))
        )
        result["from_tuned"] = eta_study(
            start, scales, seeds, bar=bar, runs=own_sources(start), plant=plant
        )
        if plant is None:  # each adaptive run's final gains, held fixed from t = 0
            held_fixed(fixed_variant(cfg), result["eta_study"])
        for study_rows, base in (("eta_study", "fixed"), ("from_tuned", "tuned_fixed")):
            for r in result[study_rows]:
                for p in (r, *r["per_seed"]):
                    p["PI"] = {k: _pi(rows[k][base], p[k]) if p["finite"] else None for k in rows}
                    p.update(chaos(rows["mse"][base], p))
                    p["PI_tuned"] = {k: _pi(rows[k]["tuned_fixed"], p[k]) if p["finite"]
                                     else None for k in rows}  # fmt: skip
    return result


def torque(cfg: Config) -> str:
    """The platform's wheel torque limit as a verdict's conditions name it."""
    if cfg.platform.kind == "velocity_input":
        a = cfg.platform.wheel_accel
        return "unlimited wheel torque" if all(np.isinf(a)) else f"wheel accelerations ≤ {a}"
    t = cfg.robot.torque_limit
    return f"wheel torque ≤ {t:g} N m" if np.isfinite(t) else "unlimited wheel torque"


def runner(plant: str | None):  # `simulate`, or `on_plant` on the outside plant `plant`
    return simulate if plant is None else (lambda c: on_plant(c, plant))


def _pi(fixed, adaptive):
    """PI (Eq. 67), None where either index is undefined (a part without samples)."""
    if fixed is None or adaptive is None or not np.isfinite(adaptive):
        return None
    return PI(fixed, adaptive)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Table1Result(Result):
    """`wmrjax table1`'s result, DIR/table1.json: `table1`'s record and its page, table1.md."""

    FILE = "table1.json"
    config: str
    rows: dict  # index (mse, smc_u, smc_w) -> paper's, fixed, adaptive, tuned values and PI
    caveat: str
    fixed_gains: list
    adaptive_final_gains: list
    tuned_gains: dict  # `baseline.tuned_gains`
    diverged_at: dict  # run -> the time it diverged, or None
    status: str  # ok or diverged
    jacobian: str
    reading: str
    eta: list
    transient: float
    nominal_error: float
    seeds: list
    plant: str
    torque: str
    envelope: dict | None = optional()  # `metrics.envelope_use` where the platform states one
    eta_study: list | None = optional()  # `eta_study`'s rows
    from_tuned: list | None = optional()  # the same, started from the tuned gains
    markdown: str


def run(cfg: Config, workdir: Path, study: bool = True, quiet: bool = True, plant=None):
    """`wmrjax table1`: DIR/table1.json, table1.md and the two runs' logs.npz (on an outside
    plant with `plant`)."""
    workdir = Path(workdir)
    with Bar("table1", quiet, total=pieces(cfg, study, plant)) as bar:
        res = table1(cfg, study=study, bar=bar, plant=plant)
    logs = res.pop("logs")
    out = Table1Result(workdir=workdir, markdown=markdown(res), **res)
    out.write()
    io.write_text(workdir / "table1.md", out.markdown)
    io.write_npz(
        workdir / "logs.npz",
        {f"{run}_{k}": v for run, log in logs.items() for k, v in log.items()},
    )
    return out


def report(res: Table1Result) -> str:
    warn = envelope_warning("the Table 1 protocol", res.envelope)
    return (
        res.markdown
        + (warn + "\n" if warn else "")
        + (f"wrote {res.workdir}/table1.json, table1.md, logs.npz")
    )
