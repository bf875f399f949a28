"""The differential-drive robot of the paper's Sec. 2: parameters, kinematics, dynamics.

Notation (paper's symbols):
    s = (x, y, θ, u, ω)   plant state; (x, y) is the axle midpoint A (the tracked point)
    q = (x_c, y_c, θ, φ_r, φ_l)   generalised coordinates of Eq. 1 (centre of mass C, wheel angles)
    τ = (τ_r, τ_l)        wheel torques;  d = (d_u, d_ω)  generalised disturbance
    m, I_c, a, R, L       mass, inertia about C, offset of C ahead of A, wheel radius, half axle

Point A moves as a unicycle (ẋ = u cos θ, ẏ = u sin θ, θ̇ = ω); C sits `a` ahead of A and moves as
Eq. 13.  The reduced dynamics are Eq. 25 with the disturbance added on the right:
    m (u̇ − a ω²) = (τ_r + τ_l)/R + d_u
    (I_c + m a²) ω̇ + m a ω u = L (τ_r − τ_l)/R + d_ω
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array
from jaxtyping import Float

from .members import concatenate, matvec, stack
from .trig import cos_sin


class Robot(eqx.Module):
    """Physical parameters as array leaves, so they can be traced, vmapped and differentiated."""

    m: Float[Array, ""]  # mass [kg]
    I_c: Float[Array, ""]  # inertia about the centre of mass [kg m^2]
    a: Float[Array, ""]  # centre-of-mass offset ahead of the axle midpoint A [m]
    R: Float[Array, ""]  # wheel radius [m]
    L: Float[Array, ""]  # half the distance between the wheels [m]
    tau_max: Float[Array, ""]  # per-wheel torque limit [N m]; inf = none
    u_max: Float[Array, ""] = math.inf  # command limits of its velocity controller [m/s]
    w_max: Float[Array, ""] = math.inf  # [rad/s]; inf = none (`platform.AbstractPlatform.limit`)
    du_max: Float[Array, ""] = math.inf  # rate limits of its setpoint [m/s², rad/s²]; inf =
    dw_max: Float[Array, ""] = math.inf  # none (`platform.AbstractPlatform.ramp`)


def S_A(theta: Array) -> Array:
    """Kinematic matrix of the tracked point A (Eq. 42 with a = 0): (ẋ, ẏ, θ̇) = S_A(θ) (u, ω)."""
    c, s = cos_sin(theta)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return stack([stack([c, z]), stack([s, z]), stack([z, o])])


def S_C(theta: Array, p: Robot) -> Array:
    """Kinematic matrix of the centre of mass C (Eq. 13's first three rows): (ẋ_c, ẏ_c, θ̇) =
    S_C(θ) (u, ω)."""
    c, s = cos_sin(theta)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return stack([stack([c, -p.a * s]), stack([s, p.a * c]), stack([z, o])])


def S(q: Array, p: Robot) -> Array:
    """Forward kinematic matrix of Eq. 13 (5×2): q̇ = S(q) (u, ω) for q of Eq. 1."""
    o = jnp.ones_like(q[2])
    wheels = stack([stack([o / p.R, p.L / p.R]), stack([o / p.R, -p.L / p.R])])
    return concatenate([S_C(q[2], p), wheels])


def A(q: Array, p: Robot) -> Array:
    """Constraint matrix of Eq. 8 (3×5): A(q) q̇ = 0 (Eq. 7) for no lateral slip and pure rolling."""
    c, s = cos_sin(q[2])
    z = jnp.zeros_like(c)
    return stack(
        [
            stack([-s, c, -p.a + z, z, z]),
            stack([c, s, p.L + z, -p.R + z, z]),
            stack([c, s, -p.L + z, z, -p.R + z]),
        ]
    )


def com_position(pose: Array, p: Robot) -> Array:
    """Centre of mass C, `a` ahead of A along the heading (its velocity is Eq. 13's first rows)."""
    x, y, theta = pose[0], pose[1], pose[2]
    c, s = cos_sin(theta)
    return stack([x + p.a * c, y + p.a * s])


def wheel_rates(v: Array, p: Robot) -> Array:
    """(φ̇_r, φ̇_l) from (u, ω), the inverse of Eq. 2–3."""
    u, w = v[0], v[1]
    return stack([(u + p.L * w) / p.R, (u - p.L * w) / p.R])


def B_bar(p: Robot) -> Array:
    """Input matrix of Eq. 24–25: generalised input τ̄ = B̄ τ, B̄ = (1/R) [[1, 1], [L, −L]]."""
    o = jnp.ones_like(p.L)
    return stack([stack([o, o]), stack([p.L, -p.L])]) / p.R


def B_bar_inv(p: Robot) -> Array:
    """B̄⁻¹ = (R/2) [[1, 1/L], [1, −1/L]], maps a generalised input τ̄ to wheel torques τ."""
    o = jnp.ones_like(p.L)
    return 0.5 * p.R * stack([stack([o, o / p.L]), stack([o, -o / p.L])])


def M_bar_diag(p: Robot) -> Array:
    """Diagonal of the reduced inertia matrix of Eq. 25: (m, I_c + m a²)."""
    return stack([p.m, p.I_c + p.m * p.a**2])


def v_dot(v: Array, tau: Array, d: Array, p: Robot) -> Array:
    """(u̇, ω̇) of Eq. 25; it does not depend on the pose."""
    u, w = v[0], v[1]
    tau_bar = matvec(B_bar(p), tau) + d
    u_dot = p.a * w**2 + tau_bar[0] / p.m
    w_dot = (tau_bar[1] - p.m * p.a * w * u) / (p.I_c + p.m * p.a**2)
    return stack([u_dot, w_dot])


def dynamics(s: Array, tau: Array, d: Array, p: Robot) -> Array:
    """ṡ for s = (x, y, θ, u, ω): unicycle kinematics of A and the dynamics of Eq. 25."""
    (c, sn), u, w = cos_sin(s[2]), s[3], s[4]
    return jnp.concatenate([stack([u * c, u * sn, w]), v_dot(s[3:], tau, d, p)])


def dynamics_cs(z, tau: Array, d: Array, p: Robot) -> tuple:
    """The same motion on z = (x, y, θ, u, ω, c, s) with c = cos θ and s = sin θ carried as
    states (ċ = −s ω, ṡ = c ω): a vector field with no transcendental function, so that the
    4 n RK4 stages of a control period need none (`platform.period` resets c, s from θ once per
    period).  z is any sequence of the 7 components (`platform` carries a tuple); ż a tuple."""
    u, w, c, s = z[3], z[4], z[5], z[6]
    v_d = v_dot(stack([u, w]), tau, d, p)
    return (u * c, u * s, w, v_d[0], v_d[1], -s * w, c * w)


def q_dot(s: Array, p: Robot) -> tuple[Array, Array]:
    """Generalised coordinates q (Eq. 1) and their rates q̇ (Eq. 9) at state s.

    The centre-of-mass rates come from differentiating `com_position` along the motion of A, the
    wheel rates from Eq. 2–3, so that `A(q) @ q̇` (Eq. 7) checks the simulated motion independently
    of Eq. 13.
    """
    pose, v = s[:3], s[3:]
    pose_dot = S_A(pose[2]) @ v
    c, c_dot = jax.jvp(lambda z: com_position(z, p), (pose,), (pose_dot,))
    q = jnp.concatenate([c, pose[2:3], jnp.zeros(2, s.dtype)])
    qd = jnp.concatenate([c_dot, pose_dot[2:3], wheel_rates(v, p)])
    return q, qd
