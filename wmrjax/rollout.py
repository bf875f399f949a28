"""The closed loop of Fig. 3 rolled out with one `lax.scan` over control periods.

A period k (MODEL.md, "Time"):
  1. sample s_k at t_k = k T_s; reference (q_r, v_r, ω_r)(t_k); e_p(k) (Eq. 26)
  2. v_c(k) = backstepping(e_p(k), v_r, ω_r, K(k))                              (Eq. 27)
  3. the platform runs the period under the held v_c(k) → s_{k+1}               (Eq. 25, 28–29)
     (with the exact source, `jax.jacfwd` gives J and s_{k+1} in one pass)
  4. the direct-model network learns the observed response (Sec. 3.2)
  5. the gains adapt: K(k+1) from e_p(k+1), J and ∂v_c/∂K(k)                     (Eq. 37–40)

Errors, metrics and logs use the samples k = 0 … N−1.  The scan carry holds the plant state, the
PD loop's last error, the gains and their optimizer state, and the network's weights and
optimizer state, so a whole run (after an optional warm-up scan that trains the network on
excitation commands, then resets the robot to its initial state) is pure and jit-able, and a
sweep is `vmap` of it.  `run(..., mode="metrics")` keeps running sums in the carry instead of
stacking a log, so memory does not grow with the horizon.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import optax
from jax import Array, lax

from . import direct_model, jacobians
from .adaptation import Adaptation, gain_gradient, optimizer, update
from .controllers import backstepping, tracking_error
from .dynamic_nn import DynamicNN, init_weights
from .platform import Platform, period, period_dynamic
from .references import Reference, evaluate


class Excitation(eqx.Module):
    """Warm-up commands: piecewise constant, u_c ~ U[u_lo, u_hi], ω_c ~ U[−ω_max, ω_max]."""

    u_lo: Array
    u_hi: Array
    w_max: Array


class Problem(eqx.Module):
    """Everything one closed-loop run needs: array leaves can be swept, static fields set the
    shapes and the program."""

    platform: Platform
    ref: Reference
    K0: Array  # initial gains (K_x, K_y, K_θ)
    adapt: Adaptation
    net_lr: Array  # learning rate of the direct-model network (Adam)
    net_seed: Array  # int seed of its initial weights and of the excitation
    excitation: Excitation
    s0: Array  # initial state (x, y, θ, u, ω)
    Ts: Array  # control period [s]
    dyn: DynamicNN  # the dynamic-level NN controller (used when controller == "dynamic_nn")
    delay: Array  # 1.0: the command of period k is applied in period k+1 (0.0: none)
    noise_v: Array  # std of the velocity measurement noise (u, ω) seen by the loops (noisy only)
    n: int = eqx.field(static=True)  # substeps per period
    N: int = eqx.field(static=True)  # periods
    integrator: str = eqx.field(static=True, default="rk4")
    controller: str = eqx.field(static=True, default="backstepping")  # or "dynamic_nn"
    noisy: bool = eqx.field(static=True, default=False)  # draw velocity measurement noise
    jacobian: str = eqx.field(static=True, default="none")  # "none" (fixed gains) or a source
    net_inputs: str = eqx.field(static=True, default="increment")
    net_optimizer: str = eqx.field(static=True, default="adam")  # "adam" or "sgd"
    hidden: int = eqx.field(static=True, default=16)
    warmup: int = eqx.field(static=True, default=0)  # excitation periods before tracking
    hold: int = eqx.field(static=True, default=1)  # periods each excitation command is held


class Carry(NamedTuple):
    s: Array
    e_c_prev: Array  # PD loop's last velocity error; the last command v_c for dynamic_nn
    K: Array
    opt_state: optax.OptState
    net: object  # array part of the direct-model network (None without one)
    net_opt: optax.OptState
    dyn: object  # (Ŵ, V̂) of the dynamic-level controller (None without it)
    ref: tuple  # (q_r, v_r, ω_r) at this sample, evaluated once in the period before
    acc: dict


def _uses_network(pb: Problem, record_jacobians: bool) -> bool:
    return pb.jacobian == "nn" or record_jacobians


def _network(pb: Problem, dtype):
    key = jax.random.key(pb.net_seed)
    model = direct_model.init(key, pb.net_inputs, pb.hidden, dtype)
    params, static = eqx.partition(model, eqx.is_array)
    return params, static, _net_optimizer(pb)


def _net_optimizer(pb: Problem) -> optax.GradientTransformation:
    return optax.adam(pb.net_lr) if pb.net_optimizer == "adam" else optax.sgd(pb.net_lr)


def _learn(pb, net, net_opt, static, opt, v_c, s, s1):
    """Step 4: one online training step on the latest observed period."""
    x = direct_model.features(pb.net_inputs, v_c, s)
    y = direct_model.target(pb.net_inputs, s, s1, pb.Ts)
    model, net_opt = direct_model.train_step(eqx.combine(net, static), net_opt, x, y, opt)
    return eqx.filter(model, eqx.is_array), net_opt, model


def excitation_samples(pb: Problem, key: Array, periods: int) -> dict:
    """Run the platform open loop from s0 under random piecewise-constant commands; return the
    samples (s_k, v_c(k), s_{k+1}) of every period, the direct model's training data."""
    dtype = pb.s0.dtype
    u = jax.random.uniform(key, (periods // pb.hold + 1, 2), dtype)
    ex = pb.excitation
    cmds = jnp.stack([ex.u_lo + (ex.u_hi - ex.u_lo) * u[:, 0], ex.w_max * (2 * u[:, 1] - 1)], 1)

    def body(c, k):
        s, e_prev = c
        v_c = cmds[k // pb.hold]
        s1, e1, _ = period(pb.platform, s, e_prev, v_c, k * pb.Ts, pb.Ts, pb.n, pb.integrator)
        return (s1, e1), dict(s=s, v_c=v_c, s_next=s1)

    _, data = lax.scan(body, (pb.s0, jnp.zeros(2, dtype)), jnp.arange(periods))
    return data


def _warmup(pb: Problem, net, net_opt, static, opt):
    """Train the network online, one step per period, on excitation from s0 (the robot is then
    reset to s0 for tracking)."""
    key = jax.random.fold_in(jax.random.key(pb.net_seed), 1)
    data = excitation_samples(pb, key, pb.warmup)

    def body(c, d):
        net, net_opt = c
        net, net_opt, _ = _learn(pb, net, net_opt, static, opt, d["v_c"], d["s"], d["s_next"])
        return (net, net_opt), None

    (net, net_opt), _ = lax.scan(body, (net, net_opt), data)
    return net, net_opt


def _accumulate(acc, e_tr, v_c, s, v_made):
    """Running sums of sample k; v_c: the command sent to the platform in period k, v_made: the
    one the controller made at sample k (they differ under a control delay)."""
    return dict(
        v_prev=v_made,
        smooth=acc["smooth"] + jnp.sum((v_made - acc["v_prev"]) ** 2),
        e2=acc["e2"] + e_tr**2,
        e_max=jnp.maximum(acc["e_max"], e_tr),
        smc_u=acc["smc_u"] + jnp.abs(v_c[0]),
        smc_w=acc["smc_w"] + jnp.abs(v_c[1]),
        smc_u_meas=acc["smc_u_meas"] + jnp.abs(s[3]),
        smc_w_meas=acc["smc_w_meas"] + jnp.abs(s[4]),
        finite=acc["finite"] & jnp.all(jnp.isfinite(s)),
    )


def init(pb: Problem, record_jacobians: bool = False) -> tuple[Carry, object]:
    """Initial carry (and the network's static part)."""
    dtype = pb.s0.dtype
    K = pb.K0
    q_r, v_r, w_r = evaluate(jnp.zeros((), dtype), pb.ref)
    v_c0 = backstepping(tracking_error(pb.s0[:3], q_r), v_r, w_r, K)
    e_c_prev = v_c0 - pb.s0[3:]  # no derivative kick at t = 0
    dyn = None
    if pb.controller == "dynamic_nn":
        e_c_prev = v_c0  # v̇_c(0) = 0
        dyn = init_weights(jax.random.fold_in(jax.random.key(pb.net_seed), 2), pb.dyn.hidden, dtype)
    net = net_opt = static = None
    if _uses_network(pb, record_jacobians):
        net, static, opt = _network(pb, dtype)
        net_opt = opt.init(net)
        if pb.warmup > 0:
            net, net_opt = _warmup(pb, net, net_opt, static, opt)
    z = jnp.zeros((), dtype)
    acc = dict(
        e2=z,
        e_max=z,
        smc_u=z,
        smc_w=z,
        smc_u_meas=z,
        smc_w_meas=z,
        smooth=z,
        v_prev=v_c0,
        finite=jnp.array(True),
    )
    ref = (q_r, v_r, w_r)
    carry = Carry(pb.s0, e_c_prev, K, optimizer(pb.adapt).init(K), net, net_opt, dyn, ref, acc)
    return carry, static


def step(pb: Problem, static, carry: Carry, k: Array, record_jacobians: bool = False):
    """One control period: (carry, k) -> (carry, log of sample k)."""
    s, e_prev, K = carry.s, carry.e_c_prev, carry.K
    t = k * pb.Ts
    q_r, v_r, w_r = carry.ref  # 1
    ref1 = evaluate(t + pb.Ts, pb.ref)  # the next sample's, for step 5 and the next period
    e_p = tracking_error(s[:3], q_r)
    v_c = backstepping(e_p, v_r, w_r, K)  # 2
    v_c_made = v_c
    v_c = v_c + pb.delay * (carry.acc["v_prev"] - v_c)  # sent: a one-period delay if delay = 1
    noise = None
    if pb.noisy:
        key = jax.random.fold_in(jax.random.fold_in(jax.random.key(pb.net_seed), 3), k)
        noise = pb.noise_v * jax.random.normal(key, (pb.n, 2), s.dtype)
    Js = {}
    args = (pb.platform, s, e_prev, v_c, t, pb.Ts, pb.n, pb.integrator, noise)
    dyn = carry.dyn
    if pb.controller == "dynamic_nn":  # 3, with the torque controller of Fig. 5
        vc_dot = (v_c - e_prev) / pb.Ts
        s1, dyn, tau = period_dynamic(
            pb.platform, pb.dyn, s, dyn, v_c, vc_dot, t, pb.Ts, pb.n, pb.integrator, noise
        )
        e1 = v_c
    elif pb.jacobian == "exact" or record_jacobians:  # 3
        Js["exact"], (s1, e1, tau) = jacobians.exact(*args)
    else:
        s1, e1, tau = period(*args)
    net, net_opt = carry.net, carry.net_opt
    if _uses_network(pb, record_jacobians):  # 4
        opt = _net_optimizer(pb)
        s_meas = s if noise is None else s.at[3:].add(noise[0])
        net, net_opt, model = _learn(pb, net, net_opt, static, opt, v_c, s_meas, s1)
        Js["nn"] = direct_model.jacobian(model, pb.net_inputs, v_c, s_meas, pb.Ts)
    if pb.jacobian == "analytic" or record_jacobians:
        Js["analytic"] = jacobians.analytic(pb.platform, s[2], pb.Ts)
    opt_state, K1 = carry.opt_state, K
    log = dict(t=t, s=s, q_r=q_r, v_r=v_r, w_r=w_r, e_p=e_p, v_c=v_c, tau=tau, K=K)
    if pb.jacobian != "none":  # 5
        e_p1 = tracking_error(s1[:3], ref1[0])
        g = gain_gradient(e_p1, s1[2], Js[pb.jacobian], e_p, v_r, pb.adapt.gamma)
        K1, opt_state = update(K, g, opt_state, pb.adapt)
        log.update(J=Js[pb.jacobian], grad=g)
    if record_jacobians:
        log.update({f"J_{name}": J for name, J in Js.items()})
    e_tr = jnp.hypot(e_p[0], e_p[1])  # |T_e (p_r − p)| = |p − p_r|  (Eq. 63)
    log["e_tr"] = e_tr
    acc = _accumulate(carry.acc, e_tr, v_c, s, v_c_made)
    if dyn is not None:
        log["W_norm"] = jnp.sqrt(jnp.sum(dyn[0] ** 2) + jnp.sum(dyn[1] ** 2))
    return Carry(s1, e1, K1, opt_state, net, net_opt, dyn, ref1, acc), log


def run(
    pb: Problem, mode: str = "log", record_jacobians: bool = False, checkpoint: bool = False
) -> dict:
    """Roll out N periods.  mode="log": the stacked log of every sample plus `final`;
    mode="metrics": only the running metrics and the final carry's state and gains.
    checkpoint=True scans in checkpointed blocks (`_scan_checkpointed`), so reverse-mode
    differentiation through the rollout keeps memory growing as √N, not N."""
    if mode not in ("log", "metrics"):
        raise ValueError(f"mode must be 'log' or 'metrics', got {mode!r}")
    carry, static = init(pb, record_jacobians)

    def body(c, k):
        c, log = step(pb, static, c, k, record_jacobians)
        return c, (log if mode == "log" else None)

    if checkpoint:
        carry, logs = _scan_checkpointed(body, carry, pb.N)
    else:
        carry, logs = lax.scan(body, carry, jnp.arange(pb.N))
    out = dict(metrics=metrics_from_acc(carry.acc, pb.N), final=dict(s=carry.s, K=carry.K))
    if mode == "log":
        out["log"] = logs
    return out


def _scan_checkpointed(body, carry, N: int):
    """lax.scan of `body` over k = 0 … N−1 in blocks of B ≈ √N periods, each block under
    `jax.checkpoint`: reverse mode keeps one carry per block and recomputes a block's periods
    (themselves checkpointed) when it gets there, so memory grows as √N instead of N."""
    B = max(1, math.isqrt(N))
    nb, rest = divmod(N, B)
    step = jax.checkpoint(body)

    @jax.checkpoint
    def block(c, ks):
        return lax.scan(step, c, ks)

    carry, logs = lax.scan(block, carry, jnp.arange(nb * B).reshape(nb, B))
    logs = jax.tree.map(lambda x: x.reshape(nb * B, *x.shape[2:]), logs)
    if rest:
        carry, tail = lax.scan(step, carry, jnp.arange(nb * B, N))
        logs = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), logs, tail)
    return carry, logs


def metrics_from_acc(acc: dict, N: int) -> dict:
    """MSE, RMSE, max error and SMC (Eq. 64–66) from the running sums."""
    mse = acc["e2"] / N
    return dict(
        mse=mse,
        rmse=jnp.sqrt(mse),
        max_error=acc["e_max"],
        smc_u=acc["smc_u"],
        smc_w=acc["smc_w"],
        smc_u_measured=acc["smc_u_meas"],
        smc_w_measured=acc["smc_w_meas"],
        smoothness=acc["smooth"],
        finite=acc["finite"],
    )
