"""Fixed-step integrators as higher-order functions (MODEL.md, "Time").

`rk4(f)` and `euler(f)` take a vector field `f(s, t)` and return `step(s, t, dt) -> s_next`.
The closed loop holds the wheel torque over each step (a digital velocity loop), so `f` is smooth
within a step and RK4 keeps its fourth order.
"""

from __future__ import annotations

from collections.abc import Callable

from jax import Array

VectorField = Callable[[Array, Array], Array]
Step = Callable[[Array, Array, Array], Array]


def euler(f: VectorField) -> Step:
    """Explicit Euler: s + dt f(s, t)."""

    def step(s, t, dt):
        return s + dt * f(s, t)

    return step


def rk4(f: VectorField) -> Step:
    """Classical fourth-order Runge–Kutta."""

    def step(s, t, dt):
        k1 = f(s, t)
        k2 = f(s + 0.5 * dt * k1, t + 0.5 * dt)
        k3 = f(s + 0.5 * dt * k2, t + 0.5 * dt)
        k4 = f(s + dt * k3, t + dt)
        return s + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    return step


INTEGRATORS: dict[str, Callable[[VectorField], Step]] = {"rk4": rk4, "euler": euler}
