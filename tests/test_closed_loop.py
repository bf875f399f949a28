"""Closed-loop runs: exact tracking from zero error, convergence, the heading wrap, jit and vmap."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import problem, run_log, run_metrics, tree_allclose

from wmrjax import metrics
from wmrjax.references import evaluate
from wmrjax.rollout import run


def on_reference(name, *sets):
    """Start exactly on the reference with its velocity.  a = 0: with a ≠ 0 the P velocity loop
    needs a steady error to balance the a ω² and m a ω u terms of Eq. 25 on a curve."""
    pb = problem(name, "robot.com_offset=0.0", *sets)
    q_r, v_r, w_r = evaluate(jnp.asarray(0.0), pb.ref)
    return eqx.tree_at(lambda p: (p.q0, p.v0), pb, (q_r, jnp.stack([v_r, w_r])))


@pytest.mark.parametrize("name", ["linear", "circle"])
def test_zero_error_start_stays_on_reference(name):
    m = run_metrics(on_reference(name)).metrics
    assert float(m.max_error) < 1e-6


@pytest.mark.parametrize("name", ["linear", "circle"])
def test_backstepping_converges_from_offset(name):
    log = run_log(problem(name)).log
    e = metrics.e_tr(log)
    assert e[0] > 0.29
    assert e[-1] < 0.01 * e[0]


def test_circle_several_laps_across_heading_wrap():
    pb = problem("circle", "sim.duration=100")  # 100 s at 0.2 rad/s: 3.2 laps
    log = metrics.unwrap_log(run_log(pb).log)
    theta = log["s"][:, 2]
    assert theta[-1] > 3 * 2 * np.pi  # the robot's heading wound past ±π several times
    late = log["t"] > 20
    assert np.max(np.abs(log["e_p"][late, 2])) < 0.02  # wrapped heading error stays small
    assert np.max(np.abs(log["q_r"][late, 2] - theta[late])) < 0.02  # unwrapped log agrees
    assert np.max(metrics.e_tr(log)[late]) < 0.01


@pytest.mark.slow  # a minute or more of compiles: run with -m slow
def test_jit_equals_no_jit():
    """The jitted loop is the loop run op by op (eagerly: a second of it, warm-up included)."""
    pb = problem(
        "sinusoid",
        "sim.duration=1",
        "adaptation.enabled=true",
        "adaptation.jacobian='nn'",
        "network.warmup=5",
    )
    jitted = run_log(pb)
    with jax.disable_jit():
        eager = run(pb)
    tree_allclose(jitted, eager, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
def test_vmap_equals_loop():
    sets = [
        ("controller.gains=[1.0, 20.0, 3.0]", "reference.amplitude=1.0", "robot.mass=14.0"),
        ("controller.gains=[2.0, 40.0, 1.0]", "reference.amplitude=0.5", "robot.mass=9.0"),
        ("controller.gains=[0.5, 10.0, 5.0]", "reference.amplitude=1.5", "robot.mass=20.0"),
    ]
    pbs = [problem("sinusoid", "sim.duration=10", *s) for s in sets]
    batched = jax.tree.map(lambda *x: jnp.stack(x), *pbs)
    out = eqx.filter_jit(eqx.filter_vmap(lambda p: run(p)))(batched)
    for i, pb in enumerate(pbs):
        tree_allclose(jax.tree.map(lambda x: x[i], out), run_log(pb), rtol=1e-10, atol=1e-12)
    # the members differ, so the comparison is not of three copies
    assert len({round(float(v), 8) for v in out.metrics.mse}) == 3


@pytest.mark.slow
def test_metrics_only_mode_equals_log_metrics():
    """The in-scan sums equal the host's metrics of the log, and both report the gains after
    the last period, K(N), on an adaptive run where K(N) ≠ K(N−1)."""
    pb = problem(
        "table1", "sim.duration=20", "network.warmup=500", "adaptation.eta=[9.0, 9.0, 9.0]"
    )
    full = run_log(pb)
    short = run_metrics(pb)
    assert short.log == {}
    m = metrics.summary(full.log, full.final.K, pb.N_tr)
    parts = [f"{k}_{p}" for k in ("mse", "smc_u", "smc_w") for p in ("transient", "steady")]
    for k in ["mse", "rmse", "max_error", "smc_u", "smc_w", "smc_u_measured", "smc_w_measured",
              *parts]:  # fmt: skip
        np.testing.assert_allclose(float(getattr(short.metrics, k)), m[k], rtol=1e-12)
    # the parts split the whole: the first N_tr = 5 s / T_s samples, and the rest
    assert pb.N_tr == 100 and pb.N == 400
    np.testing.assert_allclose(100 * m["mse_transient"] + 300 * m["mse_steady"], 400 * m["mse"])
    np.testing.assert_allclose(m["smc_u_transient"] + m["smc_u_steady"], m["smc_u"])
    e = np.asarray(full.log["e_tr"])
    np.testing.assert_allclose(m["mse_transient"], np.mean(e[:100] ** 2), rtol=1e-12)
    np.testing.assert_allclose(short.final.K, m["final_gains"], rtol=1e-12)
    assert np.any(np.asarray(full.log["K"][-1]) != np.asarray(short.final.K))


@pytest.mark.slow
def test_a_part_without_samples_is_undefined():
    """T_tr = 0: no transient part; T_tr ≥ T: no steady part (NaN in the scan, None on the
    host)."""
    for T_tr, empty in (("0.0", "transient"), ("inf", "steady")):
        pb = problem("table1", "sim.duration=2", "network.warmup=100", f"metrics.transient={T_tr}")
        m = run_metrics(pb).metrics
        full = "steady" if empty == "transient" else "transient"
        assert np.isnan(float(getattr(m, f"mse_{empty}")))
        np.testing.assert_allclose(float(getattr(m, f"mse_{full}")), float(m.mse), rtol=1e-12)
        assert metrics.summary(run_log(pb).log, N_tr=pb.N_tr)[f"mse_{empty}"] is None


@eqx.filter_jit
def _ramped(pb, free, s, last, v):
    """One period of pb's platform from the setpoint `last` under v: (s_next, the setpoint it
    acted on, free's period under that setpoint, ∂pose/∂v)."""
    t0 = jnp.zeros((), s.dtype)

    def period(v):
        return pb.platform.period(pb.platform.init(None, s, last), s, v, t0, pb.Ts, pb.n)

    s1, (acted, _), _ = period(v)
    alone = free.platform.period(free.platform.init(None, s, last), s, acted, t0, pb.Ts, pb.n)
    return s1, acted, alone[0], jax.jacfwd(lambda v: period(v)[0][:3])(v)


@pytest.mark.parametrize("kind", ["velocity_input", pytest.param("pd", marks=pytest.mark.slow)])
def test_rate_limits_ramp_the_setpoint_the_platform_acts_on(kind):
    """[platform] du_max, dw_max: each period the setpoint moves from the last one toward the
    clipped command by at most (du_max, dω_max) T_s and is held: the same period as the
    unramped platform under that setpoint; within the ramp the command passes unchanged; the
    exact Jacobian differentiates through the ramp (a rate-limited component's column is
    zero)."""
    sets = (f'platform.kind="{kind}"', "platform.w_max=3.0")
    pb = problem("table1", *sets, "platform.du_max=0.5", "platform.dw_max=2.0")
    free = problem("table1", *sets)
    s = jnp.asarray([0.0, 0.0, 0.3, 0.2, 0.1])
    last, Ts = jnp.asarray([0.2, 0.1]), float(pb.Ts)
    big = jnp.asarray([0.9, -4.0])  # ω clipped to −3 first, then ramped
    s1, acted, alone, J = _ramped(pb, free, s, last, big)
    np.testing.assert_allclose(acted, [0.2 + 0.5 * Ts, 0.1 - 2.0 * Ts], rtol=1e-15)
    np.testing.assert_array_equal(s1, alone)
    assert np.all(np.asarray(J) == 0.0)
    near = last + jnp.asarray([0.4, -1.5]) * Ts  # within both ramps
    _, acted, _, J = _ramped(pb, free, s, last, near)
    np.testing.assert_array_equal(acted, near)
    assert np.all(np.abs(np.asarray(J)).sum(0) > 0)


@pytest.mark.slow
def test_command_limits_clip_what_the_platform_acts_on():
    """[platform] u_max, w_max: the platform acts on the clipped command (the same period as
    under clip(v_c)); the exact Jacobian differentiates through the clip (a saturated
    component's column is zero); SMC sums the controller's own, unclipped command."""
    for kind in ("pd", "velocity_input"):
        pb = problem("table1", f'platform.kind="{kind}"', "platform.u_max=0.4",
                     "platform.w_max=1.5")  # fmt: skip
        state = pb.platform.init(None, pb.s0, jnp.zeros(2))
        s = jnp.asarray([0.0, 0.0, 0.3, 0.2, 0.1])

        def pose(v, pb=pb, state=state, s=s):
            return pb.platform.period(state, s, v, jnp.asarray(0.0), pb.Ts, pb.n)[0]

        big, clipped = jnp.asarray([0.9, -4.0]), jnp.asarray([0.4, -1.5])
        np.testing.assert_array_equal(pose(big), pose(clipped))
        J = jax.jacfwd(lambda v, pose=pose: pose(v)[:3])
        assert np.all(np.asarray(J(big)) == 0.0)  # both components saturated
        inside = np.asarray(J(jnp.asarray([0.3, 1.0])))
        assert np.all(np.abs(inside).sum(0) > 0)  # neither is
    pb = problem("table1", "sim.duration=5", "network.warmup=100", "platform.w_max=0.5",
                 "adaptation.enabled=false")  # fmt: skip
    log = run_log(pb).log
    v_c = np.asarray(log["v_c"])
    assert np.abs(v_c[:, 1]).max() > 0.5  # the controller asks for more than the robot gives
    assert np.abs(np.asarray(log["s"])[:, 4]).max() <= 0.5 + 1e-9  # ω follows ≤ w_max here
    np.testing.assert_allclose(float(run_metrics(pb).metrics.smc_w), np.abs(v_c[:, 1]).sum())


def test_torque_limit_is_respected():
    pb = problem("sinusoid", "sim.duration=5", "robot.torque_limit=0.3")
    tau = np.asarray(run_log(pb).log["tau"])
    assert np.max(np.abs(tau)) <= 0.3 + 1e-15
    assert np.mean(np.isclose(np.abs(tau), 0.3)) > 0.05  # it binds
