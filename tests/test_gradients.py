"""Finite gradients through every path: the gradient of a rollout's loss
with respect to every tunable key that lands in the Problem, for every controller type and
Jacobian source, from the robot at rest, exactly on its reference, where |e| = 0 and the
network's input features are 0 (Adam's √ν had an infinite derivative there)."""

import json
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CONFIGS, problem

from wmrjax import config as C
from wmrjax import rollout
from wmrjax.cli import main
from wmrjax.studies import tune

SHORT = ("sim.duration=1.0", "network.warmup=5", "sim.initial_velocity=[0.0, 0.0]")
AT_REST_ON_PATH = ("sim.initial_pose=[0.0, 0.0, 0.0]",)  # the sinusoid's start: e_p(0) = 0
VARIANTS = {
    "fixed gains": ("adaptation.enabled=false",),
    "adaptive, exact J": ("adaptation.jacobian=exact",),
    "adaptive, analytic J": ("adaptation.jacobian=analytic",),
    "adaptive, NN J (adam)": (),
    "adaptive, NN J (sgd)": ("network.optimizer=sgd",),
    "adaptive, NN J, noise and delay": (
        "sim.velocity_noise=[0.01, 0.01]",
        "sim.control_delay=1",
        "disturbance.end=0.5",
        "disturbance.torque=[1.0, 0.1]",
    ),
    "velocity-input platform, NN J": ('platform.kind="velocity_input"',),
    "velocity-input platform, analytic J": (
        'platform.kind="velocity_input"',
        "adaptation.jacobian=analytic",
    ),
    "dynamic-level NN": ("controller.type=dynamic_nn", "adaptation.enabled=false"),
    "computed torque (network off)": (
        "controller.type=dynamic_nn",
        "adaptation.enabled=false",
        "dynamic_nn.network=false",
    ),
}


def _loss(values, pb):
    m = rollout.run(tune.with_values(pb, values), log=False).metrics
    return m.mse + (m.smc_u + m.smc_w + m.smoothness) / pb.N


@eqx.filter_jit
def _grad(values, pb):
    return jax.value_and_grad(_loss)(values, pb)


# the default run keeps the network's Adam at rest on the path; `-m slow` runs every variant
DEFAULT = ("adaptive, NN J (adam)",)


@pytest.mark.parametrize("start", ["at rest on the path", "offset"])
@pytest.mark.parametrize(
    "variant", [v if v in DEFAULT else pytest.param(v, marks=pytest.mark.slow) for v in VARIANTS]
)
def test_gradient_of_every_tunable_key_is_finite(variant, start):
    sets = (*SHORT, *VARIANTS[variant], *(AT_REST_ON_PATH if start != "offset" else ()))
    pb = problem("table1", *sets)
    names = [k for k in C.tunable() if C.traced(k, pb)[0]]
    assert len(names) >= 12, names  # the variant's own keys are among them
    values = {k: C.leaf(pb, C.KEYS[k]["to"]) for k in names}
    loss, g = _grad(values, pb)
    assert np.isfinite(float(loss))
    bad = [k for k in names if not bool(jnp.all(jnp.isfinite(g[k])))]
    assert not bad, f"non-finite gradient of {bad}"
    assert any(float(jnp.max(jnp.abs(g[k]))) > 0 for k in names)


@pytest.mark.parametrize(
    "bad, why, at",
    [
        ("robot.mass=1e-4", "non-finite loss", 0),  # a robot of 0.1 g diverges at once
        ("tune.learning_rate=1e6", "non-finite value of controller.gains", 0),  # exp(1e6) = inf
    ],
)
@pytest.mark.slow
def test_tune_stops_at_a_non_finite_loss_and_keeps_the_last_finite_step(
    bad, why, at, tmp_path, capsys
):
    """A loss that is NaN from step 0, or a step whose log-space value maps to inf: tuning
    stops there, keeps the last finite values, labels them and exits 3."""
    argv = ["tune", str(CONFIGS / "tune.toml"), "--out", str(tmp_path / "t")]
    for s in (bad, "tune.steps=3", "sim.duration=2.0", 'tune.params=["controller.gains"]'):
        argv += ["--set", s]
    assert main(argv) == 3
    out = capsys.readouterr().out
    assert f"stopped at step {at}: {why}" in out
    res = json.loads((tmp_path / "t" / "tune.json").read_text())
    assert res["status"] == "stopped" and res["tuned_after_steps"] == at
    assert all(math.isfinite(x) for x in res["tuned"]["controller.gains"])
    assert res["tuned"] == res["initial"]
