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


def test_metrics_only_mode_equals_log_metrics():
    """The in-scan sums equal the host's metrics of the log, and both report the gains after
    the last period, K(N), on an adaptive run where K(N) ≠ K(N−1)."""
    pb = problem(
        "table1", "sim.duration=20", "network.warmup=500", "adaptation.eta=[9.0, 9.0, 9.0]"
    )
    full = run_log(pb)
    short = run_metrics(pb)
    assert short.log == {}
    m = metrics.summary(full.log, full.final.K)
    for k in ["mse", "rmse", "max_error", "smc_u", "smc_w", "smc_u_measured", "smc_w_measured"]:
        np.testing.assert_allclose(float(getattr(short.metrics, k)), m[k], rtol=1e-12)
    np.testing.assert_allclose(short.final.K, m["final_gains"], rtol=1e-12)
    assert np.any(np.asarray(full.log["K"][-1]) != np.asarray(short.final.K))


def test_torque_limit_is_respected():
    pb = problem("sinusoid", "sim.duration=5", "robot.torque_limit=0.3")
    tau = np.asarray(run_log(pb).log["tau"])
    assert np.max(np.abs(tau)) <= 0.3 + 1e-15
    assert np.mean(np.isclose(np.abs(tau), 0.3)) > 0.05  # it binds
