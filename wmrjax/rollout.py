"""The closed loop of Fig. 3 rolled out with one `lax.scan` over control periods.

A period k (docs/MODEL.md §Time), as `step` reads it:
  1. sample s_k at t_k = k T_s; the reference (q_r, v_r, ω_r)(t_k); e_p(k)           (Eq. 26)
  2. v_c(k) = law(e_p(k), v_r, ω_r, K(k))                                         (Eq. 27)
  3. the platform runs the period under the held (limited) v_c(k) → s_{k+1}   (Eq. 25, 28–29)
  4. each Jacobian source observes the period and gives J                  (Eq. 34, Sec. 3.2)
  5. the gains adapt: K(k+1) from e_p(k+1), J and ∂v_c/∂K(k) of the law     (Eq. 35, 37–40)

The variants are types (`Problem.platform`, `.law`, `.gains`, `.sensor`); the carry (`Carry`) holds
every state and the metrics' running sums (`Acc`), so a run is pure and jit-able.  `run`
returns `Rollout(metrics, final, log)`; `run(pb, log=False)` keeps only the sums, so memory does
not grow with the horizon; `sweep` runs many members in one loop, members last (`members`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array, lax
from jaxtyping import Float, Shaped

from . import members
from .adaptation import AbstractGains, GainState
from .controllers import tracked_pose, tracking_error
from .jacobians import Observation, linearise
from .laws import AbstractLaw, Kanayama
from .platform import AbstractPlatform, Quiet, VelocityNoise
from .references import Reference, evaluate


class Problem(eqx.Module):
    """Everything one closed-loop run needs: array leaves can be swept and differentiated;
    static fields set the shapes and the program."""

    platform: AbstractPlatform
    ref: Reference
    gains: AbstractGains
    sensor: Quiet | VelocityNoise  # measurement noise on the velocity the loops see
    q0: Float[Array, "3"]  # initial pose (x, y, θ)
    v0: Float[Array, "2"]  # initial velocity (u, ω)
    Ts: Float[Array, ""]  # control period [s]
    delay: Float[Array, ""]  # 1.0: the command of period k is applied in period k+1 (0.0: none)
    seed: Shaped[Array, ""]  # seed of the network's weights, its excitation and the noise
    n: int = eqx.field(static=True)  # substeps per period
    N: int = eqx.field(static=True)  # periods
    N_tr: int = eqx.field(static=True, default=0)  # the first N_tr samples: the transient part
    integrator: str = eqx.field(static=True, default="rk4")
    members: tuple = eqx.field(static=True, default=())  # (M,): M members last (`sweep`)
    law: AbstractLaw = eqx.field(default_factory=Kanayama)  # the kinematic law (`laws`)
    point: str = eqx.field(static=True, default="axle")  # tracked: "axle" or "centre_of_mass"

    @property
    def s0(self) -> Array:
        return members.concatenate([self.q0, self.v0])

    def tracked(self, q: Array) -> Array:
        """The tracked pose of an axle pose q (`controllers.tracked_pose`)."""
        return tracked_pose(q, self.platform.robot, self.point)


class Acc(NamedTuple):
    """Running sums over the samples (metrics-only runs keep nothing else)."""

    e2: Array
    e2_tr: Array  # the sums over the transient samples k < N_tr
    e_max: Array
    smc_u: Array
    smc_u_tr: Array
    smc_w: Array
    smc_w_tr: Array
    smc_u_meas: Array
    smc_w_meas: Array
    smooth: Array
    v_prev: Array  # the command made at the last sample (the one sent now under a delay)
    finite: Array


class Carry(NamedTuple):
    s: Array
    platform: Any  # a pytree: the platform's own state (`AbstractPlatform.init`)
    gains: GainState
    sources: tuple  # each Jacobian source's state
    ref: tuple  # (q_r, v_r, ω_r) at this sample, evaluated once in the period before
    acc: Acc


class Metrics(NamedTuple):
    """MSE, RMSE, max error and SMC (Eq. 63–66) of a run; MSE and SMC also over its transient
    samples k < N_tr and its steady ones (NaN where a part has no samples)."""

    mse: Array
    rmse: Array
    max_error: Array
    smc_u: Array
    smc_w: Array
    smc_u_measured: Array
    smc_w_measured: Array
    smoothness: Array  # Σ_k |v_c(k) − v_c(k−1)|²
    finite: Array
    mse_transient: Array
    mse_steady: Array
    smc_u_transient: Array
    smc_u_steady: Array
    smc_w_transient: Array
    smc_w_steady: Array


class Final(NamedTuple):
    s: Array  # the state after the last period
    K: Array  # the gains after the last period


class Rollout(NamedTuple):
    metrics: Metrics
    final: Final
    log: dict  # named arrays of every sample (log.npz); empty for run(..., log=False)


def sources(pb: Problem, record: tuple = ()) -> tuple:
    """The Jacobian sources a run evaluates: the gains' own, then those recorded beside it (a
    recorded source of the same type as the gains' is that one, not a second copy)."""
    own = pb.gains.sources
    return own + tuple(r for r in record if not any(type(r) is type(o) for o in own))


def _accumulate(acc: Acc, e_tr, v_c, s, v_made, transient) -> Acc:
    """Running sums of sample k; v_c: the command sent to the platform in period k, v_made: the
    one the controller made at sample k (they differ under a control delay); `transient`:
    whether k < N_tr."""

    def tr(x):
        return jnp.where(transient, x, jnp.zeros_like(x))

    return Acc(
        e2=acc.e2 + e_tr**2,
        e2_tr=acc.e2_tr + tr(e_tr**2),
        e_max=jnp.maximum(acc.e_max, e_tr),
        smc_u=acc.smc_u + jnp.abs(v_c[0]),
        smc_u_tr=acc.smc_u_tr + tr(jnp.abs(v_c[0])),
        smc_w=acc.smc_w + jnp.abs(v_c[1]),
        smc_w_tr=acc.smc_w_tr + tr(jnp.abs(v_c[1])),
        smc_u_meas=acc.smc_u_meas + jnp.abs(s[3]),
        smc_w_meas=acc.smc_w_meas + jnp.abs(s[4]),
        smooth=acc.smooth + jnp.sum((v_made - acc.v_prev) ** 2, axis=0),
        v_prev=v_made,
        finite=acc.finite & jnp.all(jnp.isfinite(s), axis=0),
    )


def init(pb: Problem, record: tuple = ()) -> Carry:
    """The carry before period 0."""
    dtype = pb.s0.dtype
    key = members.key(pb.seed)  # members last: one per member, or one of axis 1 if shared
    z = jnp.zeros(pb.members, dtype)
    q_r, v_r, w_r = evaluate(z, pb.ref)
    gains = pb.gains.init()
    v_c0 = pb.law.command(tracking_error(pb.tracked(pb.q0), q_r), v_r, w_r, gains.K)
    acc = Acc(z, z, z, z, z, z, z, z, z, z, v_c0, jnp.ones(z.shape, bool))
    return Carry(
        s=pb.s0,
        platform=pb.platform.init(key, pb.s0, pb.platform.limit(v_c0)),
        gains=gains,
        sources=tuple(src.init(pb, key) for src in sources(pb, record)),
        ref=(q_r, v_r, w_r),
        acc=acc,
    )


class Command(NamedTuple):
    """What the controller made at sample k (steps 1–2), kept for what it learns after the
    period (steps 4–5)."""

    s: Array  # the sample s_k
    t: Array
    ref1: tuple  # the reference at the next sample
    e_p: Array
    v_made: Array  # the command made at sample k
    v_c: Array  # the command sent in period k (v_made, or the last one under a delay)


def command(pb: Problem, carry: Carry, k: Array) -> Command:
    """Steps 1–2 of period k: the reference, the tracking error and the command sent."""
    s, t = carry.s, k * pb.Ts
    q_r, v_r, w_r = carry.ref  # 1
    ref1 = evaluate(t + pb.Ts, pb.ref)  # the next sample's, for step 5 and the next period
    e_p = tracking_error(pb.tracked(s[:3]), q_r)
    v_made = pb.law.command(e_p, v_r, w_r, carry.gains.K)  # 2
    v_c = v_made + pb.delay * (carry.acc.v_prev - v_made)  # sent: one period late if delay = 1
    return Command(s, t, ref1, e_p, v_made, v_c)


def learn(pb: Problem, carry: Carry, c: Command, obs, J_fwd, plat1, tau, k, record: tuple = ()):
    """Steps 4–5 after period k, from what a controller sees (`Observation`: s_k, its measured
    copy, v_c(k), s_{k+1}): each source's J, the gains' update, the log of sample k and the
    running sums: (carry, log)."""
    q_r, v_r, w_r = carry.ref
    srcs = sources(pb, record)
    seen = [src.observe(pb, st, obs, J_fwd) for src, st in zip(srcs, carry.sources)]  # 4
    Js = tuple(J for J, _ in seen)
    s1, e_p = obs.s1, c.e_p
    e_p1 = tracking_error(pb.tracked(s1[:3]), c.ref1[0])
    dvc_dK = pb.law.dvc_dK(e_p, v_r, w_r, carry.gains.K)  # unused (compiled out) if fixed
    gains1, glog = pb.gains.adapt(carry.gains, Js, e_p1, s1[2], dvc_dK)  # 5
    e_tr = jnp.hypot(e_p[0], e_p[1])  # |T_e (p_r − p)| = |p − p_r|  (Eq. 63)
    log = dict(t=c.t, s=c.s, q_r=q_r, v_r=v_r, w_r=w_r, e_p=e_p, v_c=c.v_c, tau=tau,
               K=carry.gains.K)  # fmt: skip
    log.update(glog, e_tr=e_tr, **pb.platform.log(plat1))
    if pb.point != "axle":  # the tracked point's (x, y), which e_tr measures from (Eq. 63)
        log["p"] = pb.tracked(c.s[:3])[:2]
    log.update({f"J_{src.name}": J for src, J in zip(srcs, Js) if record})
    acc = _accumulate(carry.acc, e_tr, c.v_c, c.s, c.v_made, k < pb.N_tr)
    return Carry(s1, plat1, gains1, tuple(st for _, st in seen), c.ref1, acc), log


def step(pb: Problem, carry: Carry, k: Array, record: tuple = ()):
    """One control period: (carry, k) -> (carry, log of sample k): the controller's command
    (`command`), the platform's period (3), and what the controller learns from it (`learn`)."""
    c = command(pb, carry, k)
    s = c.s
    noise = pb.sensor.draw(members.key(pb.seed), k, pb.n, s.dtype)
    (s1, plat1, tau), J_fwd = linearise(  # 3
        sources(pb, record),
        lambda v: pb.platform.period(carry.platform, s, v, c.t, pb.Ts, pb.n, pb.integrator, noise),
        c.v_c,
        pb.tracked,
    )
    obs = Observation(s, s if noise is None else s.at[3:].add(noise[0]), c.v_c, s1, pb.Ts, c.t)
    return learn(pb, carry, c, obs, J_fwd, plat1, tau, k, record)


def run(pb: Problem, log: bool = True, record: tuple = (), checkpoint: bool = False) -> Rollout:
    """Roll out N periods.  log=False keeps only the running metrics (memory flat in N);
    `record` logs J of each of these sources as J_<name>; checkpoint=True scans in checkpointed
    blocks (`_scan_checkpointed`), so reverse-mode differentiation through the rollout keeps
    memory growing as √N, not N."""
    if pb.members:
        members.check(pb, pb.members[-1])
    carry = init(pb, record)
    carry = jax.tree.map(lambda x: members.spread(x, pb.members), carry)  # each member its own

    def body(c, k):
        c1, entry = step(pb, c, k, record)
        c1 = jax.tree.map(lambda x, x0: jnp.broadcast_to(x, x0.shape), c1, c)
        return c1, (entry if log else None)

    if checkpoint:
        carry, logs = _scan_checkpointed(body, carry, pb.N)
    else:
        carry, logs = lax.scan(body, carry, jnp.arange(pb.N))
    m = metrics(carry.acc, pb.N, pb.N_tr)  # finite: every sample and the state after the
    m = m._replace(finite=m.finite & jnp.all(jnp.isfinite(carry.s), axis=0))
    return Rollout(m, Final(carry.s, carry.gains.K), logs if log else {})


def sweep(varying: Problem, fixed: Problem, **kw) -> Rollout:
    """`jax.vmap(lambda v: run(eqx.combine(v, fixed), **kw))(varying)`, computed members last.

    `varying` holds the leaves that differ between members, each with a leading member axis;
    `fixed` the rest (`eqx.partition`).  The loop runs once on arrays whose member axis is last
    (`members`): the varying leaves' axis is moved there, and every shared leaf gets a member
    axis of size 1, which broadcasts over the members without being copied for each (a shared
    seed too: its random draws are made once), except a shared reference kind, a static int
    that stays one kind (its path alone is compiled, `references`); `Problem.members` says how
    many members there are.  The result has the member axis first, as vmap's has; its numbers are
    vmap's up to the last bits of another summation order (tests/test_members.py)."""
    M = jax.tree.leaves(varying)[0].shape[0]
    members.check(varying, M, first=True)  # the user's layout, before any axis is moved

    def member_axis(x):
        return x[..., None] if eqx.is_array(x) else x

    last = jax.tree.map(lambda x: jnp.moveaxis(x, 0, -1), varying)
    shared = jax.tree.map(member_axis, fixed)  # a static int (a shared reference kind) as it is
    out = run(dataclasses.replace(eqx.combine(last, shared), members=(M,)), **kw)
    return jax.tree.map(lambda x: jnp.moveaxis(members.spread(x, (M,)), -1, 0), out)


def sweep_over(pb: Problem, where, values, **kw) -> Rollout:
    """`sweep` of pb with the leaves (or subtrees) `where(pb)` picks, as `eqx.tree_at` takes
    them, set to `values`, each with a leading member axis; every other leaf shared."""
    olds, news = jax.tree.leaves(where(pb)), jax.tree.leaves(values)
    M = jnp.shape(news[0])[0] if news and jnp.ndim(news[0]) else None
    for old, new in zip(olds, news):
        if M is None or jnp.shape(new) != (M, *jnp.shape(old)):
            expected = (
                "(M, " + ", ".join(map(str, jnp.shape(old))) + ")" if jnp.ndim(old) else "(M,)"
            )
            raise ValueError(
                f"sweep_over: values of shape {jnp.shape(new)} for a leaf of shape "
                f"{jnp.shape(old)}; expected {expected}: a leading member axis, then the leaf's"
            )
    mask = eqx.tree_at(where, jax.tree.map(lambda _: False, pb), replace_fn=lambda _: True)
    varying, fixed = eqx.partition(pb, mask)
    return sweep(eqx.tree_at(where, varying, values), fixed, **kw)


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


def metrics(acc: Acc, N: int, N_tr: int = 0) -> Metrics:
    """MSE, RMSE, max error and SMC (Eq. 64–66) from the running sums; their transient part
    (the first N_tr samples) and steady part (the other N − N_tr)."""
    mse = acc.e2 / N
    nan = jnp.full_like(mse, jnp.nan)
    tr = (lambda x: x) if N_tr else (lambda x: nan)
    ss = (lambda x: x) if N_tr < N else (lambda x: nan)
    return Metrics(
        mse=mse,
        rmse=jnp.sqrt(mse),
        max_error=acc.e_max,
        smc_u=acc.smc_u,
        smc_w=acc.smc_w,
        smc_u_measured=acc.smc_u_meas,
        smc_w_measured=acc.smc_w_meas,
        smoothness=acc.smooth,
        finite=acc.finite,
        mse_transient=tr(acc.e2_tr / max(N_tr, 1)),
        mse_steady=ss((acc.e2 - acc.e2_tr) / max(N - N_tr, 1)),
        smc_u_transient=tr(acc.smc_u_tr),
        smc_u_steady=ss(acc.smc_u - acc.smc_u_tr),
        smc_w_transient=tr(acc.smc_w_tr),
        smc_w_steady=ss(acc.smc_w - acc.smc_w_tr),
    )
