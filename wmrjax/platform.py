"""One control period of the platform: the PD velocity loop and the plant over `n` substeps.

MODEL.md, "Time" and "Velocity loop": the command v_c is held over the period (zero-order hold);
the digital velocity loop computes τ once per substep (Eq. 28–29) and holds it over that
substep's integration step of length dt = T_s / n; the plant (Eq. 25) is integrated by RK4
(default) or Euler.  A bounded generalised disturbance d(t) enters Eq. 25 over a time window.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jax import Array, lax

from .controllers import VelocityLoop, pd_torque
from .integrators import INTEGRATORS
from .robot import Robot, dynamics_cs


class Disturbance(eqx.Module):
    """d = (d_u, d_ω) [N, N m] on the generalised axes of Eq. 25 while start ≤ t < end."""

    start: Array
    end: Array
    d: Array  # (2,)


def disturbance_at(t: Array, dist: Disturbance) -> Array:
    on = (t >= dist.start) & (t < dist.end)
    return jnp.where(on, dist.d, jnp.zeros_like(dist.d))


class Platform(eqx.Module):
    """The true robot with its built-in velocity loop, as the controller sees it: a black box."""

    robot: Robot
    loop: VelocityLoop
    disturbance: Disturbance


def period(
    platform: Platform,
    s: Array,
    e_c_prev: Array,
    v_c: Array,
    t0: Array,
    Ts: Array,
    n: int,
    integrator: str = "rk4",
    noise: Array | None = None,
) -> tuple[Array, Array, Array]:
    """Advance one control period under the held command v_c; `noise` (n, 2), if given, is added
    to the velocity the loop measures at each substep.

    Returns (s_next, e_c_prev_next, τ of every substep (n, 2)).  The plant is integrated as
    `robot.dynamics_cs`, with cos θ and sin θ as states started from θ: the same ODE as
    `robot.dynamics`, with two transcendental calls per period instead of 8 n.
    """
    dt = Ts / n
    rob = platform.robot

    def substep(carry, j):
        z, e_prev = carry
        t = t0 + j * dt
        e_c = v_c - (z[3:5] if noise is None else z[3:5] + noise[j.astype(jnp.int32)])
        tau = pd_torque(e_c, e_prev, dt, platform.loop, rob)
        d = disturbance_at(t, platform.disturbance)
        step = INTEGRATORS[integrator](lambda zz, tt: dynamics_cs(zz, tau, d, rob))
        return (step(z, t, dt), e_c), tau

    z = jnp.concatenate([s, jnp.stack([jnp.cos(s[2]), jnp.sin(s[2])])])
    (z_next, e_last), taus = lax.scan(substep, (z, e_c_prev), jnp.arange(n, dtype=s.dtype))
    return z_next[:5], e_last, taus


def period_dynamic(
    platform: Platform,
    ctrl,
    s: Array,
    weights: tuple[Array, Array],
    v_c: Array,
    vc_dot: Array,
    t0: Array,
    Ts: Array,
    n: int,
    integrator: str = "rk4",
    noise: Array | None = None,
):
    """One control period under the dynamic-level NN controller (`dynamic_nn`) in place of the
    platform's PD loop.  Returns (s_next, weights_next, τ of every substep (n, 2))."""
    from . import dynamic_nn

    dt = Ts / n
    rob = platform.robot

    def substep(carry, j):
        z, (W, V) = carry
        t = t0 + j * dt
        v = z[3:5] if noise is None else z[3:5] + noise[j.astype(jnp.int32)]
        tau, x, sig, e_c = dynamic_nn.torque(ctrl, W, V, v, v_c, vc_dot, rob)
        d = disturbance_at(t, platform.disturbance)
        step = INTEGRATORS[integrator](lambda zz, tt: dynamics_cs(zz, tau, d, rob))
        return (step(z, t, dt), dynamic_nn.tune(ctrl, W, V, x, sig, e_c, dt)), tau

    z = jnp.concatenate([s, jnp.stack([jnp.cos(s[2]), jnp.sin(s[2])])])
    (z_next, weights), taus = lax.scan(substep, (z, weights), jnp.arange(n, dtype=s.dtype))
    return z_next[:5], weights, taus
