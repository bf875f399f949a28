"""Tests that would catch a wrong equation (issue 10, section 8): each checks the code against a
value computed here by hand or by an independent integrator, not against the code's own
rotations and scalings.  Each one kills a mutant of `tests/mutation/mutation.py` that the rest of
the suite let through."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
import scipy.signal
from helpers import period_jit, problem, run_log
from scipy.integrate import solve_ivp

from wmrjax import direct_model, jacobians, metrics, robot
from wmrjax.controllers import T_e, pd_torque
from wmrjax.dynamic_nn import tune as tune_weights
from wmrjax.laws import Kanayama
from wmrjax.platform import Disturbance, measured, period
from wmrjax.references import evaluate


def test_linear_reference_moves_along_its_heading():
    pb = problem(
        "linear", "reference.heading=0.3", "reference.speed=0.5", "reference.origin=[1, 2]"
    )
    q, v, w = evaluate(jnp.asarray(4.0), pb.ref)
    np.testing.assert_allclose(q, [1 + 2 * np.cos(0.3), 2 + 2 * np.sin(0.3), 0.3], rtol=1e-14)
    np.testing.assert_allclose([v, w], [0.5, 0.0], atol=1e-14)


def _open_loop(pb, d, start=0.0, end=np.inf):
    """The PD platform with its loop gains at 0 (τ = 0): the disturbance is the only input."""
    zero = jnp.zeros(2)
    plat = eqx.tree_at(lambda p: (p.loop.kp, p.loop.kd), pb.platform, (zero, zero))
    return eqx.tree_at(
        lambda p: p.disturbance,
        plat,
        Disturbance(jnp.asarray(start), jnp.asarray(end), jnp.asarray(d, float)),
    )


def test_disturbance_drives_eq25_with_its_sign_inside_its_window_only():
    """d = (d_u, d_ω) on Eq. 25 with τ = 0, integrated by `platform.period` (the dynamics_cs
    path every run takes) against scipy's DOP853 of `robot.dynamics` (the sin/cos form)."""
    pb = problem("linear", "robot.com_offset=0.08")
    rob = pb.platform.robot
    d = np.array([3.0, -0.4])
    s0 = jnp.asarray([0.3, -0.2, 0.5, 0.2, 0.1])
    plat = _open_loop(pb, d)
    s = s0
    for k in range(10):  # 1 s in periods of 0.1 s, 10 substeps each
        s = period_jit(plat, s, jnp.zeros(2), jnp.zeros(2), jnp.asarray(0.1 * k), pb.Ts, pb.n)[0]
    ref = solve_ivp(
        lambda t, z: np.asarray(robot.dynamics(jnp.asarray(z), jnp.zeros(2), jnp.asarray(d), rob)),
        (0.0, 1.0),
        np.asarray(s0),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    ).y[:, -1]
    np.testing.assert_allclose(np.asarray(s), ref, atol=1e-8)
    # by hand, in the first instant: u̇ = a ω² + d_u / m,  ω̇ = (d_ω − m a ω u) / (I_c + m a²)
    m, I, a = 14.0, 0.4, 0.08
    vd = robot.v_dot(s0[3:], jnp.zeros(2), jnp.asarray(d), rob)
    np.testing.assert_allclose(
        vd, [a * 0.01 + 3.0 / m, (-0.4 - m * a * 0.1 * 0.2) / (I + m * a**2)]
    )
    # outside [start, end) the disturbance does nothing; inside it acts from its start
    off = _open_loop(pb, d, start=2.0, end=3.0)
    quiet = _open_loop(pb, [0.0, 0.0])
    for t0, acts in ((0.0, False), (1.95, True), (3.0, False)):
        a_, b_ = (
            period_jit(p, s0, jnp.zeros(2), jnp.zeros(2), jnp.asarray(t0), pb.Ts, pb.n)[0]
            for p in (off, quiet)
        )
        assert bool(jnp.any(a_ != b_)) == acts, t0


def test_simulated_motion_has_no_lateral_slip_at_the_centre_of_mass():
    """Eq. 7's first row, −ẋ_c sin θ + ẏ_c cos θ − a θ̇ = 0, with q̇ by central differences of
    the trajectory `platform.period` simulates (driven by d, turning and speeding up), not from
    the model's own kinematics: the residual is the differences' O(h²) error."""
    pb = problem("linear", "robot.com_offset=0.08")
    plat = _open_loop(pb, [2.0, 0.3])
    a = 0.08

    def lateral(h):
        def body(s, k):
            s1 = period(plat, s, jnp.zeros(2), jnp.zeros(2), k * h, jnp.asarray(h), 2)[0]
            return s1, s1

        s0 = jnp.asarray([0.0, 0.0, 0.2, 0.1, 0.0])
        s = np.asarray(jax.lax.scan(body, s0, jnp.arange(int(2.0 / h), dtype=float))[1])
        c = s[:, :2] + a * np.stack([np.cos(s[:, 2]), np.sin(s[:, 2])], 1)
        cd, thd = (c[2:] - c[:-2]) / (2 * h), (s[2:, 2] - s[:-2, 2]) / (2 * h)
        th = s[1:-1, 2]
        assert np.hypot(*cd.T).max() > 0.2 and np.ptp(th) > 0.5  # it moved and turned
        return np.max(np.abs(-cd[:, 0] * np.sin(th) + cd[:, 1] * np.cos(th) - a * thd)), (cd, th)

    r1, (cd, th) = lateral(0.01)
    r2, _ = lateral(0.005)
    assert r1 < 1e-4 and 3.5 < r1 / r2 < 4.5  # → 0 as h², as a central difference does
    skid = -cd[:, 0] * np.sin(th + 0.01) + cd[:, 1] * np.cos(th + 0.01)  # slipping sideways
    assert np.max(np.abs(skid)) > 100 * r1


def test_dynamics_cs_is_dynamics_on_the_lifted_state():
    rng = np.random.default_rng(1)
    rob = problem("linear", "robot.com_offset=0.08").platform.robot
    for _ in range(10):
        s = jnp.asarray(rng.normal(size=5))
        tau, d = jnp.asarray(rng.normal(size=2)), jnp.asarray(rng.normal(size=2))
        z = jnp.concatenate([s, jnp.stack([jnp.cos(s[2]), jnp.sin(s[2])])])
        f = jnp.stack(robot.dynamics_cs(z, tau, d, rob))
        np.testing.assert_allclose(f[:5], robot.dynamics(s, tau, d, rob), rtol=1e-14)
        np.testing.assert_allclose(f[5:], [-np.sin(s[2]) * s[4], np.cos(s[2]) * s[4]], rtol=1e-14)


def test_gain_update_uses_the_next_samples_error():
    """Eq. 37 inside Adaptive.adapt, by hand: −(Γ e_p(k+1))ᵀ T_e(θ(k+1)) J ∂v_c/∂K(e_p(k))."""
    pb = problem("table1", "adaptation.beta=[0.0, 0.0, 0.0]")
    gains = pb.gains
    rng = np.random.default_rng(2)
    J = jnp.asarray(rng.normal(size=(3, 2)))
    e_p, e_p1 = jnp.asarray([0.1, -0.2, 0.05]), jnp.asarray([-0.3, 0.15, 0.2])
    th1, v_r = jnp.asarray(0.7), jnp.asarray(0.4)
    state = gains.init()
    w_r = jnp.asarray(0.0)
    new, log = gains.adapt(state, (J,), e_p1, th1, Kanayama().dvc_dK(e_p, v_r, w_r, state.K))
    gamma = np.asarray(gains.law.gamma)
    c, s = np.cos(0.7), np.sin(0.7)
    Te = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    dK = np.array([[0.1, 0, 0], [0, 0.4 * -0.2, 0.4 * np.sin(0.05)]])
    g = -(gamma * np.asarray(e_p1)) @ Te @ np.asarray(J) @ dK
    np.testing.assert_allclose(log["grad"], g, rtol=1e-13)
    eta = np.asarray(gains.law.eta)
    np.testing.assert_allclose(
        new.K, np.clip(np.asarray(state.K) - eta * g, 0.01, 1000), rtol=1e-13
    )
    np.testing.assert_allclose(Kanayama().dvc_dK(e_p, v_r, w_r, state.K), dK, rtol=1e-14)
    np.testing.assert_allclose(T_e(th1), Te, rtol=1e-14)


def test_the_rollout_takes_dvc_dK_at_the_sample_whose_command_the_gains_made():
    """Eq. 37 in the closed loop, read off the run's log: the gradient of period k is
    −(Γ e_p(k+1))ᵀ T_e(θ(k+1)) J(k) ∂v_c/∂K(e_p(k), K(k)), e_p(k+1) and θ(k+1) the next sample's."""
    pb = problem("table1", "adaptation.jacobian=nominal", "sim.duration=1.0")
    log = {k: np.asarray(v) for k, v in run_log(pb).log.items()}
    gamma = np.asarray(pb.gains.law.gamma)
    for k in (3, 12):
        dK = np.asarray(Kanayama().dvc_dK(*(jnp.asarray(log[n][k]) for n in ("e_p", "v_r", "w_r",
                                                                              "K"))))  # fmt: skip
        g = -(gamma * log["e_p"][k + 1]) @ np.asarray(T_e(log["s"][k + 1][2])) @ log["J"][k] @ dK
        np.testing.assert_allclose(log["grad"][k], g, rtol=1e-10)


def test_weight_tuning_is_fierro_lewis_with_e_modification():
    """One Euler step of Ŵ̇ = F σ̄ e_cᵀ − F σ̄' V̂ᵀ x̄ e_cᵀ − κ F ‖e_c‖ Ŵ and
    V̂̇ = G x̄ (σ̂'ᵀ Ŵ e_c)ᵀ − κ G ‖e_c‖ V̂, by hand, with σ̄ = (1, σ̂) the hidden layer and its
    bias unit (whose row of σ̄' is 0, and whose row of Ŵ does not reach V̂)."""
    pb = problem("table1", "controller.type=dynamic_nn", "adaptation.enabled=false",
                 "dynamic_nn.kappa=0.3")  # fmt: skip
    c = pb.platform
    rng = np.random.default_rng(3)
    W, V = rng.normal(size=(11, 2)), rng.normal(size=(7, 10)) * 0.3
    x, e = rng.normal(size=7), np.array([0.3, -0.5])
    sig = np.tanh(x @ V)
    dsig = 1 - sig**2
    F, G, kappa, dt = 10.0, 1.0, 0.3, 0.01
    n = np.linalg.norm(e)
    sig_bar = np.concatenate([[1.0], sig])
    lin_bar = np.concatenate([[0.0], dsig * (x @ V)])
    W_dot = F * np.outer(sig_bar, e) - F * np.outer(lin_bar, e) - kappa * F * n * W
    V_dot = G * np.outer(x, dsig * (W[1:] @ e)) - kappa * G * n * V
    W1, V1 = tune_weights(c, *(jnp.asarray(v) for v in (W, V, x, sig, e)), jnp.asarray(dt))
    np.testing.assert_allclose(W1, W + dt * W_dot, rtol=1e-13)
    np.testing.assert_allclose(V1, V + dt * V_dot, rtol=1e-13)


def test_final_gains_are_those_after_the_last_period():
    """metrics.summary(log, final.K) reports K(N), as rollout's Final does; the log's last K is
    K(N−1), one adaptation step earlier."""
    pb = problem("table1", "sim.duration=3", "network.warmup=200",
                 "adaptation.eta=[90.0, 90.0, 90.0]")  # fmt: skip
    out = run_log(pb)
    m = metrics.summary(out.log, out.final.K)
    np.testing.assert_array_equal(m["final_gains"], np.asarray(out.final.K))
    assert np.any(np.asarray(out.log["K"][-1]) != np.asarray(out.final.K))


def test_finite_includes_the_state_after_the_last_period():
    """A disturbance of 1e300 N in the last period only: every logged sample is finite, the
    state after it is not, and the run says non-finite."""
    pb = problem("linear", "sim.duration=1", "disturbance.start=0.95", "disturbance.end=2.0",
                 "disturbance.torque=[1e300, 1e300]")  # fmt: skip
    out = run_log(pb)
    assert np.all(np.isfinite(np.asarray(out.log["s"])))
    assert not np.all(np.isfinite(np.asarray(out.final.s)))
    assert not bool(out.metrics.finite)
    assert metrics.diverged_at(out.log, out.final.s) == pytest.approx(1.0)


@pytest.mark.parametrize("nperseg", [64, 65, 101])
def test_welch_matches_scipy_for_odd_and_even_segments(nperseg):
    x = np.random.default_rng(4).normal(size=700)
    f, P = metrics.welch(x, 10.0, nperseg)
    fs, Ps = scipy.signal.welch(x, 10.0, nperseg=nperseg)
    np.testing.assert_allclose(f, fs, rtol=1e-14)
    np.testing.assert_allclose(P, Ps, rtol=1e-12)


@pytest.mark.slow
def test_float32_run_agrees_with_float64():
    """The speed dtype: every array float32, the metrics within float32's reach of float64."""
    sets = ("sim.duration=10", "network.warmup=500")
    r64 = run_log(problem("table1", *sets))
    r32 = run_log(problem("table1", *sets, "sim.dtype=float32"))
    assert r32.log["s"].dtype == jnp.float32 and r32.final.K.dtype == jnp.float32
    assert r64.log["s"].dtype == jnp.float64
    np.testing.assert_allclose(float(r32.metrics.mse), float(r64.metrics.mse), rtol=2e-3)
    # positions within 2 mm; the heading within 0.01 rad (K_y = 120's limit cycle amplifies
    # float32's rounding: measured 7e-3 rad at most)
    np.testing.assert_allclose(r32.log["s"][:, :2], r64.log["s"][:, :2], atol=2e-3)
    np.testing.assert_allclose(r32.log["s"][:, 2], r64.log["s"][:, 2], atol=1e-2)


def test_pd_torque_by_hand():
    """Eq. 28–29: τ = clip(B̄⁻¹ (K_P e_c + K_D (e_c − e_c,prev)/dt)), B̄⁻¹ = (R/2)[[1, 1/L],
    [1, −1/L]]."""
    pb = problem("linear", "robot.torque_limit=2.0")
    e, e_prev, dt = jnp.asarray([0.2, -0.3]), jnp.asarray([0.1, 0.1]), jnp.asarray(0.01)
    kp, kd = np.array([140.0, 4.4]), np.array([0.2, 0.006])
    R, L = 0.0746, 0.165  # configs/linear.toml's (the ERA-MOBI's)
    assert (float(pb.platform.robot.R), float(pb.platform.robot.L)) == (R, L)
    tb = kp * np.asarray(e) + kd * (np.asarray(e) - np.asarray(e_prev)) / 0.01
    tau = 0.5 * R * np.array([tb[0] + tb[1] / L, tb[0] - tb[1] / L])
    got = pd_torque(e, e_prev, dt, pb.platform.loop, pb.platform.robot)
    np.testing.assert_allclose(got, np.clip(tau, -2.0, 2.0), rtol=1e-14)


def test_the_per_wheel_loop_is_the_body_loop_where_its_gains_are_equal():
    """Eq. 29's diag(K_Pr, K_Pl) on the wheel rates, K_Pr = K_Pl = k, is the (u, ω) loop with
    K_P = (2k/R², 2kL²/R²) (and K_D alike): the same run, the same analytic Jacobian."""
    R, L, k, kd = 0.0746, 0.165, 0.4, 0.0006
    body = [f"velocity_loop.kp=[{2 * k / R**2!r}, {2 * k * L**2 / R**2!r}]",
            f"velocity_loop.kd=[{2 * kd / R**2!r}, {2 * kd * L**2 / R**2!r}]"]  # fmt: skip
    wheel = ["velocity_loop.coordinates=wheel", f"velocity_loop.kp=[{k}, {k}]",
             f"velocity_loop.kd=[{kd}, {kd}]"]  # fmt: skip
    sets = ("sim.duration=10", "robot.torque_limit=3.0")
    a, b = (run_log(problem("sinusoid", *sets, *x)).log for x in (body, wheel))
    np.testing.assert_allclose(b["s"], a["s"], rtol=1e-9, atol=1e-12)
    pa, pb = (problem("sinusoid", *x).platform for x in (body, wheel))
    A = jnp.arange(6.0).reshape(3, 2)
    np.testing.assert_allclose(pb.first_order(A, 0.05), pa.first_order(A, 0.05), rtol=1e-12)
    # unequal wheel gains: a straight command turns the robot toward the weaker wheel's side
    e = jnp.asarray([0.1, 0.0])
    loop = eqx.tree_at(lambda lp: lp.kp, pb.loop, jnp.asarray([2 * k, k]))
    tau = pd_torque(e, e, jnp.asarray(0.01), loop, pb.robot)
    assert float(tau[0]) == pytest.approx(2 * float(tau[1]))
    # and its (u, ω) gain, which Eq. 52's first-order J uses, is ∂τ̄/∂e_c of the loop (K_D = 0)
    loop = eqx.tree_at(lambda lp: lp.kd, loop, jnp.zeros(2))
    tau_bar = lambda ec: robot.B_bar(pb.robot) @ pd_torque(ec, e, jnp.asarray(0.01), loop, pb.robot)  # noqa: E731
    K = jax.jacfwd(tau_bar)(e)
    uneven = eqx.tree_at(lambda p: p.loop, pb, loop)
    M = np.asarray(robot.M_bar_diag(pb.robot))
    np.testing.assert_allclose(uneven.first_order(A, 0.05), A @ ((0.05 / M)[:, None] * K),
                               rtol=1e-12)  # fmt: skip


def test_the_first_period_has_no_derivative_kick():
    """e_c(−1) = v_c(0) − v(0), so the first substep's torque is the P term alone."""
    pb = problem("linear", "sim.duration=1", "sim.initial_velocity=[0.1, 0.2]")
    log = run_log(pb).log
    e0 = np.asarray(log["v_c"][0]) - np.array([0.1, 0.2])
    tb = np.array([140.0, 4.4]) * e0
    R, L = 0.0746, 0.165
    assert (float(pb.platform.robot.R), float(pb.platform.robot.L)) == (R, L)
    expected = 0.5 * R * np.array([tb[0] + tb[1] / L, tb[0] - tb[1] / L])
    np.testing.assert_allclose(log["tau"][0, 0], expected, rtol=1e-12)


def test_velocity_noise_is_new_at_every_substep_and_period():
    pb = problem("linear", "sim.velocity_noise=[0.1, 0.2]")
    key = jax.random.key(0)
    a, b = (np.asarray(pb.sensor.draw(key, jnp.asarray(k), 10, jnp.float64)) for k in (0, 1))
    assert a.shape == (10, 2) and len({tuple(r) for r in a}) == 10 and not np.allclose(a, b)
    z = jnp.arange(7.0)
    for j in (0, 3, 9):
        np.testing.assert_array_equal(measured(z, jnp.asarray(a), jnp.asarray(j)), z[3:5] + a[j])
    big = np.asarray(pb.sensor.draw(key, jnp.asarray(2), 20000, jnp.float64))
    np.testing.assert_allclose(big.std(0), [0.1, 0.2], rtol=0.03)


def test_a_control_delay_sends_the_previous_command():
    """Under a one-period delay, v_c(k) sent is the command made at sample k−1 (Eq. 27 from the
    logged e_p, v_r, ω_r and K of k−1), and SMC_u counts the commands sent."""
    pb = problem("table1", "sim.duration=3", "network.warmup=200", "sim.control_delay=1")
    out = run_log(pb)
    log = {k: np.asarray(v) for k, v in out.log.items()}
    made = jax.vmap(Kanayama().command)(log["e_p"], log["v_r"], log["w_r"], log["K"])
    np.testing.assert_allclose(log["v_c"][1:], np.asarray(made)[:-1], rtol=1e-13)
    m = metrics.summary(out.log, out.final.K)
    np.testing.assert_allclose(float(out.metrics.smc_u), m["smc_u"], rtol=1e-12)
    np.testing.assert_allclose(float(out.metrics.smc_w), m["smc_w"], rtol=1e-12)


def test_network_features_and_adam_by_hand():
    """The increment network's inputs are (u_c, ω_c, u, ω); its Adam, in the folded form, gives
    optax.adam's numbers to the last bits (9e-15 relative at most over these 20 steps)."""
    s, v_c = jnp.asarray([1.0, 2.0, 0.3, 0.4, 0.5]), jnp.asarray([0.6, 0.7])
    np.testing.assert_array_equal(direct_model.features("increment", v_c, s), [0.6, 0.7, 0.4, 0.5])
    lr = jnp.asarray(1e-2)
    ours, ref = direct_model.adam(lr), optax.adam(lr)
    # a pytree of the network's shapes
    p = {"W1": jnp.ones((16, 4)), "b1": jnp.ones(16), "W2": jnp.ones((3, 16)), "b2": jnp.ones(3)}
    so, sr = ours.init(p), ref.init(p)
    rng = np.random.default_rng(5)
    for _ in range(20):
        g = {k: jnp.asarray(rng.normal(size=v.shape)) for k, v in p.items()}
        uo, so = ours.update(g, so, p)
        ur, sr = ref.update(g, sr, p)
        for k in p:
            assert uo[k].shape == p[k].shape
            np.testing.assert_allclose(uo[k], ur[k], rtol=2e-14)


def test_the_centre_of_mass_is_tracked_where_asked():
    """`tracked_point = "centre_of_mass"`: e_p and e_tr are of C = A + a (cos θ, sin θ) (Eq. 13),
    the exact J is of C's pose, and with a = 0 the run is the axle's, bit for bit."""
    sets = ("sim.duration=5", "network.warmup=200", "adaptation.jacobian=exact")
    pb = problem("table1", *sets, "controller.tracked_point=centre_of_mass")
    log = run_log(pb, (jacobians.Analytic(),)).log
    s, q_r, a = np.asarray(log["s"]), np.asarray(log["q_r"]), float(pb.platform.robot.a)
    assert a == 0.05
    p = s[:, :2] + a * np.stack([np.cos(s[:, 2]), np.sin(s[:, 2])], 1)
    np.testing.assert_allclose(log["p"], p, rtol=1e-14)
    np.testing.assert_allclose(log["e_tr"], np.hypot(*(p - q_r[:, :2]).T), rtol=1e-12)
    np.testing.assert_allclose(metrics.e_tr(log), log["e_tr"], rtol=1e-12)
    # the analytic J at C: Eq. 13's S_C in place of S_A, one period's first-order response
    th = s[3, 2]
    Sc = np.array([[np.cos(th), -a * np.sin(th)], [np.sin(th), a * np.cos(th)], [0, 1]])
    kp, M = np.asarray(pb.platform.loop.kp), np.asarray(robot.M_bar_diag(pb.platform.robot))
    np.testing.assert_allclose(log["J_analytic"][3], 0.05 * Sc * (0.05 / M * kp), rtol=1e-12)
    # the network learns C's pose change in the robot frame, per second
    s0, s1, Ts = jnp.asarray(s[3]), jnp.asarray(s[4]), jnp.asarray(0.05)
    dC = np.asarray(pb.tracked(s1[:3]) - pb.tracked(s0[:3]))
    c, sn = np.cos(s[3, 2]), np.sin(s[3, 2])
    np.testing.assert_allclose(direct_model.target("increment", s0, s1, Ts, pb.tracked),
                               np.array([[c, sn, 0], [-sn, c, 0], [0, 0, 1]]) @ dC / 0.05,
                               rtol=1e-12)  # fmt: skip
    axle, zero = (run_log(problem("table1", *sets, *x)).log["s"] for x in (
        ["robot.com_offset=0.0"],
        ["robot.com_offset=0.0", "controller.tracked_point=centre_of_mass"]))  # fmt: skip
    np.testing.assert_array_equal(zero, axle)


def test_a_tanh_output_is_eq53s_bounded_output():
    """`[network] output = "tanh"`: q̂ = tanh(W₂ tanh(W₁ x + b₁) + b₂), the linear one's tanh."""
    key, x = jax.random.key(3), jnp.asarray([40.0, -30.0, 20.0, 10.0])
    lin = direct_model.init(key, "increment", 16, jnp.float64)
    bounded = direct_model.init(key, "increment", 16, jnp.float64, "tanh")
    np.testing.assert_allclose(
        direct_model.forward(bounded, x), np.tanh(direct_model.forward(lin, x)), rtol=1e-14
    )
    log = run_log(problem("table1", "sim.duration=5", "network.warmup=200",
                          "network.output=tanh")).log  # fmt: skip
    assert np.all(np.isfinite(np.asarray(log["s"])))


def test_the_square_runs_counter_clockwise():
    """The square's corners turn left (ω_r ≥ 0 everywhere) and its signed area by the shoelace
    formula is +((ℓ + 2ρ)² − (4 − π) ρ²): counter-clockwise, as the reference's docstring says."""
    pb = problem("square", "reference.side=2.0", "reference.corner_radius=0.5")
    lap = 4 * (2.0 + 0.5 * np.pi * 0.5) / float(pb.ref.speed)
    t = jnp.linspace(0.0, lap, 2001)[:-1]
    q, v, w = jax.vmap(lambda tt: evaluate(tt, pb.ref))(t)
    x, y = np.asarray(q[:, 0]), np.asarray(q[:, 1])
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    side = 2.0 + 2 * 0.5
    expected = side**2 - (4 - np.pi) * 0.5**2  # a square of side ℓ + 2ρ with rounded corners
    np.testing.assert_allclose(area, expected, rtol=1e-3)
    assert np.all(np.asarray(w) >= -1e-12) and np.max(np.asarray(w)) > 0
