"""The controller with a plant outside JAX (`wmrjax.controller`, `wmrjax.plant`): the step in
a Python loop against the simulated platform gives `wmrjax.run`'s run, the exact source is
refused, and the MuJoCo robot does what its firmware says."""

import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import CONFIGS, cfg, run_log

import wmrjax
from wmrjax import config as C
from wmrjax import plant as P
from wmrjax.controller import controller

# the step and the scan compile the same operations in two programs: on a CPU with FMA, XLA
# fuses a multiply and an add into one rounding in one program and not in the other (an ulp),
# and the loop feeds that back; without FMA the two are the same to the bit (test below)
LOOP_RTOL = 1e-9
SETS = [
    ("adaptation.enabled=false",),
    ("network.warmup=100",),
    ("adaptation.jacobian=nominal", "sim.control_delay=1"),
]
BITWISE = """
import json, sys
import numpy as np
import wmrjax
from helpers import cfg, run_log
from wmrjax import plant as P
from wmrjax.controller import controller

wmrjax.setup()
out = []
for sets in json.loads(sys.argv[1]):
    c = cfg("table1", "sim.duration=2", *sets)
    ctrl = controller(c)
    state, log, _ = P.drive(ctrl, P.Simulated(c), c.N)
    ref = run_log(wmrjax.to_problem(c))
    same = {k: np.array_equal(np.asarray(log[k]), np.asarray(ref.log[k]))
            for k in ("s", "v_c", "e_p", "K", "e_tr")}
    same["final K"] = np.array_equal(np.asarray(ctrl.gains(state)), np.asarray(ref.final.K))
    same["mse"] = float(ctrl.metrics(state).mse) == float(ref.metrics.mse)
    out.append(same)
print(json.dumps(out))
"""


@pytest.mark.parametrize("sets", SETS)
def test_the_step_in_a_python_loop_is_run_on_the_simulated_platform(sets):
    c = cfg("table1", "sim.duration=2", *sets)
    ctrl = controller(c)
    state, log, _ = P.drive(ctrl, P.Simulated(c), c.N)
    out = run_log(wmrjax.to_problem(c))
    for k in ("s", "v_c", "e_p", "K", "e_tr"):
        np.testing.assert_allclose(log[k], np.asarray(out.log[k]), rtol=LOOP_RTOL, atol=1e-12)
    np.testing.assert_allclose(ctrl.gains(state), out.final.K, rtol=LOOP_RTOL)
    np.testing.assert_allclose(float(ctrl.metrics(state).mse), float(out.metrics.mse), rtol=1e-9)


@pytest.mark.slow  # a fresh process, compiled without the cache
@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="an x86 XLA flag")
def test_without_fma_the_step_loop_is_run_bit_for_bit():
    """The same three runs in a fresh process whose XLA emits no FMA (`--xla_cpu_max_isa=AVX`):
    every logged sample, the final gains and the MSE of the step loop are `run`'s, to the bit."""
    env = {**os.environ, "XLA_FLAGS": "--xla_cpu_max_isa=AVX", "WMRJAX_CACHE": "off",
           "PYTHONPATH": str(Path(__file__).parent)}  # fmt: skip
    p = subprocess.run([sys.executable, "-c", BITWISE, json.dumps(SETS)], env=env,
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    for sets, same in zip(SETS, json.loads(p.stdout.splitlines()[-1])):
        assert all(same.values()), (sets, same)


def test_the_exact_source_is_refused_for_an_outside_plant():
    with pytest.raises(C.ConfigError, match="'exact' differentiates the true plant"):
        controller(cfg("table1", "adaptation.jacobian=exact"))


def test_a_plant_name_that_cannot_be_had_is_one_line():
    with pytest.raises(C.ConfigError, match="expected one of simulated, mujoco or module:Class"):
        P.load("nosuch")
    with pytest.raises(C.ConfigError, match="cannot import no_such_module"):
        P.load("no_such_module:Robot")


def test_the_mujoco_robots_firmware_clips_and_tracks_the_command():
    pytest.importorskip("mujoco")
    from wmrjax.mujoco_plant import MujocoRobot

    c = cfg("table1_pioneer3dx")
    robot = MujocoRobot(c)
    pose, vel = robot.reset([1.0, 2.0, 0.5])
    np.testing.assert_allclose(pose, [1.0, 2.0, 0.5], atol=1e-9)
    for _ in range(60):  # 3 s of a straight command: its speed, at the heading it started on
        pose, vel = robot.apply([0.4, 0.0], 0.05)
    assert vel[0] == pytest.approx(0.4, rel=0.03) and abs(vel[1]) < 1e-3
    assert pose[2] == pytest.approx(0.5, abs=1e-3)
    direction = (pose[:2] - [1.0, 2.0]) / np.linalg.norm(pose[:2] - [1.0, 2.0])
    np.testing.assert_allclose(direction, [np.cos(0.5), np.sin(0.5)], atol=1e-3)
    over, at = MujocoRobot(c), MujocoRobot(c)  # a command over the clip acts as the clip
    over.reset([0.0, 0.0, 0.0]), at.reset([0.0, 0.0, 0.0])
    for _ in range(20):
        a, b = over.apply([2.0, 20.0], 0.05), at.apply([c.plant.u_max, c.plant.w_max], 0.05)
    np.testing.assert_array_equal(np.concatenate(a), np.concatenate(b))
    assert b[1][1] > 2.0  # turning, in place or near it
    slow = MujocoRobot(C.load(CONFIGS / "table1_pioneer3dx.toml", ["plant.torque_limit=0.2"]))
    slow.reset([0.0, 0.0, 0.0])
    fast = MujocoRobot(c)
    fast.reset([0.0, 0.0, 0.0])
    u_slow, u_fast = slow.apply([1.0, 0.0], 0.05)[1][0], fast.apply([1.0, 0.0], 0.05)[1][0]
    assert u_slow < 0.5 * u_fast  # the torque limit caps the acceleration
    assert u_slow == pytest.approx(2 * 0.2 / 0.0975 / 9.0 * 0.05, rel=0.15)  # 2τ/(R m) T_s


def test_the_plants_page_example_runs():
    """docs/PLANTS.md's loop, as written."""
    from helpers import ROOT

    page = (ROOT / "docs" / "PLANTS.md").read_text(encoding="utf-8")
    code = page.split("```python\n", 1)[1].split("```", 1)[0]
    printed = []
    exec(compile(code, "docs/PLANTS.md", "exec"), {"print": lambda *a: printed.append(a)})
    ((mse, K),) = printed
    assert 0 < float(mse) < 1 and K.shape == (3,)


def test_a_run_on_an_outside_plant_is_a_run_folder_that_names_it(tmp_path, capsys):
    import json

    from wmrjax.cli import main

    out = tmp_path / "r"
    argv = ["run", str(CONFIGS / "table1_pioneer3dx.toml"), "--plant", "simulated",
            "--out", str(out), "--no-figure", "--set", "sim.duration=1",
            "--set", "network.warmup=10"]  # fmt: skip
    assert main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["plant"] == "simulated" and m["status"] == "ok" and m["mse"] > 0
    assert main([*argv[:-4], "--set", "adaptation.jacobian=exact"]) == 2
    assert "'exact' differentiates the true plant" in capsys.readouterr().err


@pytest.mark.slow
def test_predict_identifies_the_plant_and_says_where_the_prediction_holds(tmp_path, capsys):
    """On the simulated platform as the plant, a short protocol: the identified model predicts
    the fixed-gain run (the plant is the model's own kind), and every row has its verdict."""
    import json

    from wmrjax.cli import main
    from wmrjax.studies.identify_model import DRAWS

    (tmp_path / "s.toml").write_text(
        "[excite]\nduration = 40.0\nf_min = 0.05\n\n[identify]\nsteps = 50\n"
    )
    out = tmp_path / "p"
    argv = ["predict", "--plant", "simulated", "--out", str(out), "--quiet",
            "--settings", str(tmp_path / "s.toml"), "--set", "sim.duration=5",
            "--set", "network.warmup=50", "--gains", "1,30,3"]  # fmt: skip
    assert main(argv) == 0
    res = json.loads((out / "predict.json").read_text())
    assert len(res["rows"]) == 39 and all(r["verdict"] for r in res["rows"])
    assert res["rows"][-1]["gains"] == "K = (1, 30, 3)" and res["validation"]["u"]["rmse"] < 0.05
    fixed = res["rows"][0]
    assert fixed["run"] == "fixed" and fixed["verdict"] == "the prediction holds"
    band = fixed["predicted"]["band"]  # the fit's bootstrap draws: models that differ
    assert band["draws"] == DRAWS and band["diverged"] == 0 and band["lo"] < band["hi"]
    assert (out / "identified.toml").exists() and "predict.md" in capsys.readouterr().out


@pytest.mark.slow
def test_predict_with_a_given_model_that_is_the_plant_predicts_it(tmp_path, capsys):
    """`predict --platform FILE` predicts with that model instead of identifying one: given the
    simulated plant's own platform, every row is predicted to the step loop's 1e-9."""
    import json
    import tomllib

    from wmrjax.cli import main

    own = tomllib.loads((CONFIGS / "table1_pioneer3dx.toml").read_text())["platform"]
    lines = [f"{k} = {json.dumps(v)}" for k, v in own.items() if not isinstance(v, float)
             or math.isfinite(v)]  # fmt: skip
    (tmp_path / "platform.toml").write_text("[platform]\n" + "\n".join(lines) + "\n")
    out = tmp_path / "p"
    argv = ["predict", "--plant", "simulated", "--out", str(out), "--quiet",
            "--platform", str(tmp_path / "platform.toml"), "--set", "sim.duration=3",
            "--set", "network.warmup=50"]  # fmt: skip
    assert main(argv) == 0
    res = json.loads((out / "predict.json").read_text())
    assert res["identified"]["source"] == str(tmp_path / "platform.toml")
    assert res["held_out"] is None and not (out / "identified.toml").exists()
    for r in res["rows"]:
        assert r["predicted"]["mse"] == pytest.approx(r["plant"]["mse"], rel=LOOP_RTOL), r["run"]
        assert r["verdict"] == "the prediction holds", r["run"]
    assert "the model of " in (out / "predict.md").read_text()


@pytest.mark.slow  # 26 rows, each run on the plant and on the model
def test_predict_runs_the_plant_as_it_is_and_the_model_as_given(tmp_path):
    """A model that is not the plant (θ1, θ2 × 2): the plant's fixed-gain run is the config on
    its own platform, and the prediction that model's; so they differ."""
    import dataclasses

    from wmrjax.progress import Bar
    from wmrjax.studies import predict, run
    from wmrjax.studies.table1 import fixed_variant

    c = cfg("table1_pioneer3dx", "sim.duration=3", "network.warmup=50")
    th = c.platform.theta
    model = dataclasses.replace(c, platform=dataclasses.replace(
        c.platform, theta=(2 * th[0], 2 * th[1], *th[2:])))  # fmt: skip
    res = predict.predict(c, "simulated", None, None, tmp_path, Bar(), model=model,
                          model_source="a model")  # fmt: skip
    fixed = res["rows"][0]
    assert fixed["run"] == "fixed"
    own = run.simulate(fixed_variant(c))["metrics"]["mse"]
    theirs = run.simulate(fixed_variant(model))["metrics"]["mse"]
    assert fixed["plant"]["mse"] == pytest.approx(own, rel=LOOP_RTOL)
    assert fixed["predicted"]["mse"] == pytest.approx(theirs, rel=1e-12)
    assert abs(own - theirs) > 1e-3 * own


def test_a_model_given_is_all_of_a_platform_file():
    """predict's controller model takes every section a platform file sets, a pd model's
    [robot] and [velocity_loop] too, and nothing else."""
    from wmrjax.studies import predict

    c = cfg("table1_pioneer3dx", "sim.duration=3")
    model = cfg("table1", "sim.duration=7")  # a pd platform, another robot and loop
    got = predict._model_of(c, model)
    assert (got.platform, got.robot, got.velocity_loop) == (
        model.platform, model.robot, model.velocity_loop)  # fmt: skip
    assert got.sim == c.sim and got.controller == c.controller


def test_the_bootstrap_band_says_where_the_plant_lies_outside_it_or_it_is_wide():
    """A fixed row's band: the 5 % and 95 % draws (a diverged draw is +∞, counted); a plant
    more than × 1.5 beyond it is named as the model class's miss, a band wider than × 1.5
    either way as a prediction the log does not pin down, and a narrow band around or within
    × 1.5 of the plant says nothing."""
    from wmrjax.studies import predict

    b = predict.band([*np.linspace(1.0, 2.0, 9), np.inf])
    assert (b["lo"], b["diverged"], b["draws"]) == (1.0, 1, 10) and b["hi"] == np.inf
    b = predict.band(list(np.linspace(1.0, 2.0, 21)))
    assert b["lo"] == pytest.approx(1.05) and b["hi"] == pytest.approx(1.95)

    def row(real, lo, hi):
        band = dict(lo=lo, hi=hi, diverged=0, draws=40)
        return dict(gains="K", predicted=dict(mse=lo, band=band), plant=dict(mse=real))

    cases = (row(3.1, 1.0, 2.0), row(0.66, 1.0, 2.0), row(1.5, 1.0, 2.3), row(1.5, 1.0, 2.2),
             row(2.9, 1.0, 2.0), row(0.67, 1.0, 2.0))  # fmt: skip
    above, below, wide, fine, near, near_below = (predict.band_notes([r]) for r in cases)
    for out in (above, below):
        assert len(out) == 1 and "none of the middle 90% of the models" in out[0], out
        assert "the model class, not the fit's sampling error" in out[0]
    assert len(wide) == 1 and "does not pin the prediction down" in wide[0]
    assert fine == near == near_below == [] and predict.band_notes([dict(predicted={})]) == []


def test_predict_refuses_gains_that_are_not_three_positive_numbers(tmp_path, monkeypatch, capsys):
    from helpers import refused

    for bad in ("1,30", "1,x,3", "1,-30,3", "1,inf,3"):
        refused(["predict", "--plant", "simulated", "--gains", bad, "--out", "p"], tmp_path,
                monkeypatch, capsys, f"--gains {bad}: expected 3 positive numbers")  # fmt: skip


def test_the_eta_study_on_an_outside_plant_is_the_vmapped_one():
    """table1's η study member by member on the simulated platform as the plant gives the
    members of its one vmapped sweep, less the oracle (which an outside plant cannot have)."""
    from wmrjax.studies import table1 as T

    c = cfg("table1", "sim.duration=2", "network.warmup=20")
    scales, seeds = (1.0, 100.0), (0, 1)
    runs = [r for r in T.study_sources(c) if r[0] in ("nn", "nominal", "exact")][:3]
    swept = T.eta_study(c, scales, seeds, runs=runs)
    looped = T.eta_study(c, scales, seeds, runs=runs, plant="simulated")
    swept = [r for r in swept if r["source"] != "exact"]
    assert [r["source"] for r in looped] == [r["source"] for r in swept] and looped
    for a, b in zip(looped, swept):
        for p, q in zip(a["per_seed"], b["per_seed"]):
            assert p["seed"] == q["seed"] and p["finite"] == q["finite"]
            if not p["finite"]:  # a diverged member's numbers are not compared
                continue
            np.testing.assert_allclose([p["mse"], p["smc_u"]], [q["mse"], q["smc_u"]], rtol=1e-8)
            np.testing.assert_allclose(p["final_gains"], q["final_gains"], rtol=1e-8)


@pytest.mark.slow
def test_table1_on_the_mujoco_robot_is_a_table_of_the_plant(tmp_path):
    pytest.importorskip("mujoco")
    from wmrjax.cli import main

    out = tmp_path / "t"
    argv = ["table1", "--plant", "mujoco", "--quiet", "--out", str(out),
            "--set", "sim.duration=3", "--set", "network.warmup=20"]  # fmt: skip
    assert main(argv) == 0
    md = (out / "table1.md").read_text()
    assert "every run on the plant mujoco" in md and "| plant fixed |" in md
    assert "exact J (an oracle) |" not in md and "| nominal J |" in md
    assert "left out on an outside plant" in md
