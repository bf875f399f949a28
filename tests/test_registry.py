"""The key registry: every traced key can be swept (and changes the run), every continuous one
tuned, and docs/CONFIG.md is the page `wmrjax keys` prints."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CONFIGS, ROOT

from wmrjax import config as C
from wmrjax.config import keys_markdown
from wmrjax.studies import sweep

SHORT = ("sim.duration=3.0", "network.warmup=100")
BASES = {  # each traced key is swept on the first base where it has an effect
    "table1": (
        *SHORT,
        "sim.velocity_noise=[0.01, 0.01]",
        "disturbance.start=1.0",
        "disturbance.end=2.0",
        "disturbance.torque=[2.0, 0.2]",
    ),
    "disturbance": (
        *SHORT,
        "controller.type=dynamic_nn",
        "adaptation.enabled=false",
        "disturbance.start=1.0",
        "disturbance.end=2.0",
    ),
    "circle": (
        *SHORT,
        "change.at=1.0",
        "change.mass_scale=1.2",
        "robot.torque_limit=3.0",
        "change.wheel_torque_scale=[0.9, 1.0]",
    ),  # fmt: skip
    "table1_pioneer3dx": (*SHORT, "platform.wheel_accel=[2.0, 8.0]"),  # inf: no leaf
    "square": ("sim.duration=12.0", "reference.side=1.0", "reference.corner_radius=0.3"),
    "linear": SHORT,
    "figure8": (*SHORT, "adaptation.enabled=true", "adaptation.jacobian=nominal"),
    "sinusoid": (
        *SHORT,
        'platform.kind="pi"',
        "robot.torque_limit=3.0",
        "velocity_loop.integral=0.5",
        "robot.scrub=[0.3, 0.5]",
    ),  # fmt: skip
}
SPECIAL = {  # two values that make a difference where a ±25 % change need not
    "robot.torque_limit": (2.0, 3.0),
    "platform.u_max": (0.2, 0.3),  # the default is inf: none
    "platform.w_max": (0.5, 1.0),
    "platform.du_max": (0.2, 0.4),  # the default is inf: none
    "platform.dw_max": (0.5, 1.0),
    "platform.wheel_accel": ((0.5, 2.0), (1.0, 4.0)),
    "sim.control_delay": (0.0, 1.0),
    "change.at": (0.5, 1.5),
    "change.wheel_torque_scale": ((0.05, 1.0), (0.1, 1.0)),  # a limit that binds
    "network.seed": (0.0, 1.0),
    "velocity_loop.integral": (0.5, 2.0),
    "adaptation.gain_max": ((1.0, 120.0, 3.0), (100.0, 1000.0, 100.0)),
    "adaptation.gain_min": ((0.01, 0.01, 0.01), (1.0, 120.0, 3.0)),
}
# keys that select a variant, set a shape or the program, or are no part of a run
NOT_AXES = {
    "sim.control_period", "sim.substeps", "sim.duration", "sim.integrator", "sim.dtype",
    "reference.kind", "controller.type", "controller.law", "platform.kind", "adaptation.enabled",
    "adaptation.jacobian",
    "adaptation.nominal_of",  # where the nominal model comes from: a static choice
    "network.inputs", "network.hidden", "network.optimizer", "network.warmup",
    "network.excitation_hold", "dynamic_nn.network", "dynamic_nn.hidden",
    "dynamic_nn.model_error",  # sets nominal_mass/inertia's defaults; their leaves are axes
    "change.model_knows",  # a static choice: whether the nominal model sees the change
    # the project's readings against the paper's forms (docs/MODEL.md): static choices
    "controller.tracked_point", "network.output", "velocity_loop.coordinates",
    "platform.envelope",  # where a run is warned, no part of the run
    "metrics.transient",  # splits the metrics, not the run (a static count of samples)
    *(k for k in C.KEYS if k.startswith(("tune.", "plant."))),  # no part of a simulated run
}  # fmt: skip


def _two(name, v):
    if name in SPECIAL:
        return [np.asarray(x, float) for x in SPECIAL[name]]
    v = np.asarray(v, float)
    return [v, np.where(v == 0, v + 0.05, v * 1.25)]


@pytest.mark.slow
def test_every_traced_key_is_an_axis_that_changes_the_run(tmp_path):
    covered = set()
    for name, sets in BASES.items():
        cfg = C.load(CONFIGS / f"{name}.toml", list(sets))
        pb = C.to_problem(cfg)
        keys = [k for k in C.KEYS if k not in covered and C.traced(k, pb)[0]]
        if not keys:
            continue
        M = 2 * len(keys)
        axes, values = [], {}
        for i, k in enumerate(keys):
            base = np.asarray(C.leaf(pb, C.KEYS[k]["to"]), float)
            col = np.broadcast_to(base, (M, *base.shape)).copy()
            col[2 * i], col[2 * i + 1] = _two(k, base)
            axes.append(sweep.Axis(key=k, index=None, values=(), range=None, relative=False))
            values[k] = col
        sw = sweep.Sweep(
            source=name, base=cfg, axes=tuple(axes), mode="zip", chunk=M, error_bound=50.0,
            samples=M, method="lhs", seed=0, heatmap=None, profile=None, raw=dict(keys=keys),
        )  # fmt: skip
        t = sweep.run_sweep(sw, tmp_path / name, quiet=True, values=values)
        assert set(t["status"]) == {"ok"}, (name, t["status"])
        whole = ("mse", "rmse", "max_error", "smc_u", "smc_w", "smc_u_measured", "smc_w_measured")
        out = np.stack([t[m] for m in whole], 1)  # a part may be empty (NaN) in a short run
        for i, k in enumerate(keys):
            assert np.any(out[2 * i] != out[2 * i + 1]), f"{k} swept on {name} changed nothing"
        covered |= set(keys)
    assert covered | NOT_AXES == set(C.KEYS), sorted(set(C.KEYS) - covered - NOT_AXES)
    assert not covered & NOT_AXES


def test_every_continuous_traced_key_is_tunable():
    for k in C.KEYS:
        if k not in NOT_AXES and C.KEYS[k]["kind"] in ("float", "vec"):
            assert k in C.tunable(), k
            to, back, _ = C.transform(k)
            x = jnp.asarray(0.3)
            np.testing.assert_allclose(back(to(x)), x, rtol=1e-12)


def test_the_config_page_is_generated():
    page = (ROOT / "docs" / "CONFIG.md").read_text(encoding="utf-8")
    assert page == C.config_markdown(), "regenerate it: wmrjax keys > docs/CONFIG.md"


def test_every_key_lands_in_the_problem_of_some_variant():
    paths = {m["to"] for m in C.KEYS.values() if m["to"]}
    seen = set()
    for name, sets in BASES.items():
        pb = C.to_problem(C.load(CONFIGS / f"{name}.toml", list(sets)))
        seen |= {p for p in paths if C.leaf(pb, p) is not None}
    assert seen == paths, sorted(paths - seen)


def test_the_config_page_names_the_shipped_configs_that_set_another_protocol():
    """The control period's default (0.1 s) is not the Table 1 protocol's (0.05 s): the row
    says which shipped run configs set which value, read off the files."""
    row = next(r for r in keys_markdown().splitlines() if r.startswith("| `sim.control_period`"))
    assert "0.1; 0.05 in " in row and "table1" in row and "table1_pioneer3dx" in row
    assert "circle" not in row  # circle.toml sets the default
