"""The tracking error (Eq. 26) and the platform's PD velocity loop (Eq. 28–29); the control
laws that turn the error into a command are in `laws`.

    e_p = T_e (q_r − q),  T_e = [[cos θ, sin θ, 0], [−sin θ, cos θ, 0], [0, 0, 1]]     (Eq. 26)

q is the tracked pose (`tracked_pose`): the axle midpoint A, or the centre of mass C (Eq. 13).

The velocity loop works in (u, ω) coordinates (docs/MODEL.md §Velocity loop): e_c = v_c − v,
the generalised input τ̄ = K_P e_c + K_D ė_c with ė_c a backward difference over one substep,
mapped to wheel torques by τ = B̄⁻¹ τ̄ and clipped to the per-wheel limit; or, as Eq. 29 writes
it, per wheel (`coordinates = "wheel"`): K_P = diag(K_Pr, K_Pl) on the wheel-speed errors,
which is the (u, ω) loop with K_P = (2k/R², 2kL²/R²) where K_Pr = K_Pl = k.  Every function
takes one member's arrays or members-last batches of them (`members`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jax import Array
from jaxtyping import Float

from .members import matvec, stack
from .robot import B_bar_inv, Robot, com_position, wheel_rates
from .trig import cos_sin


class VelocityLoop(eqx.Module):
    """The platform's built-in PD gains, K_P = diag(k_pu, k_pω), K_D = diag(k_du, k_dω) in
    (u, ω) coordinates, or diag(K_Pr, K_Pl), diag(K_Dr, K_Dl) per wheel (Eq. 29)."""

    kp: Float[Array, "2"]  # (2,)
    kd: Float[Array, "2"]  # (2,)
    coordinates: str = eqx.field(static=True, default="body")  # or "wheel"


def wheel_gain(loop: VelocityLoop, robot: Robot) -> Array:
    """A per-wheel loop's K_P in (u, ω) coordinates, τ̄ = K_P e_c: B̄ diag(K_Pr, K_Pl) W =
    (1/R²) [[Σk, L Δk], [L Δk, L² Σk]] (Σk = K_Pr + K_Pl, Δk = K_Pr − K_Pl); a body loop's is
    diag(kp) itself."""
    k = loop.kp
    S, D, L, R2 = k[0] + k[1], k[0] - k[1], robot.L, robot.R**2
    return stack([stack([S, L * D]), stack([L * D, L**2 * S])]) / R2


def wrap(angle: Array) -> Array:
    """Wrap to (−π, π]."""
    return jnp.pi - jnp.mod(jnp.pi - angle, 2 * jnp.pi)


def T_e(theta: Array) -> Array:
    """Rotation of Eq. 26 from the world frame into the robot frame."""
    c, s = cos_sin(theta)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return stack([stack([c, s, z]), stack([-s, c, z]), stack([z, z, o])])


def tracked_pose(q: Array, robot: Robot, point: str = "axle") -> Array:
    """The pose (x, y, θ) the law tracks, from the axle pose q: the axle midpoint A (q itself,
    the project's reading) or the centre of mass C, `a` ahead of A (Eq. 1, 13)."""
    if point == "axle":
        return q
    c = com_position(q, robot)
    return stack([c[0], c[1], q[2]])


def tracking_error(q: Array, q_r: Array) -> Array:
    """e_p = T_e (q_r − q) with e_θ wrapped to (−π, π] (Eq. 26)."""
    e = matvec(T_e(q[2]), q_r - q)
    return e.at[2].set(wrap(q_r[2] - q[2]))


def pd_torque(e_c: Array, e_c_prev: Array, dt: Array, loop: VelocityLoop, robot: Robot) -> Array:
    """Wheel torques τ = clip(B̄⁻¹ (K_P e_c + K_D (e_c − e_c_prev)/dt)) (Eq. 28–29), or per
    wheel τ = clip(K_P e_φ + K_D (e_φ − e_φ,prev)/dt) on the wheel-rate errors e_φ."""
    if loop.coordinates == "wheel":
        e, e_prev = wheel_rates(e_c, robot), wheel_rates(e_c_prev, robot)
        tau = loop.kp * e + loop.kd * (e - e_prev) / dt
    else:
        tau_bar = loop.kp * e_c + loop.kd * (e_c - e_c_prev) / dt
        tau = matvec(B_bar_inv(robot), tau_bar)
    return jnp.clip(tau, -robot.tau_max, robot.tau_max)
