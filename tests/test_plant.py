"""Sec. 2: RK4 against scipy, RK4's order, and the identities of Eq. 7 and Eq. 14.  (The
simulated motion's no-slip constraint, by differences of the trajectory itself, and the
dynamics_cs path every run takes are checked in `test_equations.py`.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wmrjax import robot
from wmrjax.integrators import euler, rk4

P = robot.Robot(
    m=jnp.array(14.0),
    I_c=jnp.array(0.4),
    a=jnp.array(0.08),
    R=jnp.array(0.075),
    L=jnp.array(0.19),
    tau_max=jnp.array(jnp.inf),
)
S0 = np.array([0.2, -0.1, 0.3, 0.1, 0.0])


def torque(t):
    """A smooth, varying open-loop torque profile: turns both ways, speeds up and brakes."""
    return jnp.stack([0.6 * jnp.sin(0.7 * t) + 0.2, 0.5 * jnp.cos(1.3 * t) + 0.1 * t / 10])


def f(s, t):
    return robot.dynamics(s, torque(t), jnp.zeros(2), P)


def integrate(method, dt, T=10.0):
    step = jax.jit(method(f))
    n = int(round(T / dt))

    def body(s, k):
        return step(s, k * dt, dt), None

    s, _ = jax.lax.scan(body, jnp.asarray(S0), jnp.arange(n, dtype=float))
    return np.asarray(s)


@pytest.fixture(scope="module")
def reference_solution():
    f_jit = jax.jit(f)  # one compile, then each of DOP853's many calls is cheap
    sol = solve_ivp(
        lambda t, s: np.asarray(f_jit(jnp.asarray(s), t)),
        (0.0, 10.0),
        S0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    )
    assert sol.success
    return sol.y[:, -1]


@pytest.mark.slow
def test_rk4_matches_solve_ivp(reference_solution):
    assert float(P.a) != 0.0
    s = integrate(rk4, 0.005)
    assert np.max(np.abs(s[:3] - reference_solution[:3])) < 1e-6
    assert np.max(np.abs(s[3:] - reference_solution[3:])) < 1e-6


@pytest.mark.parametrize("method,order", [(rk4, 4), (euler, 1)])
def test_observed_order(reference_solution, method, order):
    dts = np.array([0.04, 0.02, 0.01, 0.005]) if order == 4 else np.array([0.02, 0.01, 0.005])
    errs = [np.max(np.abs(integrate(method, dt) - reference_solution)) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - order) < 0.2, (slope, errs)


@pytest.mark.parametrize("method", [rk4, euler])
def test_a_tuple_state_integrates_as_the_array_does(method):
    """The integrators map over a pytree state (the platforms carry a tuple of components) with
    the array's arithmetic per leaf: the same numbers to the last bit, each run eagerly."""
    s0, t, dt = jnp.asarray(S0), 0.3, 0.01
    arr = method(f)(s0, t, dt)
    tup = method(lambda z, tt: tuple(f(jnp.stack(z), tt)))(tuple(s0), t, dt)
    assert isinstance(tup, tuple) and len(tup) == 5
    np.testing.assert_array_equal(np.stack(tup), arr)


def test_S_T_A_T_is_zero_at_random_poses():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = jnp.asarray(rng.normal(size=5) * 3)
        p = robot.Robot(*(jnp.asarray(v) for v in rng.uniform(0.05, 2.0, 5)), jnp.inf)
        np.testing.assert_allclose(robot.S(q, p).T @ robot.A(q, p).T, 0.0, atol=1e-14)
    # and the identity is not trivially zero: A q̇ ≠ 0 for a sliding motion
    q = jnp.zeros(5)
    assert abs(float((robot.A(q, P) @ jnp.array([0.0, 1.0, 0, 0, 0]))[0])) > 0.5


def test_dynamics_matches_eq25_by_hand():
    s = jnp.array([0.0, 0.0, 0.4, 0.3, -0.7])
    tau, d = jnp.array([0.5, -0.2]), jnp.array([0.1, 0.02])
    m, I, a, R, L = 14.0, 0.4, 0.08, 0.075, 0.19
    u_dot = a * 0.7**2 + ((0.5 - 0.2) / R + 0.1) / m
    w_dot = (L * (0.5 + 0.2) / R + 0.02 - m * a * (-0.7) * 0.3) / (I + m * a**2)
    np.testing.assert_allclose(robot.dynamics(s, tau, d, P)[3:], [u_dot, w_dot], rtol=1e-14)
    np.testing.assert_allclose(robot.B_bar_inv(P) @ robot.B_bar(P), np.eye(2), atol=1e-14)
