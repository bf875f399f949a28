"""A robot that changes during the run ([change], `platform.Change`): each kind of change,
made at t = 0, is the robot configured that way from the start; made later, the run is the
unchanged one until then; the exact Jacobian follows it and the nominal model only if told."""

import numpy as np
import pytest
from helpers import cfg, problem, run_log

from wmrjax import ConfigError, load, to_problem
from wmrjax.config import shipped, source

SHORT = ("sim.duration=3.0", "adaptation.jacobian=exact")
VI = ('platform.kind="velocity_input"', "robot.com_offset=0.0")


def _traj(*sets, base="table1"):
    log = run_log(problem(base, *SHORT, *sets)).log
    return np.asarray(log["s"]), np.asarray(log["K"])


def _same(a, b, rtol=1e-10):
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=rtol, atol=1e-12)


@pytest.mark.parametrize(
    "change, configured",
    [
        (("change.mass_scale=1.5",), ("robot.mass=21.0", "robot.inertia=0.6000000000000001")),
        (("change.loop_scale=0.5",), ("velocity_loop.kp=[70.0, 2.2]",
                                      "velocity_loop.kd=[0.1, 0.003]")),
        (("robot.torque_limit=4.0", "change.wheel_torque_scale=[0.5, 0.5]"),
         ("robot.torque_limit=2.0",)),
    ],
)  # fmt: skip
def test_a_change_at_zero_is_the_robot_so_configured(change, configured):
    _same(_traj("change.at=0.0", *change), _traj(*configured))


def test_a_drag_at_zero_on_the_velocity_input_model_is_its_damping_theta():
    """u̇ gains −b_u u / m, i.e. θ4 + θ1 b_u / m; ω̇ gains −b_ω ω / I, i.e. θ6 + θ2 b_ω / I."""
    t = np.array([0.2604, 0.2509, -0.0005, 0.9965, 0.0026, 1.0768])
    m, I, b = 14.0, 0.4, (2.0, 0.1)
    t2 = t.copy()
    t2[3] += t[0] * b[0] / m
    t2[5] += t[1] * b[1] / I
    theta = "platform.theta=[" + ", ".join(repr(float(x)) for x in t2) + "]"
    _same(_traj(*VI, "change.at=0.0", f"change.drag=[{b[0]}, {b[1]}]"), _traj(*VI, theta))


def test_a_payload_at_zero_on_the_velocity_input_model_scales_theta1_and_theta2():
    t = np.array([0.2604, 0.2509, -0.0005, 0.9965, 0.0026, 1.0768]) * [1.5, 1.5, 1, 1, 1, 1]
    theta = "platform.theta=[" + ", ".join(repr(float(x)) for x in t) + "]"
    _same(_traj(*VI, "change.at=0.0", "change.mass_scale=1.5"), _traj(*VI, theta))


def test_a_later_change_leaves_the_run_as_it_was_until_then():
    (s0, K0), (s1, K1) = _traj(), _traj("change.at=1.5", "change.mass_scale=2.0")
    before = 30  # the samples of t < 1.5 s (T_s = 0.05 s)
    np.testing.assert_array_equal(s0[: before + 1], s1[: before + 1])  # s(1.5) came before it
    np.testing.assert_array_equal(K0[: before + 1], K1[: before + 1])
    assert np.abs(s0[before + 2 :] - s1[before + 2 :]).max() > 1e-6


def test_without_a_time_the_change_is_no_part_of_the_problem():
    assert problem("table1").platform.change is None
    assert problem("table1", "change.at=5.0").platform.change is not None


def _jacobians(*sets):
    c = cfg("table1", *SHORT, "adaptation.nominal_error=0.0", *sets)
    log = run_log(to_problem(c), record=(source(c, "nominal"),)).log
    return np.asarray(log["J_exact"]), np.asarray(log["J_nominal"])


def test_the_exact_jacobian_follows_the_change_and_the_nominal_model_only_if_told():
    """At t = 0, a payload of × 1.5 is the robot of 21 kg: its exact J, and the nominal
    model's J where the model is told; untold, the model stays at 14 kg."""
    payload = ("change.at=0.0", "change.mass_scale=1.5")
    exact, nominal = _jacobians("robot.mass=21.0", "robot.inertia=0.6000000000000001")
    told = _jacobians(*payload, "change.model_knows=true")
    untold = _jacobians(*payload)
    _same(told, (exact, nominal))
    np.testing.assert_allclose(untold[0], exact, rtol=1e-10, atol=1e-12)
    assert np.abs(untold[1] - nominal).max() > 0.1 * np.abs(nominal).max()


@pytest.mark.parametrize(
    "sets, expect",
    [
        (("change.mass_scale=1.5",), "[change] at: expected the time of the change"),
        (('platform.kind="velocity_input"', "change.at=1.0", "change.loop_scale=2.0"),
         "[change] loop_scale: expected 1.0 on velocity_input"),
        (("change.at=1.0", "change.wheel_torque_scale=[0.5, 1.0]"),
         "[change] wheel_torque_scale: expected (1.0, 1.0) without a torque limit"),
        (("controller.type=dynamic_nn", "adaptation.enabled=false", "change.at=1.0"),
         "[change] at: expected inf with [controller] type = 'dynamic_nn'"),
    ],
)  # fmt: skip
def test_a_change_that_would_not_act_is_refused(sets, expect):
    with pytest.raises(ConfigError, match=expect.replace("[", r"\[").replace("(", r"\(")
                       .replace(")", r"\)")):  # fmt: skip
        load(shipped.path("table1.toml"), list(sets))


def test_weaker_wheels_at_zero_on_the_velocity_input_model_are_its_wheel_accel_scaled():
    """Each wheel's share clipped to ±s is a = (a_u, a_ω) × s: a·clip(p ± q, ±s)."""
    lim = (*VI, "platform.wheel_accel=[2.0, 8.0]")
    _same(_traj(*lim, "change.at=0.0", "change.wheel_torque_scale=[0.25, 0.25]"),
          _traj(*VI, "platform.wheel_accel=[0.5, 2.0]"))  # fmt: skip
