"""The `pi` platform (docs/MODEL.md §Platforms): Eq. 25 with the ground's resistance to
turning, under a per-wheel PI loop whose integral part acts once a period; checked by hand,
against the PD platform it extends, against scipy, and against the MuJoCo robot it models."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CONFIGS, cfg, problem
from scipy.integrate import solve_ivp

from wmrjax import config as C
from wmrjax.platform import PDLoop, PILoop

WHEEL = ('velocity_loop.coordinates="wheel"', "velocity_loop.kp=[0.165, 0.165]",
         "velocity_loop.kd=[0.0, 0.0]", "robot.torque_limit=1.5")  # fmt: skip
PI = ('platform.kind="pi"', *WHEEL)


def _period(pb, state, s, v_c):
    return jax.jit(lambda st, s, v: pb.platform.period(st, s, v, jnp.asarray(0.0), pb.Ts, pb.n))(
        state, jnp.asarray(s), jnp.asarray(v_c)
    )


def test_without_integral_or_scrub_it_is_the_pd_platform():
    """k_i = 0 and T_t = 0: every state and torque of a period is the PD platform's, per wheel."""
    s, v_c, prev = [0.1, -0.2, 0.4, 0.2, -0.3], [0.9, 2.0], jnp.asarray([0.8, 1.5])
    pd, pi = problem("table1", *WHEEL), problem("table1", *PI)
    assert isinstance(pd.platform, PDLoop) and isinstance(pi.platform, PILoop)
    s0 = jnp.asarray(s)
    a = _period(pd, pd.platform.init(None, s0, prev), s, v_c)
    b = _period(pi, pi.platform.init(None, s0, prev), s, v_c)
    np.testing.assert_allclose(b[0], a[0], rtol=1e-14, atol=1e-15)  # the state
    np.testing.assert_allclose(b[2], a[2], rtol=1e-14, atol=1e-15)  # each substep's torques
    np.testing.assert_allclose(b[1][1][0], a[1][1], rtol=1e-14)  # the loop's last e_c


def test_the_integral_part_sums_each_wheels_error_once_a_period_and_is_bounded():
    """ξ ← clip(ξ + e_φ T_s, ±τ_max/(K_P k_i)), and the first substep's torque is
    K_P (φ̇_set + k_i ξ − φ̇) clipped to τ_max: by hand, below and at the bound."""
    pb = problem("table1", *PI, "velocity_loop.integral=2.0")
    s, v_c = np.array([0.0, 0.0, 0.3, 0.2, -0.1]), np.array([0.25, 0.1])
    xi0 = jnp.asarray([0.5, -0.2])
    _, (_, (_, xi)), tau = _period(pb, (jnp.asarray(v_c), (v_c - s[3:], xi0)), s, v_c)
    R, L, Ts, k = 0.0746, 0.165, 0.05, 0.165  # table1's robot, the loop above
    e = np.array(
        [(v_c[0] - s[3] + L * (v_c[1] - s[4])) / R, (v_c[0] - s[3] - L * (v_c[1] - s[4])) / R]
    )
    np.testing.assert_allclose(xi, np.asarray(xi0) + e * Ts, rtol=1e-13)
    np.testing.assert_allclose(
        tau[0], np.clip(k * (e + 2.0 * np.asarray(xi)), -1.5, 1.5), rtol=1e-12
    )
    _, (_, (_, xi)), _ = _period(
        pb, (jnp.asarray(v_c), (v_c - s[3:], jnp.asarray([9.0, -9.0]))), s, v_c
    )
    np.testing.assert_allclose(xi, [1.5 / (k * 2.0), -1.5 / (k * 2.0)], rtol=1e-13)


def test_the_scrub_torque_slows_a_spin_as_tanh_says():
    """No loop (K_P = 0), a = 0: I_c ω̇ = −T_t tanh(ω/ω_t), against scipy over one second."""
    pb = problem("table1", *PI, "velocity_loop.kp=[0.0, 0.0]", "robot.com_offset=0.0",
                 "robot.scrub=[0.6, 0.3]")  # fmt: skip
    I_c = float(pb.platform.robot.I_c)
    s = jnp.asarray([0.0, 0.0, 0.0, 0.0, 2.0])
    state = pb.platform.init(None, s, jnp.zeros(2))
    step = jax.jit(
        lambda st, s: pb.platform.period(st, s, jnp.zeros(2), jnp.asarray(0.0), pb.Ts, pb.n)
    )
    for _ in range(20):
        s, state, _ = step(state, s)
    ref = solve_ivp(
        lambda t, w: -0.6 * np.tanh(w / 0.3) / I_c, (0, 1.0), [2.0], rtol=1e-12, atol=1e-12
    )
    assert float(s[4]) == pytest.approx(ref.y[0, -1], abs=1e-8) and float(s[4]) < 2.0


def test_its_keys_apply_to_it_alone_and_are_checked():
    with pytest.raises(C.ConfigError, match=r"\[robot\] scrub: expected T_t ≥ 0 and ω_t > 0"):
        cfg("table1", *PI, "robot.scrub=[1.0, 0.0]")
    pi, pd = problem("table1", *PI), problem("table1")
    for name in ("robot.scrub", "velocity_loop.integral"):
        assert C.traced(name, pi)[0] and not C.traced(name, pd)[0], name


def test_the_mujoco_robot_resists_turning_as_eq25_alone_does_not():
    """The MuJoCo robot's tyres touch the floor at two points each, 4 cm apart: a spin with the
    loop slack (K_P tiny) dies out in a fraction of a second, where Eq. 25 with its centre of
    mass behind the axle would keep (or grow) it; the pi platform's scrub is this torque."""
    pytest.importorskip("mujoco")
    from wmrjax.mujoco_plant import MujocoRobot

    robot = MujocoRobot(C.load(cfg("table1_pioneer3dx").source, ["plant.wheel_gain=1e-9"]))
    robot.reset([0.0, 0.0, 0.0])
    d, L, R = robot.data, 0.165, 0.0975
    d.qvel[0], d.qvel[5] = 0.5, 0.3
    d.qvel[robot.wheels] = [(0.5 - L * 0.3) / R, (0.5 + L * 0.3) / R]
    robot.mj.mj_step(robot.model, d, nstep=250)  # 0.25 s, nothing driving the wheels
    assert abs(d.qvel[5]) < 0.03 and d.qvel[0] > 0.45


def test_the_scrub_fit_recovers_a_planted_tanh():
    from wmrjax.mujoco_plant import scrub_fit

    w = np.array([0.05, 0.1, 0.3, 0.6, 1.0, 2.0, 4.0])
    T_t, w_t = scrub_fit(np.stack([w, 0.9 * np.tanh(w / 0.25)], 1))
    assert T_t == pytest.approx(0.9, rel=0.02) and w_t == pytest.approx(0.25, rel=0.02)


def test_the_spin_test_and_the_robots_pi_file():
    """The floor's torque rises with the turn rate and levels off near 1 N m; the pi file holds
    the MJCF's body by hand: m = 9 + 2 I_w/R² = 9.5 (a 0.5 kg cylinder's I_w = m_w R²/2),
    a = (7.8 · (−0.05) + 0.2 · (−0.2))/9, the caster and the chassis behind the axle."""
    pytest.importorskip("mujoco")
    import tomllib

    from wmrjax.mujoco_plant import spec_platform, turning_resistance

    c = cfg("table1_pioneer3dx")
    rows = turning_resistance(c, rates=(0.1, 0.3, 1.0, 4.0))
    assert np.all(np.diff(rows[:, 1]) > 0) and 0.8 < rows[-1, 1] < 1.5
    assert np.all(rows[:, 0] < [0.1, 0.3, 1.0, 4.0])  # the tyres slip as they scrub
    spec = tomllib.loads(spec_platform(c, (1.0, 0.3)))
    assert spec["platform"]["kind"] == "pi" and spec["robot"]["scrub"] == [1.0, 0.3]
    assert spec["robot"]["mass"] == pytest.approx(9.5, rel=1e-12)
    assert spec["robot"]["com_offset"] == pytest.approx((7.8 * -0.05 + 0.2 * -0.2) / 9, rel=1e-12)
    assert spec["velocity_loop"]["kp"] == [c.plant.wheel_gain] * 2


@pytest.mark.slow
def test_the_robots_pi_file_predicts_its_fixed_gain_mse(tmp_path):
    """The oracle model (the MJCF's body, [plant]'s loop, the spin test's scrub) predicts the
    MuJoCo robot's fixed-gain MSE on Table 1's Pioneer protocol within the factor predict
    asks (1.5), at the paper's gains and at K_y = 30."""
    pytest.importorskip("mujoco")
    import json

    from wmrjax.cli import main
    from wmrjax.mujoco_plant import scrub_fit, spec_platform, turning_resistance

    c = cfg("table1_pioneer3dx")
    (tmp_path / "pi.toml").write_text(spec_platform(c, scrub_fit(turning_resistance(c))))
    for K in ("1.0, 120.0, 3.0", "1.0, 30.0, 3.0"):
        mse = {}
        for name, where in (("model", ["--platform", str(tmp_path / "pi.toml")]),
                            ("plant", ["--plant", "mujoco"])):  # fmt: skip
            out = tmp_path / name
            argv = ["run", str(CONFIGS / "table1_pioneer3dx.toml"), "--quiet", "--no-figure",
                    "--out", str(out), "--set", "adaptation.enabled=false",
                    "--set", f"controller.gains=[{K}]", *where]  # fmt: skip
            assert main(argv) == 0
            mse[name] = json.loads((out / "metrics.json").read_text())["mse"]
        assert 1 / 1.5 < mse["model"] / mse["plant"] < 1.5, (K, mse)
