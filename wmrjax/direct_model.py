"""The direct-model network of Sec. 3.2 (Fig. 4, Eq. 53–62), learnt online.

One hidden layer of N tanh units (Eq. 53–55) and a linear output layer (the paper's output σ
would bound the prediction; the targets here are scaled instead).  Two input/output readings
(MODEL.md, "Direct-model network"):

- ``increment`` (default): inputs (u_c, ω_c, u, ω); output the pose change over one period in the
  robot frame divided by T_s, (Δx_b, Δy_b, Δθ)/T_s, which is O(1) in velocity units.  Its input
  Jacobian is scaled by T_s and rotated into the world frame by the measured heading θ_k.
- ``command`` (the paper's): inputs (u_c, ω_c); output the absolute pose (x̂, ŷ, θ̂) at k+1; the
  input Jacobian is used as J directly (Eq. 56).

The Jacobian is by autodiff (`jax.jacfwd`), which is Eq. 59–62 for this network.  Training is one
optax step per control period (Adam, or SGD as an option) on the squared error of the
latest sample.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import optax
from jax import Array

from .controllers import T_e

INPUTS = {"increment": 4, "command": 2}


def init(key: Array, inputs: str, hidden: int, dtype) -> eqx.nn.MLP:
    return eqx.nn.MLP(INPUTS[inputs], 3, hidden, depth=1, activation=jnp.tanh, key=key, dtype=dtype)


def features(inputs: str, v_c: Array, s: Array) -> Array:
    return jnp.concatenate([v_c, s[3:]]) if inputs == "increment" else v_c


def target(inputs: str, s: Array, s_next: Array, Ts: Array) -> Array:
    if inputs == "increment":
        return T_e(s[2]) @ (s_next[:3] - s[:3]) / Ts
    return s_next[:3]


def jacobian(model: eqx.nn.MLP, inputs: str, v_c: Array, s: Array, Ts: Array) -> Array:
    """Ĵ = ∂q̂(k+1)/∂v_c (3×2) in the world frame."""
    J = jax.jacfwd(lambda vc: model(features(inputs, vc, s)))(v_c)
    if inputs == "increment":
        return T_e(s[2]).T @ (Ts * J)
    return J


def loss(model: eqx.nn.MLP, x: Array, y: Array) -> Array:
    return 0.5 * jnp.sum((model(x) - y) ** 2)


def train_step(model, opt_state, x: Array, y: Array, opt: optax.GradientTransformation):
    """One online gradient step on the latest sample (params, static) split by equinox."""
    grads = eqx.filter_grad(loss)(model, x, y)
    updates, opt_state = opt.update(grads, opt_state, eqx.filter(model, eqx.is_array))
    return eqx.apply_updates(model, updates), opt_state
