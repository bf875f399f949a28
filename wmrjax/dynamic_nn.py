"""The dynamic-level neural controller the paper compares with (Fig. 5; Fierro & Lewis, IEEE
TNN 9(4), 1998), as a platform (docs/MODEL.md §Platforms).

The kinematic law (Eq. 27, gains fixed) gives v_c; a torque controller makes v follow it.  With
e_c = v_c − v and f(x) = M̄ v̇_c + V̄_m(v) v_c (Eq. 20, 25):
    B̄ τ = K_4 e_c + f_0(x) + Ŵᵀ σ̄(V̂ᵀ x̄) + K_Z (‖Ẑ‖_F + Z_M) e_c,   x̄ = (1, v_c, v̇_c, v)
    Ŵ̇ = F σ̄ e_cᵀ − F σ̄' V̂ᵀ x̄ e_cᵀ − κ F ‖e_c‖ Ŵ,   V̂̇ = G x̄ (σ̂'ᵀ Ŵ e_c)ᵀ − κ G ‖e_c‖ V̂
the multilayer NN controller of Lewis, Yesildirek & Liu (IEEE TNN 7(2), 1996) on a nominal
model f_0 with a stated error (`[dynamic_nn] model_error`), the robustifying term with the sign
that adds damping.  The form follows that standard controller; the 1998 paper's gains are not
used.  The law and the tuning (explicit Euler) run every substep; v̇_c is the backward
difference of the held command.  `network = false` leaves computed-torque backstepping on the
nominal model.  Arrays may carry a trailing member axis (`members`).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array, lax
from jaxtyping import Float

from .integrators import INTEGRATORS
from .members import concatenate, matvec, norm2, outer, per_member, stack, vecmat
from .platform import AbstractPlatform, Disturbance, disturbance_at, drop, lift, measured
from .robot import B_bar_inv, Robot, dynamics_cs

N_INPUTS = 7  # 1, v_c (2), v̇_c (2), v (2)


class DynState(eqx.Module):
    W: Array  # Ŵ (hidden, 2)
    V: Array  # V̂ (N_INPUTS, hidden)
    v_c_prev: Array  # the command of the last period, for v̇_c


class DynamicNN(AbstractPlatform):
    robot: Robot
    disturbance: Disturbance
    K4: Float[Array, "2"]  # (2,) gains on e_c [N s/m, N m s]
    F: Float[Array, ""]  # tuning rate of Ŵ
    G: Float[Array, ""]  # tuning rate of V̂
    kappa: Float[Array, ""]  # e-modification gain
    K_Z: Float[Array, ""]  # gain of the robustifying term
    Z_M: Float[Array, ""]  # bound on the ideal weights' norm in the robustifying term
    m0: Float[Array, ""]  # the controller's nominal mass, inertia and CoM offset
    I0: Float[Array, ""]
    a0: Float[Array, ""]
    network: bool = eqx.field(static=True, default=True)
    hidden: int = eqx.field(static=True, default=10)

    def start(self, key, s, v_c_prev):
        W, V = per_member(
            lambda k: init_weights(jax.random.fold_in(k, 2), self.hidden, s.dtype), key
        )
        return DynState(W, V, v_c_prev)  # v̇_c(0) = 0 when v_c_prev is the first command

    def respond(self, state, s, v_c, t0, Ts, n, integrator="rk4", noise=None):
        dt = Ts / n
        vc_dot = (v_c - state.v_c_prev) / Ts
        rob = self.robot

        def substep(carry, j):
            z, (W, V) = carry
            t = t0 + j * dt
            tau, x, sig, e_c = torque(self, W, V, measured(z, noise, j), v_c, vc_dot, rob)
            d = disturbance_at(t, self.disturbance)
            step = INTEGRATORS[integrator](lambda zz, tt: dynamics_cs(zz, tau, d, rob))
            return (step(z, t, dt), tune(self, W, V, x, sig, e_c, dt)), tau

        carry = (lift(s), (state.W, state.V))
        (z_next, (W, V)), taus = lax.scan(substep, carry, jnp.arange(n, dtype=s.dtype))
        return drop(z_next), DynState(W, V, v_c), taus

    def log_memory(self, state):
        return dict(W_norm=jnp.sqrt(norm2(state.W, 2) + norm2(state.V, 2)))


def init_weights(key: Array, hidden: int, dtype) -> tuple[Array, Array]:
    """Ŵ = 0 ((hidden + 1) × 2 with the bias row: the controller starts as computed torque plus
    the robustifying term), V̂ small and random."""
    V = 0.3 * jax.random.normal(key, (N_INPUTS, hidden), dtype)
    return jnp.zeros((hidden + 1, 2), dtype), V


def nominal(c: DynamicNN, v: Array, v_c: Array, vc_dot: Array) -> Array:
    """f_0(x) = M̄_0 v̇_c + V̄_m,0(v) v_c from the nominal parameters (Eq. 25)."""
    I0 = c.I0 + c.m0 * c.a0**2
    w = v[1]
    return stack(
        [c.m0 * vc_dot[0] - c.m0 * c.a0 * w * v_c[1], I0 * vc_dot[1] + c.m0 * c.a0 * w * v_c[0]]
    )


def torque(c: DynamicNN, W: Array, V: Array, v: Array, v_c: Array, vc_dot: Array, robot: Robot):
    """(τ wheel torques, x̄, σ̂, e_c) for one substep."""
    e_c = v_c - v
    x = concatenate([jnp.ones_like(v[:1]), v_c, vc_dot, v])
    sig = jnp.tanh(vecmat(x, V))
    tau_bar = c.K4 * e_c + nominal(c, v, v_c, vc_dot)
    if c.network:
        Z = jnp.sqrt(norm2(W, 2) + norm2(V, 2))  # ‖Ẑ‖_F
        tau_bar = tau_bar + vecmat(_biased(sig), W) + c.K_Z * (Z + c.Z_M) * e_c
    tau = jnp.clip(matvec(B_bar_inv(robot), tau_bar), -robot.tau_max, robot.tau_max)
    return tau, x, sig, e_c


def tune(c: DynamicNN, W: Array, V: Array, x: Array, sig: Array, e_c: Array, dt: Array):
    """One Euler step of the weight tuning law (a no-op with the network off)."""
    if not c.network:
        return W, V
    dsig = 1.0 - sig**2
    norm = jnp.sqrt(norm2(e_c))
    lin = _biased(dsig * vecmat(x, V), bias=0.0)  # σ̄' V̂ᵀ x̄: the bias row does not depend on V̂
    W_dot = c.F * (outer(_biased(sig), e_c) - outer(lin, e_c)) - c.kappa * c.F * norm * W
    V_dot = c.G * outer(x, dsig * matvec(W[1:], e_c)) - c.kappa * c.G * norm * V
    return W + dt * W_dot, V + dt * V_dot


def _biased(h: Array, bias: float = 1.0) -> Array:
    """σ̄ = (1, σ): the hidden layer's outputs with the bias unit first."""
    return jnp.concatenate([jnp.full_like(h[:1], bias), h])
