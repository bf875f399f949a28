"""The dynamic-level neural controller the paper compares against (Fig. 5; Fierro & Lewis 1998,
its refs. [10, 57, 58]).

The kinematic law (Eq. 27, gains held fixed) gives v_c; instead of the platform's PD loop a
torque controller makes v follow it.  With e_c = v_c − v the reduced dynamics (Eq. 20, 25) read
    M̄ ė_c = −V̄_m(v) e_c − B̄ τ + f(x) + d,   f(x) = M̄ v̇_c + V̄_m(v) v_c,
and the control law is computed torque from a nominal model plus a one-hidden-layer network that
learns what the model misses (parameter error, disturbance):
    B̄ τ = K_4 e_c + f_0(x) + Ŵᵀ σ(V̂ᵀ x̄),     x̄ = (1, v_c, v̇_c, v)
    Ŵ̇ = F σ̂ e_cᵀ − F σ̂' V̂ᵀ x̄ e_cᵀ − κ F ‖e_c‖ Ŵ                 (gradient + e-modification)
    V̂̇ = G x̄ (σ̂'ᵀ Ŵ e_c)ᵀ − κ G ‖e_c‖ V̂
with σ̂' = diag(1 − σ̂²).  The law runs, and the weights are tuned (explicit Euler), at every
substep; v̇_c is the backward difference of the held command over one period.  With the
network off (`network = false`) it is the computed-torque backstepping controller.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from .robot import B_bar_inv, Robot

N_INPUTS = 7  # 1, v_c (2), v̇_c (2), v (2)


class DynamicNN(eqx.Module):
    K4: Array  # (2,) gains on e_c [N s/m, N m s]
    F: Array  # tuning rate of Ŵ
    G: Array  # tuning rate of V̂
    kappa: Array  # e-modification gain
    m0: Array  # the controller's nominal mass, inertia and CoM offset
    I0: Array
    a0: Array
    network: bool = eqx.field(static=True, default=True)
    hidden: int = eqx.field(static=True, default=10)


def init_weights(key: Array, hidden: int, dtype) -> tuple[Array, Array]:
    """Ŵ = 0 (the controller starts as computed torque), V̂ small and random."""
    V = 0.3 * jax.random.normal(key, (N_INPUTS, hidden), dtype)
    return jnp.zeros((hidden, 2), dtype), V


def nominal(c: DynamicNN, v: Array, v_c: Array, vc_dot: Array) -> Array:
    """f_0(x) = M̄_0 v̇_c + V̄_m,0(v) v_c from the nominal parameters (Eq. 25)."""
    I0 = c.I0 + c.m0 * c.a0**2
    w = v[1]
    return jnp.stack(
        [c.m0 * vc_dot[0] - c.m0 * c.a0 * w * v_c[1], I0 * vc_dot[1] + c.m0 * c.a0 * w * v_c[0]]
    )


def torque(c: DynamicNN, W: Array, V: Array, v: Array, v_c: Array, vc_dot: Array, robot: Robot):
    """(τ wheel torques, x̄, σ̂, e_c) for one substep."""
    e_c = v_c - v
    x = jnp.concatenate([jnp.ones(1, v.dtype), v_c, vc_dot, v])
    sig = jnp.tanh(x @ V)
    tau_bar = c.K4 * e_c + nominal(c, v, v_c, vc_dot)
    if c.network:
        tau_bar = tau_bar + W.T @ sig
    tau = jnp.clip(B_bar_inv(robot) @ tau_bar, -robot.tau_max, robot.tau_max)
    return tau, x, sig, e_c


def tune(c: DynamicNN, W: Array, V: Array, x: Array, sig: Array, e_c: Array, dt: Array):
    """One Euler step of the weight tuning law (a no-op with the network off)."""
    if not c.network:
        return W, V
    dsig = 1.0 - sig**2
    norm = jnp.sqrt(jnp.sum(e_c**2))
    W_dot = c.F * (jnp.outer(sig, e_c) - jnp.outer(dsig * (x @ V), e_c)) - c.kappa * c.F * norm * W
    V_dot = c.G * jnp.outer(x, dsig * (W @ e_c)) - c.kappa * c.G * norm * V
    return W + dt * W_dot, V + dt * V_dot
