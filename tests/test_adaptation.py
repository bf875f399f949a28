"""Gain adaptation (Eq. 38–40): the optax update, bounds, η = 0, and what it buys."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import problem, run_log, run_metrics

from wmrjax import direct_model
from wmrjax.adaptation import Adaptation, optimizer, update
from wmrjax.jacobians import Analytic, Exact


def test_update_is_eq38_40_with_momentum():
    ad = Adaptation(
        gamma=jnp.ones(3),
        eta=jnp.array([0.9, 0.5, 0.1]),
        beta=jnp.array([0.1, 0.3, 0.0]),
        K_min=jnp.full(3, -1e9),
        K_max=jnp.full(3, 1e9),
    )
    K = jnp.array([1.0, 120.0, 3.0])
    state = optimizer(ad).init(K)
    rng = np.random.default_rng(0)
    dK_prev, K_ref = np.zeros(3), np.asarray(K)
    for _ in range(5):
        g = rng.normal(size=3)
        K, state = update(K, jnp.asarray(g), state, ad)
        dK = -np.asarray(ad.eta) * g + np.asarray(ad.beta) * dK_prev
        K_ref, dK_prev = K_ref + dK, dK
        np.testing.assert_allclose(K, K_ref, rtol=1e-14)


def test_gains_never_leave_their_bounds():
    pb = problem(
        "table1",
        "sim.duration=20",
        "adaptation.eta=[9000.0, 9000.0, 9000.0]",
        "adaptation.gain_min=[0.5, 100.0, 2.0]",
        "adaptation.gain_max=[2.0, 130.0, 6.0]",
        "adaptation.jacobian='exact'",
    )
    K = np.asarray(run_log(pb).log["K"])
    assert np.all(K >= [0.5, 100.0, 2.0]) and np.all(K <= [2.0, 130.0, 6.0])
    assert np.any(np.isclose(K, [0.5, 100, 2])) and np.any(np.isclose(K, [2.0, 130.0, 6.0]))


@pytest.mark.slow
@pytest.mark.parametrize("source", ["exact", "analytic", "nn"])
def test_eta_zero_equals_fixed_gains_bit_for_bit(source):
    sets = ["sim.duration=10", "network.warmup=200"]
    fixed = run_log(problem("table1", *sets, "adaptation.enabled=false")).log
    zero = run_log(
        problem(
            "table1", *sets, f"adaptation.jacobian='{source}'", "adaptation.eta=[0.0, 0.0, 0.0]"
        )
    ).log
    for k in ["s", "v_c", "tau", "K", "e_p"]:
        np.testing.assert_array_equal(np.asarray(zero[k]), np.asarray(fixed[k]))
    assert np.any(np.asarray(zero["grad"]) != 0)  # the gradient was there; η = 0 dropped it


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sinusoid", "circle", "figure8"])
@pytest.mark.parametrize("source", ["exact", "nn"])
def test_adaptation_beats_poor_fixed_gains(name, source):
    """From weak gains K = (0.2, 5, 0.5): the paper's η = 0.9 already lowers the MSE, and η = 9
    lowers it by more than 20 %."""
    sets = ["controller.gains=[0.2, 5.0, 0.5]", "sim.duration=40"]
    fixed = float(run_metrics(problem(name, *sets)).metrics.mse)
    for eta, bound in [(0.9, 0.99), (9.0, 0.8)]:
        pb = problem(
            name,
            *sets,
            "adaptation.enabled=true",
            f"adaptation.jacobian='{source}'",
            f"adaptation.eta=[{eta}, {eta}, {eta}]",
        )
        out = run_metrics(pb)
        assert float(out.metrics.mse) < bound * fixed, (eta, fixed, out.metrics.mse)
        assert not np.allclose(out.final.K, [0.2, 5.0, 0.5])


@pytest.mark.slow
def test_paper_inputs_network_runs_and_is_recorded():
    pb = problem("table1", "sim.duration=5", "network.inputs='command'", "network.warmup=500")
    log = run_log(pb, (Exact(), Analytic())).log
    assert np.asarray(log["J_nn"]).shape == (100, 3, 2)
    assert np.all(np.isfinite(np.asarray(log["J_nn"])))
    assert np.asarray(log["J_exact"]).shape == np.asarray(log["J_analytic"]).shape == (100, 3, 2)
    np.testing.assert_array_equal(log["J_nn"], log["J"])  # the gains' own source, not a copy
    assert pb.gains.source.inputs == "command"
    # the paper's reading, by hand: inputs (u_c, ω_c), target the absolute pose at k+1, J the
    # network's input Jacobian itself (no rotation, no T_s)
    s, s1, v_c = (
        jnp.asarray([1.0, 2.0, 0.3, 0.2, 0.1]),
        jnp.asarray([1.1, 2.0, 0.4, 0, 0]),
        jnp.ones(2),
    )
    np.testing.assert_array_equal(direct_model.features("command", v_c, s), v_c)
    np.testing.assert_array_equal(direct_model.target("command", s, s1, pb.Ts), s1[:3])
    model = direct_model.init(jax.random.key(0), "command", 8, jnp.float64)
    np.testing.assert_allclose(
        direct_model.jacobian(model, "command", v_c, s, pb.Ts), jax.jacfwd(model)(v_c), rtol=1e-15
    )
