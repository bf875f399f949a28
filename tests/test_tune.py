"""Differentiable tuning, the delay and noise models, and the robustness study."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CONFIGS, cfg, period_jit, run_log

from wmrjax.config import ConfigError, to_problem
from wmrjax.progress import Bar
from wmrjax.rollout import run
from wmrjax.studies import robustness, tune


@pytest.mark.slow
@pytest.mark.parametrize(
    "sets",
    [
        ["adaptation.enabled=false"],
        ["adaptation.jacobian=exact", "adaptation.eta=[90.0, 90.0, 90.0]"],
    ],
)
def test_rollout_gradient_matches_central_differences(sets):
    c = cfg("table1", "sim.duration=2.0", "network.warmup=0", *sets)
    pb = to_problem(c)
    refs, s0s = tune.members(c, (), ())
    theta = tune.initial_theta(c, ("controller.gains",))

    def L(th):
        return tune.loss_fn({"controller.gains": th}, pb, refs, s0s, c.tune, False)[0]

    g = jax.jit(jax.grad(L))(theta["controller.gains"])
    Lj = jax.jit(L)
    h = 1e-5
    fd = np.array(
        [
            (Lj(theta["controller.gains"] + h * e) - Lj(theta["controller.gains"] - h * e))
            / (2 * h)
            for e in jnp.eye(3)
        ]
    )
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-12)
    assert np.all(np.abs(fd) > 1e-8)  # every gain matters, so the check is not of zeros


@pytest.mark.slow  # a minute or more of compiles: run with -m slow
def test_checkpoint_gives_the_same_gradient():
    c = cfg("table1", "sim.duration=3.0", "network.warmup=50")
    pb = to_problem(c)
    refs, s0s = tune.members(c, (), ())
    theta = tune.initial_theta(c, ("controller.gains", "adaptation.gamma"))

    def grad(ck):
        return jax.jit(jax.grad(lambda th: tune.loss_fn(th, pb, refs, s0s, c.tune, ck)[0]))(theta)

    a, b = grad(False), grad(True)
    for k in theta:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-10, atol=1e-15)
    # the blocked, checkpointed scan runs the same periods (N = 60 = 7·8 + 4: a remainder too)
    plain = jax.jit(lambda p: run(p))(pb)
    blocked = jax.jit(lambda p: run(p, checkpoint=True))(pb)
    for x, y in zip(jax.tree.leaves(plain), jax.tree.leaves(blocked)):
        np.testing.assert_array_equal(x, y)


@pytest.mark.slow
def test_tuning_beats_poor_gains_on_held_out_references_and_poses():
    c = cfg("tune", "sim.duration=10.0", "tune.steps=15")
    bar = Bar()
    res = tune.tune(c, bar)
    assert bar.done == bar.total == 15 + 1 + 2 * 4  # steps, final loss, 4 sets before and after
    h = res["history"]
    assert h[-1]["loss"] < 0.5 * h[0]["loss"]
    assert res["train_members"] == 4  # two references × two initial poses
    assert all(v > 0 for v in res["tuned"]["controller.gains"])
    ev = res["evaluation"]
    sets = {g["role"]: g for g in ev["groups"]}
    assert list(sets) == ["training", "held-out poses", "held-out references", "held-out both"]
    assert ev["transient_periods"] == 100  # 5 s of 0.05 s periods
    # the training set is the one the loss was computed on
    assert sets["training"]["tuned"]["mse"] == pytest.approx(h[-1]["mse"], rel=1e-12)
    assert sets["training"]["initial"]["mse"] == pytest.approx(h[0]["mse"], rel=1e-12)
    # no held-out set shares a pose or a reference with training where it claims not to
    train_poses = {tuple(p) for p in sets["training"]["poses"]}
    assert not train_poses & {tuple(p) for p in sets["held-out poses"]["poses"]}
    assert not set(sets["training"]["references"]) & set(sets["held-out both"]["references"])
    for g in sets.values():
        assert g["members"] == 4
        assert g["tuned"]["mse"] < 0.7 * g["initial"]["mse"]
        for when in ("initial", "tuned"):  # the two parts make up the whole, weighted by periods
            m = g[when]
            whole = (100 * m["transient_mse"] + 100 * m["steady_mse"]) / 200
            assert m["mse"] == pytest.approx(whole, rel=1e-12)


def test_split_of_the_error_into_transient_and_steady():
    e = np.array([[3.0, 1.0, 1.0, 1.0], [1.0, 1.0, 2.0, 2.0]])
    s = tune.split(e, 1)
    assert s["transient_mse"] == pytest.approx((9 + 1) / 2)
    assert s["steady_mse"] == pytest.approx((1 + (1 + 4 + 4) / 3) / 2)
    assert s["mse"] == pytest.approx((12 / 4 + 10 / 4) / 2)
    assert tune.split(e, 4)["steady_mse"] is None
    assert tune.split(e, 0)["transient_mse"] is None


def test_tune_refuses_values_that_cannot_be_tuned_in_log_space():
    c = cfg("tune", "velocity_loop.kd=[0.0, 0.006]", "tune.params=['velocity_loop.kd']")
    with pytest.raises(Exception, match="must start positive"):
        tune.initial_theta(c, c.tune.params)


def test_one_period_delay_applies_the_previous_command():
    c = cfg("table1", "sim.duration=1.0", "adaptation.enabled=false", "sim.control_delay=1")
    pb = to_problem(c)
    log = run_log(pb).log
    s, sent = np.asarray(log["s"]), np.asarray(log["v_c"])  # the log holds the commands sent
    # period 0 sends the command made at 0 (nothing older exists), period 1 that one again
    np.testing.assert_array_equal(sent[1], sent[0])
    t = jnp.asarray(pb.Ts) * jnp.arange(3)
    s1, e1, _ = period_jit(pb.platform, s[0], sent[0] - s[0, 3:], sent[0], t[0], pb.Ts, pb.n)
    s2, e2, _ = period_jit(pb.platform, s1, e1, sent[0], t[1], pb.Ts, pb.n)
    s3, _, _ = period_jit(pb.platform, s2, e2, sent[2], t[2], pb.Ts, pb.n)
    # and what period 2 sent is what the controller made at sample 1, from s[1]
    from wmrjax.controllers import tracking_error
    from wmrjax.laws import Kanayama
    from wmrjax.references import evaluate

    q_r, v_r, w_r = evaluate(jnp.asarray(pb.Ts), pb.ref)
    made1 = Kanayama().command(tracking_error(s[1, :3], q_r), v_r, w_r, pb.gains.K0)
    np.testing.assert_allclose(sent[2], made1, rtol=1e-13)
    np.testing.assert_allclose(np.stack([s1, s2, s3]), s[1:4], rtol=1e-12, atol=1e-14)
    plain = np.asarray(
        run_log(to_problem(cfg("table1", "sim.duration=1.0", "adaptation.enabled=false"))).log["s"]
    )
    assert np.any(plain[2] != s[2])


def test_velocity_noise_enters_only_when_drawn():
    base = ["sim.duration=3.0", "adaptation.enabled=false"]
    quiet = run_log(to_problem(cfg("table1", *base))).log
    pb = to_problem(cfg("table1", *base, "sim.velocity_noise=[0.02, 0.02]"))
    zero = run_log(eqx.tree_at(lambda p: p.sensor.std, pb, pb.sensor.std * 0)).log
    np.testing.assert_array_equal(zero["s"], quiet["s"])  # σ = 0: no effect at all
    noisy = run_log(pb).log
    assert np.any(noisy["s"] != quiet["s"])


@pytest.mark.slow
def test_robustness_study_has_one_row_per_controller(tmp_path):
    (tmp_path / "table1.toml").write_text((CONFIGS / "table1.toml").read_text())
    for f in ("linear.toml",):
        (tmp_path / f).write_text((CONFIGS / f).read_text())
    text = (CONFIGS / "robustness.toml").read_text()
    text = text.replace(
        'set = ["sim.duration=30.0", "network.warmup=5000"]',
        'set = ["sim.duration=3.0", "network.warmup=100"]',
    )
    text = text.replace("samples = 600", "samples = 8").replace("tune_steps = 40", "tune_steps = 2")
    p = tmp_path / "robustness.toml"
    p.write_text(text)
    st = robustness.load(p)
    bar = Bar(total=robustness.pieces(st))  # tuning steps, the gain grid, each sweep chunk
    res = robustness.run_study(st, tmp_path / "out", bar=bar)
    assert bar.done == bar.total > 5
    assert list(res.summary) == list(robustness.CONTROLLERS)
    rows = [line for line in res.markdown.splitlines() if line.startswith("| ")][1:]
    assert len(rows) == len(robustness.CONTROLLERS) == 6
    # the nominal source's model is held at the nominal robot while the draws vary the robot
    assert robustness._controller_cfg(st, "adaptive (nominal J)").adaptation.nominal_of == "config"
    # 3 s runs, a 5 s transient: the whole run is transient and the steady part has no samples
    assert "The transient part is the first 5 s" in res.markdown
    for s in res.summary.values():
        for per in s["per_seed"]:
            assert per["median_common_steady"] is None
            assert per["median_common_transient"] == pytest.approx(per["median_common"], rel=1e-12)
    # the same draws for every controller
    t = res.tables
    for name in robustness.CONTROLLERS[1:]:
        np.testing.assert_array_equal(t[name]["robot.mass"], t["paper fixed gains"]["robot.mass"])
    assert (tmp_path / "out" / "robustness.png").stat().st_size > 10_000
    robustness.check_folder(st, tmp_path / "out")  # its own folder: resumed, not refused
    other = robustness.load(p, samples=4)
    with pytest.raises(ConfigError, match="holds a robustness study of other settings"):
        robustness.check_folder(other, tmp_path / "out")
    (tmp_path / "out" / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="holds 'notes.txt', which this study does not write"):
        robustness.check_folder(st, tmp_path / "out")
    (tmp_path / "out" / "notes.txt").unlink()
    csv = (tmp_path / "out" / "robustness.csv").read_text().splitlines()
    assert len(csv) == 1 + 6 * 8 * 5  # controllers × draws × network seeds
    # each draw under each network seed 0-4, and each statistic is its spread over the seeds
    seed = np.asarray(t["paper fixed gains"]["network.seed"])
    np.testing.assert_array_equal(seed, np.repeat(np.arange(5), 8))
    mass = np.asarray(t["paper fixed gains"]["robot.mass"]).reshape(5, 8)
    assert (mass == mass[0]).all()
    for s in res.summary.values():
        assert s["seeds"] == 5 and len(s["per_seed"]) == 5
        assert all(p["members"] == 8 for p in s["per_seed"])
        surv = [p["survive_no_delay"] for p in s["per_seed"]]
        if s["survive_no_delay"] is not None:
            assert s["survive_no_delay"]["min"] == min(surv)
            assert s["survive_no_delay"]["max"] == max(surv)


PI_FILE = """[platform]
kind = "pi"
[robot]
scrub = [0.5, 0.3]
torque_limit = 3.0
[velocity_loop]
integral = 1.0
"""


def _short_robustness(tmp_path):
    (tmp_path / "table1.toml").write_text((CONFIGS / "table1.toml").read_text())
    text = (CONFIGS / "robustness.toml").read_text()
    text = text.replace('set = ["sim.duration=30.0", "network.warmup=5000"]',
                        'set = ["sim.duration=3.0", "network.warmup=100"]')  # fmt: skip
    text = text.replace("samples = 600", "samples = 4").replace("tune_steps = 40", "tune_steps = 2")
    p = tmp_path / "robustness.toml"
    p.write_text(text.replace("network_seeds = 5", "network_seeds = 1"))
    return p


def test_robustness_refuses_a_velocity_input_platform_before_it_runs(tmp_path):
    (tmp_path / "vi.toml").write_text('[platform]\nkind = "velocity_input"\n')
    with pytest.raises(ConfigError, match=r"\[robustness\] base: expected a pd or pi platform"):
        robustness.load(_short_robustness(tmp_path), platform=tmp_path / "vi.toml")
    st = robustness.load(_short_robustness(tmp_path))
    assert st.controllers == robustness.CONTROLLERS  # pd: every controller


@pytest.mark.slow
def test_robustness_on_a_pi_platform_file(tmp_path):
    """--platform FILE: the draws act on the file's robot; the dynamic-level NN, a torque
    controller for the pd platform, is left out; a folder of another platform is not mixed."""
    (tmp_path / "pi.toml").write_text(PI_FILE)
    st = robustness.load(_short_robustness(tmp_path), platform=tmp_path / "pi.toml")
    assert "dynamic-level NN" not in st.controllers and len(st.controllers) == 5
    assert robustness._controller_cfg(st, "adaptive (NN J)").platform.kind == "pi"
    res = robustness.run_study(st, tmp_path / "out", quiet=True)
    assert list(res.summary) == list(st.controllers)
    assert f"on the platform of {tmp_path / 'pi.toml'}" in res.markdown
    assert "dynamic-level NN" not in res.markdown
    plain = robustness.load(_short_robustness(tmp_path))
    with pytest.raises(ConfigError, match="holds a robustness study of other settings"):
        robustness.check_folder(plain, tmp_path / "out")
