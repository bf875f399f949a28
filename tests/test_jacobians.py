"""The Jacobian sources (Sec. 3.1–3.2) and the gradient of Eq. 37."""

import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import period_jit, problem, run_metrics

from wmrjax import direct_model, jacobians, rollout
from wmrjax.adaptation import gain_gradient
from wmrjax.controllers import T_e, tracking_error
from wmrjax.laws import Kanayama
from wmrjax.platform import period
from wmrjax.references import evaluate

RNG = np.random.default_rng(42)
exact_jit = eqx.filter_jit(jacobians.exact)  # compiled once, as `period_jit`


def random_case(pb, rng=RNG):
    s = jnp.asarray(
        [*rng.normal(size=2), rng.uniform(-3, 3), rng.uniform(0, 0.6), rng.uniform(-1.5, 1.5)]
    )
    v_c = s[3:] + jnp.asarray(rng.normal(size=2) * [0.2, 0.5])
    e_prev = jnp.asarray(rng.normal(size=2) * 0.05)
    return s, e_prev, v_c


def test_exact_matches_central_differences():
    pb = problem("table1", "robot.com_offset=0.08")
    assert float(pb.platform.loop.kd[0]) > 0
    for _ in range(8):
        s, e_prev, v_c = random_case(pb)
        t0 = jnp.asarray(RNG.uniform(0, 10))
        J, (s1, _, _) = exact_jit(pb.platform, s, (v_c, e_prev), v_c, t0, pb.Ts, pb.n, "rk4")
        h = 1e-6
        fd = np.stack(
            [
                (
                    period_jit(pb.platform, s, e_prev, v_c + h * d, t0, pb.Ts, pb.n)[0][:3]
                    - period_jit(pb.platform, s, e_prev, v_c - h * d, t0, pb.Ts, pb.n)[0][:3]
                )
                / (2 * h)
                for d in jnp.eye(2)
            ],
            axis=1,
        )
        # rtol 1e-6 of the matrix: FD round-off (eps·|x|/h ≈ 1e-10) swamps the tiny entries
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(J)))
        assert np.linalg.norm(J - fd) < 1e-6 * np.linalg.norm(J)
        s1_alone = period_jit(pb.platform, s, e_prev, v_c, t0, pb.Ts, pb.n)[0]
        np.testing.assert_array_equal(s1, s1_alone)


@pytest.mark.parametrize("inputs", ["increment", "command"])
def test_nn_jacobian_matches_central_differences_of_the_network(inputs):
    pb = problem("table1", f"network.inputs='{inputs}'")
    model = direct_model.init(jax.random.key(3), inputs, 16, jnp.float64)
    for _ in range(5):
        s, _, v_c = random_case(pb)
        J = direct_model.jacobian(model, inputs, v_c, s, pb.Ts)

        c, sn = np.cos(float(s[2])), np.sin(float(s[2]))
        robot_to_world = jnp.asarray([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])

        def q_hat(vc):  # the predicted pose at k+1 in the world frame, written out here
            if inputs == "increment":  # y: the pose change over T_s in the robot frame, / T_s
                y = model(jnp.concatenate([vc, s[3:]]))
                return s[:3] + robot_to_world @ (pb.Ts * y)
            return model(vc)  # the paper's: (u_c, ω_c) → the absolute pose

        h = 1e-6
        fd = np.stack(
            [(q_hat(v_c + h * d) - q_hat(v_c - h * d)) / (2 * h) for d in jnp.eye(2)], axis=1
        )
        np.testing.assert_allclose(J, fd, rtol=1e-7, atol=1e-12)


@eqx.filter_jit
def _eq37_both_ways(pb, s, e_prev, t, K, Jn):
    """(Eq. 37 with J exact, autodiff of F; Eq. 37 with J = Jn, autodiff of its linear model)
    at one state, compiled once for the five cases."""
    gamma = pb.gains.law.gamma
    q_r, v_r, w_r = evaluate(t, pb.ref)
    q_r1, _, _ = evaluate(t + pb.Ts, pb.ref)
    e_p = tracking_error(s[:3], q_r)

    def next_pose(K):
        v_c = Kanayama().command(e_p, v_r, w_r, K)
        return period(pb.platform, s, e_prev, v_c, t, pb.Ts, pb.n)[0][:3]

    q1 = next_pose(K)

    def F(K):
        e = tracking_error(next_pose(K), q_r1)
        e = T_e(q1[2]) @ T_e(next_pose(K)[2]).T @ e  # hold T_e at its value
        return 0.5 * jnp.sum(gamma * e**2)

    v_c = Kanayama().command(e_p, v_r, w_r, K)
    J, _ = jacobians.exact(pb.platform, s, (v_c, e_prev), v_c, t, pb.Ts, pb.n, "rk4")
    e1 = tracking_error(q1, q_r1)
    B = Kanayama().dvc_dK(e_p, v_r, w_r, K)
    with_exact_J = gain_gradient(e1, q1[2], J, B, gamma), jax.grad(F)(K)

    # the same identity for any J, through the one-period linear model q1 + J Δv_c
    def F_lin(Kp):
        q = q1 + Jn @ (Kanayama().command(e_p, v_r, w_r, Kp) - v_c)
        e = T_e(q1[2]) @ (q_r1 - q)
        return 0.5 * jnp.sum(gamma * e**2)

    return with_exact_J, (gain_gradient(e1, q1[2], Jn, B, gamma), jax.grad(F_lin)(K))


def test_eq37_equals_autodiff_of_F_through_the_period():
    """With J exact and T_e held (as Eq. 32 does), Eq. 37 is the exact gradient of F(k+1)."""
    pb = problem("table1")
    for _ in range(5):
        s, e_prev, _ = random_case(pb)
        t = jnp.asarray(RNG.uniform(0, 20))
        K = jnp.asarray(RNG.uniform([0.5, 20, 1], [3, 150, 6]))
        Jn = jnp.asarray(RNG.normal(size=(3, 2)))
        for eq37, autodiff in _eq37_both_ways(pb, s, e_prev, t, K, Jn):
            np.testing.assert_allclose(eq37, autodiff, rtol=1e-9, atol=1e-14)


def ratio_theory(Ts, tau):
    """Eq. 52 over one period against a first-order velocity loop:
    (T_s²/τ) / (T_s − τ(1 − e^{−T_s/τ}))."""
    return (Ts**2 / tau) / (Ts - tau * (1 - np.exp(-Ts / tau)))


@eqx.filter_jit
def _one_case(pb, s, v_c, e_p, e_p1):
    e_prev = v_c - s[3:]  # no derivative kick (K_D = 0 here anyway)
    Je, (s1, _, _) = jacobians.exact(pb.platform, s, (v_c, e_prev), v_c, 0.0, pb.Ts, pb.n, "rk4")
    Ja = jacobians.analytic(pb.platform, s[2], pb.Ts)
    v_r, w_r = jnp.asarray(0.3, s.dtype), jnp.asarray(0.0, s.dtype)
    args = (Kanayama().dvc_dK(e_p, v_r, w_r, pb.gains.K0), pb.gains.law.gamma)
    return (Je, Ja, gain_gradient(e_p1, s1[2], Je, *args), gain_gradient(e_p1, s1[2], Ja, *args))


def gradients(pb, n_cases=50):
    rng = np.random.default_rng(7)
    out = []
    for _ in range(n_cases):
        s, _, v_c = random_case(pb, rng)
        e_p, e_p1 = jnp.asarray(rng.normal(size=3) * 0.1), jnp.asarray(rng.normal(size=3) * 0.1)
        out.append(_one_case(pb, s, v_c, e_p, e_p1))
    return out


def stats(cases):
    cos = [float(ge @ ga / (jnp.linalg.norm(ge) * jnp.linalg.norm(ga))) for _, _, ge, ga in cases]
    ratio = np.median([np.asarray(ga / ge) for *_, ge, ga in cases], axis=0)
    same = np.mean([np.sign(ga) == np.sign(ge) for *_, ge, ga in cases], axis=0)
    J_ratio = np.array([float(Ja[2, 1] / Je[2, 1]) for Je, Ja, _, _ in cases])
    return np.median(cos), np.min(cos), ratio, same, J_ratio


def test_analytic_against_exact_where_eq52_holds_and_where_it_breaks():
    """Eq. 52 read over one period multiplies ∫S dt by ∫M̄⁻¹ dt where the exact sensitivity
    integrates their product.  Measured over 50 random states and errors each (float64, seed 7):
    - its regime (a = 0, K_D = 0, T_s = 0.01 s ≪ τ = 1 s): median gradient cosine 0.9998, but
      twice the size (median ratio 1.99, 2.01, 2.01; theory 2.0067); same update sign for K_y
      and K_θ always, for K_x in 92 % (K_x's gradient is a near-cancelling sum);
    - the Table 1 platform (T_s/τ = 0.5, a ≠ 0, K_D ≠ 0): median cosine 0.998, ~2.25× too big,
      same sign 80 / 98 / 98 %;
    - T_s/τ = 5: J is 6× too big (theory 6.1) and K_y's and K_θ's updates take the exact sign
      in only 62 % of the cases.
    """
    slow = [
        "robot.com_offset=0.0",
        "velocity_loop.kd=[0.0, 0.0]",
        "sim.control_period=0.01",
        "sim.duration=1.0",
        "velocity_loop.kp=[14.0, 0.4]",
    ]  # τ = m/k_p = I_c/k_pω = 1 s
    cos, _, ratio, same, J_ratio = stats(gradients(problem("table1", *slow)))
    assert cos > 0.999 and np.all(same[1:] == 1.0) and same[0] >= 0.85
    np.testing.assert_allclose(ratio, 2.0, rtol=0.02)
    np.testing.assert_allclose(J_ratio, ratio_theory(0.01, 1.0), rtol=0.01)

    cos, _, ratio, same, J_ratio = stats(gradients(problem("table1")))
    assert cos > 0.99 and np.all(same[1:] >= 0.95)
    assert np.all((1.8 < ratio) & (ratio < 2.8)) and np.all((1.8 < J_ratio) & (J_ratio < 2.8))

    fast = ["sim.control_period=0.5", "sim.duration=5.0", "velocity_loop.kd=[0.0, 0.0]"]
    tau_w = (0.4 + 14 * 0.05**2) / 4.4
    cos, cos_min, ratio, same, J_ratio = stats(gradients(problem("table1", *fast)))
    assert np.all(J_ratio > 4.0)
    np.testing.assert_allclose(np.median(J_ratio), ratio_theory(0.5, tau_w), rtol=0.1)
    assert np.all(same[1:] < 0.8)  # the agreement breaks down


def held_out_errors(pb):
    pred, jac = _held_out_relative_errors(pb)
    return np.median(pred), np.median(jac)


@eqx.filter_jit
def _held_out_relative_errors(pb):
    carry = rollout.init(pb)
    net = pb.gains.source
    model = eqx.combine(carry.sources[0].params, net.static(pb.s0.dtype))
    d = direct_model.excitation_samples(pb, net, jax.random.key(99), 500)
    d = jax.tree.map(lambda x: x[100::2], d)
    y = jax.vmap(lambda s, s1: direct_model.target("increment", s, s1, pb.Ts))(d["s"], d["s_next"])
    yh = jax.vmap(lambda v, s: model(direct_model.features("increment", v, s)))(d["v_c"], d["s"])
    Jn = jax.vmap(lambda v, s: direct_model.jacobian(model, "increment", v, s, pb.Ts))(
        d["v_c"], d["s"]
    )
    Jx = jax.vmap(
        lambda v, s: jacobians.exact(pb.platform, s, (v, 0 * v), v, 0.0, pb.Ts, pb.n, "rk4")[0]
    )(d["v_c"], d["s"])
    pred = jnp.linalg.norm(yh - y, axis=1) / jnp.linalg.norm(y, axis=1)
    jac = jnp.linalg.norm(Jn - Jx, axis=(1, 2)) / jnp.linalg.norm(Jx, axis=(1, 2))
    return pred, jac


@pytest.mark.slow
def test_network_after_warmup_predicts_held_out_periods():
    """Held out: another excitation sequence (seed 99) than the warm-up's.  Measured with the
    table1 config, network seeds 0–4: prediction 2.7, 3.3, 3.1, 3.4, 3.5 %; Jacobian 6.0, 8.8,
    7.4, 8.9, 7.1 % (median relative errors)."""
    pred, jac = held_out_errors(problem("table1"))
    assert pred < 0.05
    assert jac < 0.10
    # and the warm-up is what does it: an untrained network is far off
    pred0, jac0 = held_out_errors(problem("table1", "network.warmup=0"))
    assert pred0 > 0.5 and jac0 > 0.5


def test_recorded_sources_are_those_defined_for_the_platform():
    """Eq. 52 and the nominal model need the PD loop (or the velocity-input model): under the
    dynamic-level controller only exact and nn are recorded (and compared), with the PD
    platform all four."""
    from helpers import cfg

    from wmrjax.studies.run import recorded

    dyn = cfg("disturbance", "controller.type=dynamic_nn", "adaptation.enabled=false")
    assert [s.name for s in recorded(dyn)] == ["exact", "nn"]
    assert [s.name for s in recorded(cfg("table1"))] == ["exact", "nominal", "analytic", "nn"]


@pytest.mark.slow
def test_the_warm_up_has_its_own_clock_and_no_disturbance():
    """Issue 12, item 5: a disturbance window over the whole run (from t = 0, forever) reaches
    the tracking run but not the network's warm-up, which runs before t = 0."""
    sets = ("sim.duration=2", "network.warmup=300")
    base = problem("table1", *sets)
    hit = problem(
        "table1", *sets, "disturbance.start=0.0", "disturbance.end=inf",
        "disturbance.torque=[20.0, 2.0]",
    )  # fmt: skip
    key = jax.random.key(5)
    a = direct_model.excitation_samples(base, base.gains.source, key, 300)
    b = direct_model.excitation_samples(hit, hit.gains.source, key, 300)
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))
    assert float(run_metrics(hit).metrics.mse) != float(run_metrics(base).metrics.mse)


def _J_logs(name, *sets):
    from helpers import cfg

    from wmrjax.studies.run import simulate

    sets = ("sim.duration=10", "network.warmup=200", *sets)
    log = simulate(cfg(name, *sets), record_jacobians=True)["log"]
    return log["J_exact"], log["J_nominal"]


def _J_rel(name, *sets):
    Je, Jn = _J_logs(name, *sets)
    return np.linalg.norm(Je - Jn, axis=(1, 2)) / np.linalg.norm(Je, axis=(1, 2))


@pytest.mark.slow
def test_the_nominal_source_is_the_oracle_when_its_model_is_exact():
    """With no model error, no noise and no disturbance, autodiff through the nominal model is
    the exact Jacobian: to rounding on the velocity-input model (no internal state), and within
    2.4e-4 after the first period on the PD stand-in, whose loop memory the source rebuilds from
    the last command and the measured sample (0.8 % in the first period, from rest)."""
    assert np.max(_J_rel("table1_pioneer3dx", "adaptation.nominal_error=0.0")) < 1e-12
    ramped = ("platform.du_max=0.3", "platform.dw_max=1.0")  # it tracks the firmware's setpoint
    Je, Jn = _J_logs("table1_pioneer3dx", "adaptation.nominal_error=0.0", *ramped)
    assert np.max(np.abs(Je - Jn)) <= 1e-12 * np.max(np.abs(Je)) and np.any(Je == 0.0)
    rel = _J_rel("table1", "adaptation.nominal_error=0.0")
    assert np.max(rel[1:]) < 1e-3 and rel[0] < 0.02


@pytest.mark.slow
def test_the_nominal_source_carries_its_stated_model_error():
    """30 % light (the default): the nominal model answers a command faster, so its Jacobian is
    larger than the oracle's in every period (measured: 1.34× on the PD stand-in, 1.39× on the
    Pioneer), off by tens of percent."""
    for name in ("table1", "table1_pioneer3dx"):
        Je, Jn = _J_logs(name)
        ratio = np.linalg.norm(Jn, axis=(1, 2)) / np.linalg.norm(Je, axis=(1, 2))
        assert np.all(ratio > 1.2) and np.all(ratio < 1.6), (name, ratio.min(), ratio.max())
    assert 0.1 < np.median(_J_rel("table1")) < 1.0


def test_a_held_nominal_model_stays_at_the_configs_robot_when_a_sweep_varies_it():
    """`nominal_of = "config"`: a sweep member with a heavier robot keeps the config's model
    (robustness' draws); by default the model follows each member's robot, as a run of that
    robot alone does.  At the config's own robot the two are the same run."""
    sets = ("sim.duration=2", "adaptation.jacobian=nominal")
    follows = problem("table1", *sets)
    held = problem("table1", *sets, "adaptation.nominal_of=config")
    m = jnp.asarray([14.0, 20.0])  # the config's mass, and one 43 % heavier
    mse = [
        np.asarray(rollout.sweep_over(pb, lambda p: p.platform.robot.m, m, log=False).metrics.mse)
        for pb in (follows, held)
    ]
    heavy = float(run_metrics(problem("table1", *sets, "robot.mass=20.0")).metrics.mse)
    assert mse[0][0] == mse[1][0]
    np.testing.assert_allclose(mse[0][1], heavy, rtol=1e-9)
    assert abs(mse[1][1] - heavy) > 1e-6 * heavy  # its model did not learn the new mass


@pytest.mark.slow
def test_the_comparison_runs_every_seed_and_says_which_one_the_figure_shows(tmp_path):
    from helpers import cfg

    from wmrjax.studies import jacobians as study
    from wmrjax.studies.run import simulate

    c = cfg("table1", "sim.duration=5.0", "network.warmup=300", "network.seed=3")
    res = study.run(c, tmp_path, seeds=3)
    assert res.seeds == [3, 4, 5]
    per = json.loads((tmp_path / "jacobians.json").read_text())["per_seed"]
    nn = [per[str(s)]["nn"]["rel_frobenius_median"] for s in res.seeds]
    assert len(set(nn)) == 3  # the network's seed matters, so one seed would not do
    m = res.stats["nn"]["rel_frobenius_median"]
    assert (m["min"], m["median"], m["max"]) == (min(nn), sorted(nn)[1], max(nn))
    assert f"network seed 3, rank {study.rank(nn[0], nn)} of 3" in res.shown
    assert study.rank(0.3, [0.3, 0.1, 0.3, 0.2]) == 3 and study.rank(0.1, [0.3, 0.1, 0.2]) == 1
    # the vmapped seed is the seed run alone
    alone = study.compare(simulate(c, record_jacobians=True)["log"], c.adaptation.gamma)
    for name, stats in alone.items():
        for k, v in stats.items():
            if not isinstance(v, dict):
                assert per["3"][name][k] == pytest.approx(v, rel=1e-9, abs=1e-12), (name, k)
    assert "median (min … max) over network seeds 3–5" in study.report(res)
