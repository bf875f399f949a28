"""Differentiable tuning through the whole closed loop (beyond the paper).

The paper tunes its fixed gains by hand and its adaptive law looks one period ahead.  Here the
loss of an entire rollout,
    L(θ) = mean over members [ MSE + w_u SMC_u/N + w_ω SMC_ω/N + w_s Σ_k |v_c(k) − v_c(k−1)|²/N ],
is differentiated with `jax.value_and_grad` through the `lax.scan` of every period (the PD loop,
the substeps, the network's training and the gain adaptation included) and minimised with Adam.
θ are the chosen traced values (`config.tunable()`: every continuous key), each in the space
its declared domain gives (`config.transform`): log space for a positive key, so gains stay
positive, logit space for one in [0, 1) such as β, none for a real one.  The members are the
product of the training references and initial poses; `jax.checkpoint` on the period step keeps
memory bounded for long horizons.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import config as C
from .. import rollout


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
        ok, why = C.traced(name, base)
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


def tune(cfg: C.Config, log_every: int = 0) -> dict:
    tc = cfg.tune
    pb = C.to_problem(cfg)
    theta = initial_theta(cfg, tc.params)
    refs, s0s = members(cfg, tc.train_references, tc.initial_poses)
    opt = optax.adam(tc.learning_rate)
    state = opt.init(theta)
    history, stopped = [], None
    for i in range(tc.steps):
        (loss, mse), g = _value_and_grad(theta, pb, refs, s0s, tc, tc.checkpoint)
        history.append(dict(step=i, loss=float(loss), mse=float(mse)))
        if log_every and i % log_every == 0:
            print(f"  step {i:4d}  loss {float(loss):.6g}  MSE {float(mse):.6g}")
        bad = [k for k, v in g.items() if not bool(jnp.all(jnp.isfinite(v)))]
        if not np.isfinite(float(loss)) or bad:
            what = "loss" if not np.isfinite(float(loss)) else f"gradient of {', '.join(bad)}"
            stopped = dict(step=i, reason=f"non-finite {what}")
            break  # theta stays the last finite step's
        updates, state = opt.update(g, state, theta)
        theta = optax.apply_updates(theta, updates)
    final, final_mse = _loss(theta, pb, refs, s0s, tc)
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
        tuned_after_steps=len(history) if stopped is None else stopped["step"],
    )
    if tc.held_out_references:
        h_refs, h_s0s = members(cfg, tc.held_out_references, tc.initial_poses)
        th0 = initial_theta(cfg, tc.params)
        l0, m0 = _loss(th0, pb, h_refs, h_s0s, tc)
        l1, m1 = _loss(theta, pb, h_refs, h_s0s, tc)
        out["held_out"] = dict(
            references=list(tc.held_out_references),
            initial=dict(loss=float(l0), mse=float(m0)),
            tuned=dict(loss=float(l1), mse=float(m1)),
        )
    return out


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


def run(cfg: C.Config, workdir: Path) -> dict:
    """`wmrjax tune`: DIR/tune.json, loss.png and a run with the tuned values in DIR/run/."""
    from .. import io, plots
    from .run import run_and_write

    initial_theta(cfg, cfg.tune.params)  # refuse starting values outside the domain early
    workdir = Path(workdir)
    print(f"{cfg.source}: tuning {', '.join(cfg.tune.params)} for {cfg.tune.steps} steps")
    res = tune(cfg, log_every=max(1, cfg.tune.steps // 10))
    io.write_json(workdir / "tune.json", dict(res, config=cfg.source, provenance=io.provenance()))
    io.write_figure(workdir / "loss.png", plots.loss_curve(res["history"]))
    run_and_write(tuned_config(cfg, res["tuned"]), workdir / "run")
    return dict(res, workdir=workdir)


def report(res: dict) -> str:
    h = res["history"]
    lines = []
    if res["status"] == "stopped":
        st = res["stopped"]
        lines.append(
            f"  stopped at step {st['step']}: {st['reason']}; the tuned values below are those "
            f"after {res['tuned_after_steps']} finite steps (tune.json: status = stopped)"
        )
    lines.append(
        f"  training loss {h[0]['loss']:.6g} -> {h[-1]['loss']:.6g} "
        f"({res['train_members']} members)"
    )
    for k in res["params"]:
        tuned = res["tuned"][k]
        tuned = [round(v, 6) for v in tuned] if isinstance(tuned, list) else round(tuned, 6)
        lines.append(f"  {k}: {res['initial'][k]} -> {tuned}")
    if "held_out" in res:
        ho = res["held_out"]
        lines.append(
            f"  held-out {', '.join(ho['references'])}: MSE {ho['initial']['mse']:.6g} -> "
            f"{ho['tuned']['mse']:.6g}"
        )
    lines.append(f"wrote {res['workdir']}/tune.json, loss.png, run/")
    return "\n".join(lines)
