"""The direct-model network of Sec. 3.2 (Fig. 4, Eq. 53–62), learnt online (docs/MODEL.md
§The network).

One hidden layer of N tanh units and a linear output (the targets are scaled rather than the
output bounded; `output = "tanh"` bounds it as Eq. 53 does, under the increment reading).
Two readings: `increment` (default), inputs (u_c, ω_c, u, ω) and output the pose change over
one period in the robot frame divided by T_s, its input Jacobian scaled by T_s and rotated
into the world frame by the measured heading; `command` (the paper's literal one), inputs
(u_c, ω_c) and output the absolute pose at k+1, its input Jacobian used as J (Eq. 56).

The Jacobian is by forward-mode autodiff (Eq. 59–62 for this network).  Training is one optax
step per control period on the latest sample.  `forward` computes `eqx.nn.MLP`'s structure so
a members-last batch of weights runs as one network per member.  `adam` is Adam with
`optax.adam`'s constants in Kingma & Ba's folded form (their Sec. 2), with the derivative of
√ν taken as 0 where ν = 0, where optax's ∞ · 0 gives NaN.
"""

from __future__ import annotations

from typing import Any, ClassVar, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import optax
from jax import Array, lax
from jaxtyping import Float

from . import members
from .controllers import T_e
from .jacobians import AbstractJacobian
from .members import matmul, matvec, per_member, stack, transpose

INPUTS = {"increment": 4, "command": 2}


def init(key: Array, inputs: str, hidden: int, dtype, output: str = "linear") -> eqx.nn.MLP:
    """The network: `output` "linear" (the project's reading) or "tanh" (Eq. 53's)."""
    out = dict(final_activation=jnp.tanh) if output == "tanh" else {}
    return eqx.nn.MLP(INPUTS[inputs], 3, hidden, depth=1, activation=jnp.tanh, key=key,
                      dtype=dtype, **out)  # fmt: skip


def init_params(key: Array, inputs: str, hidden: int, dtype, output: str = "linear"):
    """The network's array leaves drawn from `key`, or from each member's key, members last."""
    return per_member(
        lambda k: eqx.filter(init(k, inputs, hidden, dtype, output), eqx.is_array), key
    )


def forward(model: eqx.nn.MLP, x: Array) -> Array:
    """q̂ = W₂ tanh(W₁ x + b₁) + b₂ (Eq. 53–55 with a linear output; tanh of it with
    `output = "tanh"`), `model(x)` written for one member's arrays or members-last ones."""
    hidden, out = model.layers
    h = model.activation(matvec(hidden.weight, x) + hidden.bias)
    return model.final_activation(matvec(out.weight, h) + out.bias)


def features(inputs: str, v_c: Array, s: Array) -> Array:
    return members.concatenate([v_c, s[3:]]) if inputs == "increment" else v_c


def target(inputs: str, s: Array, s_next: Array, Ts: Array, pose=None) -> Array:
    """What the network learns of the period s → s_next: the tracked pose's (`pose` of the axle
    pose, where given) change in the robot frame / T_s, or its pose at k+1."""
    q, q1 = (s[:3], s_next[:3]) if pose is None else (pose(s[:3]), pose(s_next[:3]))
    if inputs == "increment":
        return matvec(T_e(s[2]), q1 - q) / Ts
    return q1


def jacobian(model: eqx.nn.MLP, inputs: str, v_c: Array, s: Array, Ts: Array) -> Array:
    """Ĵ = ∂q̂(k+1)/∂v_c (3×2) in the world frame, one forward-mode column per input (under vmap,
    `jax.jacfwd`'s batch of both columns became small batched matrix products that XLA's CPU ran
    slower; benchmarks/NOTES.md)."""
    f = lambda vc: forward(model, features(inputs, vc, s))  # noqa: E731
    e = [jnp.zeros_like(v_c).at[i].set(1) for i in range(2)]  # the basis, in v_c's shape
    J = stack([jax.jvp(f, (v_c,), (e[i],))[1] for i in range(2)], axis=1)
    if inputs == "increment":
        return matmul(transpose(T_e(s[2])), Ts * J)
    return J


@jax.custom_jvp
def _sqrt(v):
    return jnp.sqrt(v)


@_sqrt.defjvp
def _sqrt_jvp(primals, tangents):
    (v,), (dv,) = primals, tangents
    r = jnp.sqrt(v)
    pos = v > 0
    return r, jnp.where(pos, dv / (2 * jnp.where(pos, r, 1)), 0)


class AdamState(NamedTuple):
    count: Array
    mu: Any
    nu: Any


def adam(lr, b1: float = 0.9, b2: float = 0.999, eps: float = 1e-8):
    """Adam with `optax.adam(lr)`'s constants in the folded form, with √ν differentiable at 0
    (module docstring), leaf by leaf with one step count."""

    def init(params):
        zeros = jax.tree.map(jnp.zeros_like, params)
        return AdamState(jnp.zeros([], jnp.int32), zeros, zeros)

    def update(g, state, params=None):
        count = state.count + 1
        mu = jax.tree.map(lambda g, m: (1 - b1) * g + b1 * m, g, state.mu)
        nu = jax.tree.map(lambda g, v: (1 - b2) * g**2 + b2 * v, g, state.nu)

        c1, c2 = 1 - b1**count, 1 - b2**count  # the bias corrections 1 − β₁ᵗ, 1 − β₂ᵗ
        dtype = jax.tree.leaves(mu)[0].dtype
        root_c2 = jnp.sqrt(c2.astype(dtype))
        alpha_t, eps_hat = lr * root_c2 / c1.astype(dtype), eps * root_c2

        def step(m, v):
            return -alpha_t * m / (_sqrt(v) + eps_hat)

        return jax.tree.map(step, mu, nu), AdamState(count, mu, nu)

    return optax.GradientTransformation(init, update)


def loss(model: eqx.nn.MLP, x: Array, y: Array) -> Array:
    """½ |q̂ − y|², summed over the members of a members-last batch (each member's gradient is
    its own)."""
    return 0.5 * jnp.sum((forward(model, x) - y) ** 2)


def train_step(model, opt_state, x: Array, y: Array, opt: optax.GradientTransformation):
    """One online gradient step on the latest sample (params, static) split by equinox."""
    grads = eqx.filter_grad(loss)(model, x, y)
    updates, opt_state = opt.update(grads, opt_state, eqx.filter(model, eqx.is_array))
    return eqx.apply_updates(model, updates), opt_state


class Excitation(eqx.Module):
    """Warm-up commands: piecewise constant, u_c ~ U[u_range], ω_c ~ U[−ω_max, ω_max]."""

    u_range: Float[Array, "2"]  # (2,) [m/s]
    w_max: Float[Array, ""]


READINGS = {"increment": "increments", "command": "command → pose"}  # [network] inputs


class NetState(NamedTuple):
    params: eqx.nn.MLP  # the network's array leaves (its structure: `Network.static`)
    opt_state: optax.OptState


class Network(AbstractJacobian):
    """The direct-model network as a Jacobian source: initialised from the run's seed, warmed up
    on `warmup` periods of excitation from the initial state (the robot is then reset), trained
    one step per period on the observed response, J its input Jacobian."""

    name: ClassVar[str] = "nn"
    label: ClassVar[str] = "NN J"
    style: ClassVar[tuple[str, str]] = ("C0", "-")
    lr: Float[Array, ""]  # learning rate of the online training
    excitation: Excitation
    inputs: str = eqx.field(static=True, default="increment")
    optimizer: str = eqx.field(static=True, default="adam")  # or "sgd"
    hidden: int = eqx.field(static=True, default=16)
    output: str = eqx.field(static=True, default="linear")  # or "tanh" (Eq. 53)
    warmup: int = eqx.field(static=True, default=0)  # excitation periods before tracking
    hold: int = eqx.field(static=True, default=1)  # periods each excitation command is held

    @classmethod
    def describe(cls, reading: str | None = None) -> str:
        return cls.label + (f", {READINGS[reading]}" if reading else "")

    def opt(self) -> optax.GradientTransformation:
        return adam(self.lr) if self.optimizer == "adam" else optax.sgd(self.lr)

    def static(self, dtype):
        """The network's non-array part (activation, sizes), built without computing."""
        shape = eqx.filter_eval_shape(
            init, jax.random.key(0), self.inputs, self.hidden, dtype, self.output
        )
        return eqx.partition(shape, lambda x: isinstance(x, jax.ShapeDtypeStruct))[1]

    def init(self, pb, key):
        params = init_params(key, self.inputs, self.hidden, pb.s0.dtype, self.output)
        # drawn once where the members share the seed (a member axis of 1), but each member
        # trains its own copy: a gradient of a shared leaf would sum over the members
        params = jax.tree.map(lambda x: members.spread(x, pb.members), params)
        state = NetState(params, self.opt().init(params))
        if self.warmup > 0:
            data = excitation_samples(pb, self, members.fold_in(key, 1), self.warmup)

            def body(st, d):
                return self.learn(st, d["v_c"], d["s"], d["s_next"], pb.Ts, pb.tracked)[0], None

            state, _ = lax.scan(body, state, data)
        return state

    def learn(self, state: NetState, v_c, s, s1, Ts, pose=None):
        """(next state, trained model): one online step on the observed period (s, v_c) → s1,
        of the tracked pose `pose` gives (the axle's without it)."""
        model = eqx.combine(state.params, self.static(s.dtype))
        x = features(self.inputs, v_c, s)
        y = target(self.inputs, s, s1, Ts, pose)
        model, opt_state = train_step(model, state.opt_state, x, y, self.opt())
        return NetState(eqx.filter(model, eqx.is_array), opt_state), model

    def observe(self, pb, state, obs, J_forward):
        state, model = self.learn(state, obs.v_c, obs.s_meas, obs.s1, obs.Ts, pb.tracked)
        return jacobian(model, self.inputs, obs.v_c, obs.s_meas, obs.Ts), state


def excitation_samples(pb, net: Network, key: Array, periods: int) -> dict:
    """Run the platform open loop from s0 under random piecewise-constant commands; return the
    samples (s_k, v_c(k), s_{k+1}) of every period, the direct model's training data.

    The warm-up has its own clock and no disturbance: it runs before tracking starts (t from
    −periods T_s up to 0), so nothing timed for the tracking run (a disturbance window, a
    reference) reaches it."""
    dtype = pb.s0.dtype
    dist = pb.platform.disturbance
    platform = eqx.tree_at(lambda p: p.disturbance.d, pb.platform, jnp.zeros_like(dist.d))
    u = per_member(lambda k: jax.random.uniform(k, (periods // net.hold + 1, 2), dtype), key)
    lo, hi = net.excitation.u_range[0], net.excitation.u_range[1]
    cmds = stack([lo + (hi - lo) * u[:, 0], net.excitation.w_max * (2 * u[:, 1] - 1)], 1)
    s0 = members.spread(pb.s0, pb.members)  # each member's, as the scan carries it
    state0 = platform.init(members.key(pb.seed), s0, s0[3:])  # at rest: e_c(−1) = 0
    state0 = jax.tree.map(lambda x: members.spread(x, pb.members), state0)

    def body(c, k):
        s, st = c
        v_c = cmds[k // net.hold]
        t0 = (k - periods) * pb.Ts  # the warm-up's clock: it ends where tracking starts
        s1, st1, _ = platform.period(st, s, v_c, t0, pb.Ts, pb.n, pb.integrator)
        return (s1, st1), dict(s=s, v_c=v_c, s_next=s1)

    _, data = lax.scan(body, (s0, state0), jnp.arange(periods))
    return data
