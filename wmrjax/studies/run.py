"""Run a validated config and write its results: DIR/metrics.json, log.npz, config.json, run.png."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import io, metrics, plant, plots, rollout
from ..config import LAWS, SOURCES, Config, periods, source, to_problem, variants
from .result import Result
from .verdicts import CHAOS_STEP


@eqx.filter_jit
def _run_log(pb, record: tuple):
    return rollout.run(pb, record=record)


def recorded(cfg: Config) -> tuple:
    """Every Jacobian source defined for the config's platform, to log beside the run's own
    (`--jacobians`; Eq. 52 has no meaning under the dynamic-level controller)."""
    platform = variants(cfg)["platform"]
    sources = (source(cfg, name) for name in SOURCES)
    return tuple(s for s in sources if s.applies_to(platform))


def simulate(cfg: Config, record_jacobians: bool = False) -> dict:
    """The host copy of a run's log (θ_r unwrapped) and its metrics."""
    pb = to_problem(cfg)
    out = _run_log(pb, recorded(cfg) if record_jacobians else ())
    log = metrics.unwrap_log(out.log)
    at = metrics.diverged_at(log, out.final.s)
    return dict(
        log=log,
        metrics=metrics.summary(log, out.final.K, pb.N_tr),
        finite=bool(out.metrics.finite),
        status="ok" if at is None else "diverged",
        diverged_at=at,
    )


@eqx.filter_jit
def _run_seeds(pb, seeds, record: tuple = ()):
    return rollout.sweep_over(pb, lambda p: p.seed, seeds, record=record)


def nudged(pb):
    """pb with its initial y moved by `verdicts.CHAOS_STEP` relative (absolute where it is 0):
    a run whose PI then moves by more than `verdicts.CHAOS_POINTS` is chaotic."""
    y = pb.q0[1]
    dy = jnp.where(y != 0, jnp.abs(y), jnp.ones_like(y)) * CHAOS_STEP
    return eqx.tree_at(lambda p: p.q0, pb, pb.q0.at[1].add(dy))


def simulate_seeds(
    cfg: Config, seeds, record_jacobians: bool = False, twin: bool = False
) -> list[dict]:
    """`simulate` for every network seed (its weights, its excitation, the noise) as one
    vmapped call: [{seed, log, metrics, status, diverged_at}] in the order of `seeds`; with
    `twin`, each also with `twin`, the same run `nudged` ({log, metrics}: the chaos test)."""
    pb = to_problem(cfg)
    record = recorded(cfg) if record_jacobians else ()
    results = _seed_results(pb, seeds, record)
    if twin:
        for r, t in zip(results, _seed_results(nudged(pb), seeds, ())):
            r["twin"] = dict(log=t["log"], metrics=t["metrics"])
    return results


def _seed_results(pb, seeds, record: tuple) -> list[dict]:
    out = jax.device_get(_run_seeds(pb, jnp.asarray(seeds, pb.seed.dtype), record))
    results = []
    for i, seed in enumerate(seeds):
        one = jax.tree.map(lambda x: x[i], out)
        log = metrics.unwrap_log(one.log)
        at = metrics.diverged_at(log, one.final.s)
        results.append(
            dict(
                seed=int(seed),
                log=log,
                metrics=metrics.summary(log, one.final.K, pb.N_tr),
                status="ok" if at is None else "diverged",
                diverged_at=at,
            )
        )
    return results


def on_plant(cfg: Config, name: str, progress=None, plant_cfg: Config | None = None) -> dict:
    """`simulate`'s result for the config's controller on an outside plant (`plant.run_on`),
    made from `plant_cfg` (default: cfg; it differs where the controller's model does)."""
    state, log, s_final = plant.run_on(cfg, name, progress, plant_cfg)
    log = metrics.unwrap_log(log)
    at = metrics.diverged_at(log, s_final)
    finite = bool(np.all(np.isfinite(s_final)) and at is None)
    K = np.asarray(state.carry.gains.K)
    return dict(
        log=log,
        metrics=metrics.summary(log, K, int(to_problem(cfg).N_tr)),
        finite=finite,
        status="ok" if at is None else "diverged",
        diverged_at=at,
        plant=name,
    )


def limits(cfg: Config, log: dict) -> dict:
    """`metrics.limit_use` of a run's log against the config's platform limits."""
    return metrics.limit_use(log, cfg.platform.u_max, cfg.platform.w_max, cfg.robot.torque_limit)


def run_and_write(
    cfg: Config, out: Path, figure: bool = True, record_jacobians: bool = False, plant=None
) -> dict:
    """Run cfg (on the outside plant `plant` where given) and write its folder `out`
    (`io.RUN_FILES`, `io.RUN_FIGURE`), replaced whole: it never holds parts of two runs.  The
    run's result, with `record`, what metrics.json holds."""
    result = on_plant(cfg, plant) if plant else simulate(cfg, record_jacobians)
    log = result["log"]
    status = dict(finite=result["finite"], status=result["status"], plant=plant or "simulated")
    gains = LAWS[cfg.controller.law].gains
    fig = plots.run_figure(log, Path(cfg.source).name, gains) if figure else None

    use = limits(cfg, log)
    env = metrics.envelope_use(log, cfg.platform.envelope, cfg.sim.control_period)
    if env is not None:
        result["envelope"] = env

    result["record"] = dict(result["metrics"], **status, diverged_at=result["diverged_at"],
                            limits=use, **({} if env is None else dict(envelope=env)))  # fmt: skip

    def write(folder: Path):
        io.write_npz(folder / "log.npz", log)
        io.write_json(folder / "metrics.json", result["record"])
        io.write_json(
            folder / "config.json",
            dict(config=cfg.to_dict(), source=cfg.source, provenance=io.provenance()),
        )
        if fig is not None:
            io.write_figure(folder / io.RUN_FIGURE, fig)

    io.replace_folder(Path(out), write)
    return result


def metrics_table(m: dict, source: str, config: dict) -> str:
    """The indices of a run (`m`, metrics.json's) under a line naming its config."""
    rows = [
        ("MSE [m²]", m["mse"]),
        ("RMSE [m]", m["rmse"]),
        ("max error [m]", m["max_error"]),
        ("final error [m]", m["final_error"]),
        ("SMC_u (commanded)", m["smc_u"]),
        ("SMC_ω (commanded)", m["smc_w"]),
        ("SMC_u (measured)", m["smc_u_measured"]),
        ("SMC_ω (measured)", m["smc_w_measured"]),
    ]
    K = ", ".join(f"{k:.4g}" for k in m["final_gains"])
    sim = config["sim"]
    N = periods(sim["duration"], sim["control_period"])
    lines = [
        f"{source}: {config['reference']['kind']}, {N} periods of {sim['control_period']} s",
        *(f"  {name:<20} {val:12.6g}" for name, val in rows),
        f"  {'final gains':<20} ({K})",
    ]
    return "\n".join(lines)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunResult(Result):
    """`wmrjax run`'s result, the run folder: `metrics` (metrics.json: `metrics.summary`'s
    indices, status, plant and limit use), `log` (log.npz), `config` (config.json's, as a
    dict) and its `source`.  `read(folder)` reads a folder that `wmrjax run` wrote."""

    metrics: dict
    log: dict
    config: dict
    source: str

    @property
    def status(self) -> str:
        return self.metrics.get("status", "ok")

    @classmethod
    def read(cls, folder) -> RunResult:
        r = io.read_run(folder)
        return cls(workdir=r["folder"], metrics=r["metrics"], log=r["log"], config=r["config"],
                   source=r["source"])  # fmt: skip


def run(
    cfg: Config, workdir: Path, figure=True, extra_figure=None, record_jacobians=False, plant=None
) -> RunResult:
    """`wmrjax run`: one config, its files in workdir; on an outside plant with `plant`."""
    result = run_and_write(cfg, workdir, figure, record_jacobians, plant)
    if extra_figure:
        law = LAWS[cfg.controller.law]
        io.write_figure(
            extra_figure, plots.run_figure(result["log"], Path(cfg.source).name, law.gains)
        )
    return RunResult(workdir=Path(workdir), metrics=result["record"], log=result["log"],
                     config=cfg.to_dict(), source=cfg.source)  # fmt: skip


def report(res: RunResult) -> str:
    m = res.metrics
    lines = [metrics_table(m, res.source, res.config)]
    if res.status == "diverged":
        lines.append(
            f"  diverged at t = {m['diverged_at']:g} s (the first non-finite sample): the "
            "metrics are not defined; metrics.json says status = diverged"
        )
    warn = metrics.envelope_warning("this run", m.get("envelope"))
    return "\n".join(lines + ([warn] if warn else []) + [f"wrote {res.workdir}/"])
