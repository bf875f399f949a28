"""Platforms: what turns the held command v_c into motion over one period (docs/MODEL.md
§Platforms, §Time).

An `AbstractPlatform` (equinox's abstract/final pattern) has array leaves; its state is the
setpoint it acted on last and its controller's memory (`start`).  `period` clips the command
(`limit`), ramps the setpoint toward it (`ramp`), and advances s = (x, y, θ, u, ω) and the
state by `n` substeps of the subclass's `respond`.  A new platform: a final class and keys.

- `PDLoop` (`pd`): Eq. 25 under the built-in digital PD velocity loop (Eq. 28–29).
- `PILoop` (`pi`): the same with a PI loop and the ground's resistance to turning.
- `VelocityInput` (`velocity_input`): the identified model of a robot with its own velocity
  controller (De La Cruz & Carelli 2006; Martins et al. 2008); no torques.
- `dynamic_nn.DynamicNN`: the dynamic-level NN torque controller of Fig. 5 on Eq. 25.
A disturbance d(t) enters Eq. 25 over a window, a `Change` alters the robot from a time on,
`VelocityNoise` adds noise to the measured velocity.  Arrays may carry a member axis last.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array, lax
from jaxtyping import Float

from .controllers import VelocityLoop, pd_torque, wheel_gain
from .integrators import INTEGRATORS
from .members import matmul, per_member, stack
from .robot import M_bar_diag, Robot, dynamics_cs, wheel_rates
from .trig import cos_sin


class Disturbance(eqx.Module):
    """d = (d_u, d_ω) [N, N m] on the generalised axes of Eq. 25 while start ≤ t < end."""

    start: Float[Array, ""]
    end: Float[Array, ""]
    d: Float[Array, "2"]  # (2,)


def disturbance_at(t: Array, dist: Disturbance) -> Array:
    on = (t >= dist.start) & (t < dist.end)
    return jnp.where(on, dist.d, jnp.zeros_like(dist.d))


class Change(eqx.Module):
    """The robot from t ≥ at on: m and I_c (θ1, θ2 of `VelocityInput`) × mass_scale, a viscous
    drag d = −b ⊙ (u, ω) added to Eq. 25's right side, each wheel's torque limit × its
    wheel_torque_scale (right, left), and the loop's K_P and K_D × loop_scale.  `model_knows`:
    the nominal model (`AbstractPlatform.nominal`) changes with it; by default it does not."""

    at: Float[Array, ""]  # [s]
    mass_scale: Float[Array, ""]
    drag: Float[Array, "2"]  # (b_u [N s/m], b_ω [N m s/rad])
    wheel_torque_scale: Float[Array, "2"]
    loop_scale: Float[Array, ""]
    model_knows: bool = eqx.field(static=True, default=False)


def on(change: Change, t: Array) -> Array:
    """Whether the change is in effect at t."""
    return t >= change.at


def changed_robot(change: Change | None, robot: Robot, t: Array) -> Robot:
    """The robot in effect at t: its mass, inertia and per-wheel torque limits (2,) changed
    from `change.at` on (the robot itself without a change)."""
    if change is None:
        return robot
    now, s = on(change, t), change.mass_scale
    limit = robot.tau_max * change.wheel_torque_scale
    return eqx.tree_at(
        lambda r: (r.m, r.I_c, r.tau_max),
        robot,
        (jnp.where(now, robot.m * s, robot.m), jnp.where(now, robot.I_c * s, robot.I_c),
         jnp.where(now[None], limit, robot.tau_max)),
    )  # fmt: skip


def drag_at(change: Change | None, t: Array, v: Array) -> Array:
    """The change's drag force −b ⊙ v on the generalised axes from `change.at` on (zero
    before, and without a change)."""
    if change is None:
        return jnp.zeros_like(v)
    return jnp.where(on(change, t)[None], -change.drag * v, jnp.zeros_like(v))


class AbstractPlatform(eqx.Module):
    """The true robot with whatever makes it follow v_c, as the controller sees it: a black box."""

    robot: eqx.AbstractVar[Robot]
    disturbance: eqx.AbstractVar[Disturbance]
    kind: ClassVar[str | None] = None  # its `[platform] kind` (None: chosen otherwise)

    def init(self, key: Array, s: Array, v_c_prev: Array, acted: Array | None = None):
        """The platform's state at s: its setpoint at `acted` (default: the velocity it has,
        where a ramp starts), and its controller's memory as if it had been holding the command
        v_c_prev (`start`)."""
        return (s[3:] if acted is None else acted, self.start(key, s, v_c_prev))

    @abc.abstractmethod
    def start(self, key: Array, s: Array, v_c_prev: Array):
        """Its controller's memory at s, as if it had been holding the command v_c_prev."""

    def limit(self, v_c: Array) -> Array:
        """The command the platform acts on: each component of v_c clipped to the robot's
        command limits, |u_ref| ≤ u_max and |ω_ref| ≤ ω_max (inf: none)."""
        r = self.robot
        return stack([jnp.clip(v_c[0], -r.u_max, r.u_max), jnp.clip(v_c[1], -r.w_max, r.w_max)])

    def ramp(self, acted: Array, v_c: Array, Ts: Array) -> Array:
        """The setpoint of this period: `limit(v_c)`, moved from the last one (`acted`) by at
        most (du_max, dω_max) T_s, a firmware's acceleration limits (inf: none, exactly v_c)."""
        r, v = self.robot, self.limit(v_c)
        step = stack([r.du_max, r.dw_max]) * Ts
        return jnp.clip(v, acted - step, acted + step)

    def period(self, state, s, v_c, t0, Ts, n: int, integrator: str = "rk4", noise=None):
        """(s_next, state_next, τ of every substep (n, 2)) under the command v_c held from t0,
        limited and ramped (`ramp`) before the platform acts on it; `noise` (n, 2) or None is
        added to the velocity measured at each substep.  The Jacobians differentiate through
        both clips."""
        acted, memory = state
        v = self.ramp(acted, v_c, Ts)
        s1, memory1, tau = self.respond(memory, s, v, t0, Ts, n, integrator, noise)
        return s1, (v, memory1), tau

    @abc.abstractmethod
    def respond(self, state, s, v_c, t0, Ts, n: int, integrator: str, noise):
        """`period` of the controller's memory `state` under a command already within the
        limits: (s_next, memory_next, τ)."""

    def log(self, state) -> dict:
        """Extra per-sample log entries of this platform's state (its memory's: `log_memory`)."""
        return self.log_memory(state[1])

    def log_memory(self, memory) -> dict:
        """Extra log entries of the controller's memory (none by default)."""
        return {}

    def nominal(self, error: Array) -> AbstractPlatform:
        """The platform as a model-based user would model it (`jacobians.Nominal`): its mass
        and inertia × (1 + error), no disturbance.  Not defined by default."""
        raise NotImplementedError

    def first_order(self, A: Array, Ts: Array) -> Array:
        """A diag(T_s ∂v̇/∂v_c): A (3×2) with its columns scaled by the first-order response of
        the velocity to the held command over one period (`jacobians.analytic`, Eq. 52).  Not
        defined by default."""
        raise NotImplementedError

    @classmethod
    def defines(cls, method: str) -> bool:
        """Whether this platform type defines `nominal` or `first_order`."""
        return getattr(cls, method) is not getattr(AbstractPlatform, method)


def _undisturbed(platform: AbstractPlatform) -> AbstractPlatform:
    return eqx.tree_at(lambda p: p.disturbance.d, platform, jnp.zeros_like(platform.disturbance.d))


def _unchanged(platform: AbstractPlatform) -> AbstractPlatform:
    """The platform without its change, unless the model is to know it (`Change.model_knows`)."""
    change = getattr(platform, "change", None)
    if change is None or change.model_knows:
        return platform
    return eqx.tree_at(lambda p: p.change, platform, None, is_leaf=lambda x: x is None)


def lift(s: Array) -> tuple:
    """The state integrated by `robot.dynamics_cs`: the components of s, then cos θ and sin θ,
    as a tuple of scalars (`integrators`)."""
    c, sn = cos_sin(s[2])
    return (s[0], s[1], s[2], s[3], s[4], c, sn)


def drop(z: tuple) -> Array:
    """s = (x, y, θ, u, ω) from the lifted state."""
    return stack(z[:5])


def measured(z, noise: Array | None, j: Array) -> Array:
    """The velocity (u, ω) the platform's loop sees at substep j."""
    v = stack([z[3], z[4]])
    return v if noise is None else v + noise[j.astype(jnp.int32)]


def scaled_mass(platform: AbstractPlatform, error: Array) -> AbstractPlatform:
    """The platform's nominal model on Eq. 25: m and I_c × (1 + error), no disturbance."""
    r = platform.robot
    return eqx.tree_at(
        lambda p: (p.robot.m, p.robot.I_c),
        _unchanged(_undisturbed(platform)),
        (r.m * (1.0 + error), r.I_c * (1.0 + error)),
    )


class PDLoop(AbstractPlatform):
    """Eq. 25 under the built-in PD velocity loop (Eq. 28–29); state: the loop's last e_c."""

    robot: Robot
    loop: VelocityLoop
    disturbance: Disturbance
    change: Change | None = None  # None: the robot stays as it is
    kind: ClassVar[str] = "pd"

    def start(self, key, s, v_c_prev):
        return v_c_prev - s[3:]  # e_c(−1): no derivative kick when v_c_prev is the first command

    def respond(self, state, s, v_c, t0, Ts, n, integrator="rk4", noise=None):
        return period(self, s, state, v_c, t0, Ts, n, integrator, noise)

    def nominal(self, error):
        return scaled_mass(self, error)

    def first_order(self, A, Ts):
        """A diag(T_s/m, T_s/(I_c + m a²)) K_P (Eq. 44, 48, 50 with ∫ dt = T_s), K_P in (u, ω)
        coordinates (diag(kp), or `controllers.wheel_gain`)."""
        if self.loop.coordinates == "body":
            return A * (Ts / M_bar_diag(self.robot))[None] * self.loop.kp[None]
        return matmul(A, (Ts / M_bar_diag(self.robot))[:, None] * wheel_gain(self.loop, self.robot))


def period(
    platform: PDLoop,
    s: Array,
    e_c_prev: Array,
    v_c: Array,
    t0: Array,
    Ts: Array,
    n: int,
    integrator: str = "rk4",
    noise: Array | None = None,
    resist=None,
) -> tuple[Array, Array, Array]:
    """Advance one control period of the PD platform under the held command v_c; `resist`
    (None: none) maps (u, ω) to a further force on Eq. 25's right side, evaluated per stage.

    Returns (s_next, e_c_prev_next, τ of every substep (n, 2)).  The plant is integrated as
    `robot.dynamics_cs`, with cos θ and sin θ as states started from θ: the same ODE as
    `robot.dynamics`, with two transcendental calls per period instead of 8 n.
    """
    dt = Ts / n
    rob = platform.robot

    change = platform.change

    def substep(carry, j):
        z, e_prev = carry
        t = t0 + j * dt
        e_c = v_c - measured(z, noise, j)
        rob_t, loop = changed_robot(change, rob, t), platform.loop
        if change is not None:
            k = jnp.where(on(change, t), change.loop_scale, jnp.ones_like(change.loop_scale))
            loop = VelocityLoop(loop.kp * k[None], loop.kd * k[None], loop.coordinates)
        tau = pd_torque(e_c, e_prev, dt, loop, rob_t)
        d = disturbance_at(t, platform.disturbance) + drag_at(change, t, stack([z[3], z[4]]))

        def field(zz, tt):
            force = d if resist is None else d + resist(zz[3], zz[4])
            return dynamics_cs(zz, tau, force, rob_t)

        return (INTEGRATORS[integrator](field)(z, t, dt), e_c), tau

    (z_next, e_last), taus = lax.scan(substep, (lift(s), e_c_prev), jnp.arange(n, dtype=s.dtype))
    return drop(z_next), e_last, taus


class PILoop(AbstractPlatform):
    """Eq. 25 with the ground's resistance to turning, under a per-wheel PI velocity loop.

    The loop is `PDLoop`'s on the setpoint v_c shifted by the integral part: each wheel's
    rate error e_φ (`wheel_rates` of v_c − v) is summed once a period, at its start,
    ξ ← clip(ξ + e_φ T_s, ±τ_max/(K_P k_i)) (so that it never asks for more than the torque
    limit), and the wheels' setpoints gain k_i ξ.  The tyres' contact patches resist turning
    by a torque −T_t tanh(ω/ω_t) on Eq. 25's ω axis (scrub: Coulomb-like above ω_t, viscous
    below).  State: (e_c of the last substep, ξ)."""

    robot: Robot
    loop: VelocityLoop
    disturbance: Disturbance
    integral: Float[Array, ""]  # k_i [1/s]
    scrub: Float[Array, "2"]  # (T_t [N m], ω_t [rad/s])
    change: Change | None = None
    kind: ClassVar[str] = "pi"

    def start(self, key, s, v_c_prev):
        return v_c_prev - s[3:], jnp.zeros_like(s[3:])

    def log_memory(self, memory) -> dict:
        return {"integral": memory[1]}

    def summed(self, xi: Array, e_c: Array, Ts: Array) -> Array:
        """ξ after one period's sum of the wheel-rate error of e_c = v_c − v, bounded so that
        K_P k_i ξ never passes τ_max."""
        k, ki = self.loop.kp, self.integral
        reach = jnp.where(k * ki > 0, self.robot.tau_max / jnp.where(k * ki > 0, k * ki, 1.0),
                          jnp.inf)  # fmt: skip
        return jnp.clip(xi + wheel_rates(e_c, self.robot) * Ts, -reach, reach)

    def respond(self, state, s, v_c, t0, Ts, n, integrator="rk4", noise=None):
        e_prev, xi = state
        r, ki = self.robot, self.integral
        v0 = s[3:] if noise is None else s[3:] + noise[0]
        xi = self.summed(xi, v_c - v0, Ts)
        shift = ki * xi  # (φ̇_r, φ̇_l) added to the setpoint, as (u, ω)
        v_set = v_c + stack([r.R * (shift[0] + shift[1]) / 2,
                             r.R * (shift[0] - shift[1]) / (2 * r.L)])  # fmt: skip
        T, w_t = self.scrub[0], self.scrub[1]

        def resist(u, w):
            return stack([jnp.zeros_like(w), -T * jnp.tanh(w / w_t)])

        s1, e_last, tau = period(self, s, e_prev, v_set, t0, Ts, n, integrator, noise, resist)
        return s1, (e_last, xi), tau

    def nominal(self, error):
        return scaled_mass(self, error)

    def first_order(self, A, Ts):
        """`PDLoop.first_order`: the P part alone over one period."""
        return PDLoop.first_order(self, A, Ts)


class VelocityInput(AbstractPlatform):
    """The identified velocity-input model (module docstring); θ = (θ1 … θ6)."""

    robot: Robot  # its mass and inertia scale the disturbance; its geometry is drawn
    theta: Float[Array, "6"]  # (6,)
    disturbance: Disturbance
    wheel_accel: Float[Array, "2"] | None = None  # (a_u, a_ω) of `torque_limited`; None: none
    change: Change | None = None  # None: the robot stays as it is (its loop_scale is refused)
    kind: ClassVar[str] = "velocity_input"

    def nominal(self, error):
        """θ1 and θ2, its mass-like and inertia-like parameters, × (1 + error)."""
        model = _unchanged(_undisturbed(self))
        return eqx.tree_at(lambda p: p.theta, model, model.theta.at[:2].multiply(1.0 + error))

    def first_order(self, A, Ts):
        """u̇ and ω̇ take u_ref/θ1 and ω_ref/θ2: diag(T_s/θ1, T_s/θ2)."""
        return A * (Ts / self.theta[:2])[None]

    def start(self, key, s, v_c_prev):
        return ()

    def respond(self, state, s, v_c, t0, Ts, n, integrator="rk4", noise=None):
        dt = Ts / n
        th = self.theta
        scale = 1.0 / M_bar_diag(self.robot)

        change = self.change

        def field(z, t):
            u, w, c, sn = z[3], z[4], z[5], z[6]
            d = scale * disturbance_at(t, self.disturbance)
            th_t, wheels = th, None
            if change is not None:  # θ1, θ2 and M̄ scale with the mass; the drag adds to d
                now = on(change, t)
                k = jnp.where(now, change.mass_scale, jnp.ones_like(change.mass_scale))[None]
                th_t = th.at[:2].multiply(k)
                force = disturbance_at(t, self.disturbance) + drag_at(change, t, stack([u, w]))
                d = scale / k * force
                wheels = jnp.where(now[None], change.wheel_torque_scale, 1.0)
            u_dot = (th_t[2] * w**2 - th_t[3] * u + v_c[0]) / th_t[0]
            w_dot = (-th_t[4] * u * w - th_t[5] * w + v_c[1]) / th_t[1]
            if self.wheel_accel is not None:
                u_dot, w_dot = torque_limited(u_dot, w_dot, self.wheel_accel, wheels)
            return (u * c, u * sn, w, u_dot + d[0], w_dot + d[1], -sn * w, c * w)

        step = INTEGRATORS[integrator](field)

        def substep(z, j):
            return step(z, t0 + j * dt, dt), None

        z, _ = lax.scan(substep, lift(s), jnp.arange(n, dtype=s.dtype))
        return drop(z), (), jnp.zeros((n, 2, *s.shape[1:]), s.dtype)  # no torques: it takes v_c


def torque_limited(u_dot, w_dot, a, wheels=None):
    """(u̇, ω̇) of a loop whose wheels share a torque limit: each wheel's share of the demand,
    u̇/a_u ± ω̇/a_ω (right +, left −), clipped to ±1 (± wheels (right, left), a weaker wheel's
    share of the limit), where a = (a_u, a_ω) are the largest accelerations the limit allows
    when the other is zero, 2 τ_max/(m R) and 2 τ_max L/(I R) on Eq. 25.  a = inf: the demand
    unchanged (an inf-safe `where`, so gradients stay finite)."""
    lim = jnp.isfinite(a[0]) & jnp.isfinite(a[1])
    au, aw = jnp.where(lim, a[0], 1.0), jnp.where(lim, a[1], 1.0)
    p, q = u_dot / au, w_dot / aw
    wr, wl = (1.0, 1.0) if wheels is None else (wheels[0], wheels[1])
    r, l = jnp.clip(p + q, -wr, wr), jnp.clip(p - q, -wl, wl)
    return jnp.where(lim, au * (r + l) / 2, u_dot), jnp.where(lim, aw * (r - l) / 2, w_dot)


class Quiet(eqx.Module):
    """No measurement noise."""

    def draw(self, key: Array, k: Array, n: int, dtype):
        return None


class VelocityNoise(eqx.Module):
    """Gaussian noise of std (σ_u, σ_ω) on the velocity measured at each substep; period k's
    draw comes from the run's key folded with 3, then k: (n, 2), members last (n, 2, M)."""

    std: Float[Array, "2"]  # (2,)

    def draw(self, key: Array, k: Array, n: int, dtype):
        def normal(key):
            key = jax.random.fold_in(jax.random.fold_in(key, 3), k)
            return jax.random.normal(key, (n, 2), dtype)

        return self.std[None] * per_member(normal, key)
