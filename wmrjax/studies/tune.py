"""Differentiable tuning through the whole closed loop (beyond the paper).

The loss of an entire rollout,
    L(θ) = mean over members [ MSE + w_u SMC_u/N + w_ω SMC_ω/N + w_s Σ_k |v_c(k) − v_c(k−1)|²/N ],
is differentiated with `jax.value_and_grad` through the `lax.scan` of every period (loop,
substeps, the network's training and the adaptation included) and minimised with Adam.  θ are
traced config values (`config.tunable()`), each in the space its domain gives
(`config.transform`): log space for a positive key, logit space for one in [0, 1).  The
members are the training references × initial poses; `jax.checkpoint` bounds the memory.

Generalisation is judged on held-out poses, references and both (`groups`), before and after
tuning, with the MSE split into its transient and steady parts ([metrics] transient).
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import config as C
from .. import io, rollout
from ..descent import descend
from ..metrics import envelope_warning
from ..progress import Bar
from .result import Result, optional
from .run import run_and_write


def _to_theta(name, x):
    return C.transform(name)[0](x)


def _from_theta(name, th):
    return C.transform(name)[1](th)


def _value(pb, name):
    return C.leaf(pb, C.KEYS[name]["to"])


def members(cfg: C.Config, refs: tuple, poses: tuple):
    """(Reference batch, s0 batch): every reference file's path × every initial pose."""
    folder = Path(cfg.source.split(" (with")[0]).parent
    base = C.to_problem(cfg)
    rs = [C.to_problem(C.load(folder / f)).ref for f in refs] if refs else [base.ref]
    ps = [jnp.asarray(p + cfg.sim.initial_velocity, base.s0.dtype) for p in poses] or [base.s0]
    pairs = list(itertools.product(rs, ps))
    return (
        jax.tree.map(lambda *x: jnp.stack(x), *[r for r, _ in pairs]),
        jnp.stack([p for _, p in pairs]),
    )


def initial_theta(cfg: C.Config, params) -> dict:
    base = C.to_problem(cfg)
    out = {}
    for name in params:
        v = _value(base, name)
        ok, why = C.acts(name, base)
        if not ok:
            raise C.ConfigError(f"{cfg.source}: [tune] params: {name} {why}, so it is not tuned")
        th = _to_theta(name, v)
        if not bool(jnp.all(jnp.isfinite(th))):
            raise C.ConfigError(
                f"{cfg.source}: [tune] params: {name} must start "
                f"{C.transform(name)[2]} to be tuned, got {np.asarray(v).tolist()}"
            )
        out[name] = th
    return out


def with_values(pb, values: dict):
    for name, v in values.items():
        pb = C.set_leaf(pb, C.KEYS[name]["to"], v)
    return pb


def loss_fn(theta: dict, pb, refs, s0s, tc: C.TuneConfig, checkpoint: bool):
    values = {k: _from_theta(k, th) for k, th in theta.items()}
    q = with_values(pb, values)

    def one(ref, s0):
        m = rollout.run(
            eqx.tree_at(lambda p: (p.ref, p.q0, p.v0), q, (ref, s0[:3], s0[3:])),
            log=False,
            checkpoint=checkpoint,
        ).metrics
        return (
            m.mse
            + (
                tc.weight_smc_u * m.smc_u
                + tc.weight_smc_w * m.smc_w
                + tc.weight_smoothness * m.smoothness
            )
            / pb.N,
            m.mse,
        )

    loss, mse = jax.vmap(one)(refs, s0s)
    return jnp.mean(loss), jnp.mean(mse)


@eqx.filter_jit
def _value_and_grad(theta, pb, refs, s0s, tc, checkpoint):
    return jax.value_and_grad(loss_fn, has_aux=True)(theta, pb, refs, s0s, tc, checkpoint)


@eqx.filter_jit
def _loss(theta, pb, refs, s0s, tc):
    return loss_fn(theta, pb, refs, s0s, tc, False)


def tune(cfg: C.Config, bar: Bar | None = None) -> dict:
    """Adam on `loss_fn` for [tune] steps, then `evaluation`; one `bar` step per gradient step,
    the final loss and each evaluated set."""
    tc = cfg.tune
    bar = bar or Bar()
    bar.expect(pieces(tc))
    pb = C.to_problem(cfg)
    theta = initial_theta(cfg, tc.params)
    refs, s0s = members(cfg, tc.train_references, tc.initial_poses)
    history = []

    def see(i, theta, loss, mse):
        history.append(dict(step=i, loss=float(loss), mse=float(mse)))
        bar.step(loss=f"{float(loss):.4g}")

    def stop(i, loss, g):  # one problem: a non-finite loss or gradient ends the tuning
        bad = [k for k, v in g.items() if not bool(jnp.all(jnp.isfinite(v)))]
        if np.isfinite(float(loss)) and not bad:
            return None
        bar.step(tc.steps - 1 - i)  # the steps not taken
        finite = np.isfinite(float(loss))
        return "non-finite " + ("loss" if not finite else f"gradient of {', '.join(bad)}")

    def accept(i, step):  # the value a step maps to (e.g. exp of a log-space step) is finite
        bad = [k for k, th in step.items() if not bool(jnp.all(jnp.isfinite(_from_theta(k, th))))]
        if not bad:
            return None
        bar.step(tc.steps - 1 - i)
        return f"non-finite value of {', '.join(bad)} after the step"

    def value_and_grad(theta, i):
        return _value_and_grad(theta, pb, refs, s0s, tc, tc.checkpoint)

    theta, stopped = descend(
        value_and_grad, theta, tc.steps, tc.learning_rate, see, stop, accept, evaluate_last=False
    )
    final, final_mse = _loss(theta, pb, refs, s0s, tc)
    bar.step()
    history.append(dict(step=len(history), loss=float(final), mse=float(final_mse)))
    initial = {k: np.asarray(_value(pb, k)).tolist() for k in tc.params}
    tuned = {k: np.asarray(_from_theta(k, th)).tolist() for k, th in theta.items()}
    out = dict(
        params=list(tc.params),
        initial=initial,
        tuned=tuned,
        history=history,
        train_members=int(s0s.shape[0]),
        status="ok" if stopped is None else "stopped",
        stopped=stopped,
        tuned_after_steps=tc.steps if stopped is None else stopped["step"],
    )
    out["evaluation"] = evaluation(cfg, pb, initial_theta(cfg, tc.params), theta, bar)
    return out


def pieces(tc: C.TuneConfig) -> int:
    """The progress bar's pieces of `tune`: each step, the final loss, each evaluated set's two."""
    return tc.steps + 1 + 2 * len(groups(tc))


def groups(tc: C.TuneConfig) -> list:
    """(role, references, poses) of each evaluated set: the training set, then each held-out
    combination the config names (a reference or a pose not seen in training, or both)."""
    train_r, train_p = tc.train_references, tc.initial_poses
    out = [("training", train_r, train_p)]
    if tc.held_out_poses:
        out.append(("held-out poses", train_r, tc.held_out_poses))
    if tc.held_out_references:
        out.append(("held-out references", tc.held_out_references, train_p))
    if tc.held_out_references and tc.held_out_poses:
        out.append(("held-out both", tc.held_out_references, tc.held_out_poses))
    return out


@eqx.filter_jit
def _e_tr(theta, pb, refs, s0s):
    """e_tr(k) (Eq. 63) of every member and period, (members, N)."""
    q = with_values(pb, {k: _from_theta(k, th) for k, th in theta.items()})

    def one(ref, s0):
        return rollout.run(eqx.tree_at(lambda p: (p.ref, p.q0, p.v0), q, (ref, s0[:3], s0[3:])))

    return jax.vmap(one)(refs, s0s).log["e_tr"]


def split(e_tr: np.ndarray, n_transient: int) -> dict:
    """MSE over all periods, over the first n_transient (the transient) and over the rest (the
    steady error), each the mean over members of that member's mean e_tr²; None where a part
    is empty."""
    e2 = np.asarray(e_tr, float) ** 2

    def mse(part):
        return float(np.mean(part.mean(axis=1))) if part.shape[1] else None

    return dict(
        mse=mse(e2), transient_mse=mse(e2[:, :n_transient]), steady_mse=mse(e2[:, n_transient:])
    )


def evaluation(cfg: C.Config, pb, theta0: dict, theta: dict, bar: Bar | None = None) -> dict:
    """The MSE, its transient and its steady part, before and after tuning, on every set of
    `groups`."""
    tc, bar = cfg.tune, bar or Bar()
    n = pb.N_tr  # [metrics] transient
    sets = []
    for role, refs, poses in groups(tc):
        r, s0s = members(cfg, refs, poses)
        sets.append(
            dict(
                role=role,
                references=list(refs) or ["(this config's)"],
                poses=[list(p) for p in poses] or [list(cfg.sim.initial_pose)],
                members=int(s0s.shape[0]),
                initial=split(_e_tr(theta0, pb, r, s0s), n),
                tuned=split(_e_tr(theta, pb, r, s0s), n),
            )
        )
        bar.step(2)
    return dict(transient_s=n * cfg.sim.control_period, transient_periods=n, groups=sets)


def tuned_config(cfg: C.Config, tuned: dict) -> C.Config:
    """The config with the tuned values written in (for a run, or as a starting point)."""
    for name, v in tuned.items():
        section, key = name.split(".")
        sec = getattr(cfg, section)
        cfg = dataclasses.replace(
            cfg,
            **{section: dataclasses.replace(sec, **{key: tuple(v) if isinstance(v, list) else v})},
        )
    return cfg


@dataclasses.dataclass(frozen=True, kw_only=True)
class TuneResult(Result):
    """`wmrjax tune`'s result, DIR/tune.json: `tune`'s record and the config it tuned."""

    FILE = "tune.json"
    params: list
    initial: dict  # param -> its value before tuning
    tuned: dict  # param -> its value after
    history: list  # per step: step, loss, mse
    train_members: int
    status: str  # ok or stopped
    stopped: dict | None  # step and reason, where a step was not finite
    tuned_after_steps: int
    evaluation: dict  # `evaluation`
    config: str
    envelope: dict | None = optional()  # the tuned run beyond the platform's stated envelope


def run(cfg: C.Config, workdir: Path, quiet: bool = True) -> TuneResult:
    """`wmrjax tune`: DIR/tune.json, loss.png and a run with the tuned values in DIR/run/."""
    from .. import plots

    initial_theta(cfg, cfg.tune.params)  # refuse starting values outside the domain early
    workdir = Path(workdir)
    print(f"{cfg.source}: tuning {', '.join(cfg.tune.params)} for {cfg.tune.steps} steps")
    with Bar("tune", quiet, total=pieces(cfg.tune)) as bar:
        res = tune(cfg, bar)
    tuned = run_and_write(tuned_config(cfg, res["tuned"]), workdir / "run")
    out = TuneResult(workdir=workdir, config=cfg.source, envelope=tuned.get("envelope"), **res)
    out.write()
    io.write_figure(workdir / "loss.png", plots.loss_curve(out.history))
    return out


def _g(x) -> str:
    return "—" if x is None else f"{x:.4g}"


def report(res: TuneResult) -> str:
    h = res.history
    lines = []
    if res.status == "stopped":
        st = res.stopped
        lines.append(
            f"  stopped at step {st['step']}: {st['reason']}; the tuned values below are those "
            f"after {res.tuned_after_steps} finite steps (tune.json: status = stopped)"
        )
    lines.append(
        f"  training loss {h[0]['loss']:.6g} -> {h[-1]['loss']:.6g} ({res.train_members} members)"
    )
    for k in res.params:
        tuned = res.tuned[k]
        tuned = [round(v, 6) for v in tuned] if isinstance(tuned, list) else round(tuned, 6)
        lines.append(f"  {k}: {res.initial[k]} -> {tuned}")
    ev = res.evaluation
    t = f"{ev['transient_s']:g} s"
    lines.append(
        f"  MSE [m²] before -> after tuning: all periods; the first {t} (transient); "
        "after them (steady)"
    )
    for g in ev["groups"]:
        cells = [
            f"{_g(g['initial'][k])} -> {_g(g['tuned'][k])}"
            for k in ("mse", "transient_mse", "steady_mse")
        ]
        lines.append(f"  {g['role']:<20} ({g['members']} members)  " + "; ".join(cells))
    warn = envelope_warning("the run with the tuned values", res.envelope)
    lines += [warn] if warn else []
    lines.append(f"wrote {res.workdir}/tune.json, loss.png, run/")
    return "\n".join(lines)
