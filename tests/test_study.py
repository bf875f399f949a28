"""The dynamic-level NN controller, the claim checks and the paper's figures."""

import numpy as np
import pytest
from helpers import cfg, run_log

from wmrjax import metrics, robot
from wmrjax.config import to_problem
from wmrjax.progress import Bar
from wmrjax.studies import claims, figures
from wmrjax.studies.run import simulate
from wmrjax.studies.study import GAMMA_Y, STAGES, Study, window_error

DYN = [
    "controller.type=dynamic_nn",
    "adaptation.enabled=false",
    "controller.gains=[4.0, 120.0, 6.0]",
]
SHORT = ["sim.duration=26.0", "network.warmup=1000"]
NOMINAL = ["dynamic_nn.nominal_mass=14.0", "dynamic_nn.nominal_inertia=0.4"]  # a stated model


def test_e_modification_keeps_the_weights_bounded():
    """300 s under a persistent disturbance and a model error (the robot 18 kg and 0.6 kg m²,
    its model 14 kg and 0.4 kg m²: 22 % and 33 % light): with κ = 0.1 the weight norm stays
    bounded and does not grow; without the e-modification (κ = 0) the weights settle larger
    (the robustifying term still holds them: measured 2.6×), and without both the same run
    diverges."""
    sets = [*DYN, "sim.duration=300", "disturbance.end=inf", "robot.mass=18.0", "robot.inertia=0.6",
            *NOMINAL]  # fmt: skip

    def W_norm(*extra):
        return np.asarray(run_log(to_problem(cfg("disturbance", *sets, *extra))).log["W_norm"])

    W = W_norm()
    half = len(W) // 2
    assert np.all(np.isfinite(W)) and W.max() < 100
    assert W[half:].max() <= W[:half].max()
    W0 = W_norm("dynamic_nn.kappa=0.0")
    assert np.all(np.isfinite(W0)) and W0[-1] > 2 * W[-1]
    assert not np.all(np.isfinite(W_norm("dynamic_nn.kappa=0.0", "dynamic_nn.robust_gain=0.0")))


@pytest.mark.slow
def test_network_off_is_computed_torque_backstepping():
    c = cfg("table1", *DYN, "sim.duration=5", "dynamic_nn.network=false", "robot.mass=16.0")
    log = run_log(to_problem(c)).log
    s, v_c, tau = (np.asarray(log[k]) for k in ("s", "v_c", "tau"))
    m0, a0 = 0.7 * 16.0, 0.05  # the nominal model: [robot] with the default −30 % error
    I0 = 0.7 * 0.4 + m0 * a0**2
    K4 = np.array(c.dynamic_nn.k4)
    vc_dot = np.diff(np.vstack([v_c[:1], v_c]), axis=0) / 0.05
    w = s[:, 4]
    f0 = np.stack(
        [m0 * vc_dot[:, 0] - m0 * a0 * w * v_c[:, 1], I0 * vc_dot[:, 1] + m0 * a0 * w * v_c[:, 0]],
        1,
    )
    tau_bar = K4 * (v_c - s[:, 3:]) + f0
    p = to_problem(c).platform.robot
    expected = tau_bar @ np.asarray(robot.B_bar_inv(p)).T
    np.testing.assert_allclose(tau[:, 0, :], expected, rtol=1e-10, atol=1e-12)
    # the same run with the network on but not learning (F = G = 0, Ŵ = 0) and no robustifying
    # term (K_Z = 0) is identical
    still = run_log(
        to_problem(
            cfg(
                "table1",
                *DYN,
                "sim.duration=5",
                "robot.mass=16.0",
                "dynamic_nn.tuning_w=0.0",
                "dynamic_nn.tuning_v=0.0",
                "dynamic_nn.robust_gain=0.0",
            )
        )
    ).log
    np.testing.assert_array_equal(np.asarray(still["s"]), s)


@pytest.mark.slow
def test_network_helps_under_model_error():
    """The robot 20 kg and 0.7 kg m², the controller's model 14 kg and 0.4 kg m² (30 % and 43 %
    light): the network's torque lowers the MSE of computed torque alone."""
    sets = [*DYN, "sim.duration=30", "robot.mass=20.0", "robot.inertia=0.7", *NOMINAL]
    on = run_log(to_problem(cfg("disturbance", *sets))).metrics.mse
    off = run_log(to_problem(cfg("disturbance", *sets, "dynamic_nn.network=false"))).metrics
    assert float(on) < float(off.mse)


@pytest.fixture(scope="module")
def study():
    return Study(SHORT)


@pytest.mark.slow
def test_claims_report_what_the_runs_measure(study):
    study.bar = Bar(total=study.pieces(*claims.STAGES))  # the total, known up front
    res = {r["id"]: r for r in claims.check(study)}
    assert study.bar.done == study.bar.total
    assert set(res) == {"fig07", "fig08", "table1-mse", "table1-mse-size", "table1-smc", "fig19"}
    # recompute seed 0's disturbance window error from fresh single runs of the same configs,
    # each controller at the same gains (the claim compares one thing at a time)
    G = study.dynamic_gains
    gains = "controller.gains=[{}, {}, {}]".format(*G)
    dcfg = cfg("disturbance", *SHORT, gains)
    ind = simulate(dcfg)
    dyn = simulate(cfg("disturbance", *SHORT, *DYN[:2], gains))
    t = ind["log"]["t"]
    w = (t >= 20.0) & (t < 24.0)
    own = "NN J, increments"
    runs = res["fig07"]["values"][f"gains (4, 120, 6), {own}, η × 1"]
    assert len(runs) == 2 * 5  # each model error × every seed, not one
    for name, r in (("indirect", ind), ("dynamic", dyn)):
        e = np.hypot(*(r["log"]["s"][:, :2] - r["log"]["q_r"][:, :2]).T)[w]
        assert runs[0][name] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-9)
    paper = cfg("disturbance", *SHORT)
    assert window_error(simulate(paper), paper)["max"] > 0.05  # the pulse does disturb the robot
    # 2 gain sets × 3 sources × 2 η scales; the runs pair each dynamic-level seed and model error
    fams = {f["condition"]: f for f in res["fig07"]["families"]}
    assert len(fams) == 2 * 3 * 2
    for c, f in fams.items():
        v = [r for r in res["fig07"]["values"][c] if not r["chaotic"]]
        assert f["n"] == len(v) and f["k"] == sum(r["dynamic"] <= r["indirect"] / 2 for r in v)
    light, heavy = (r for r in runs[:5]), (r for r in runs[5:])
    for a, b in zip(light, heavy):  # the indirect controller has no model: one run, twice paired
        assert a["indirect"] == b["indirect"] and a["dynamic"] != b["dynamic"]
    # Fig. 8: the paper's setup and two equal-gain controls × (3 sources at η × 1, own at × 100)
    assert len(res["fig08"]["families"]) == 3 * 4
    assert all(f["n"] + f["chaotic"] == 3 * 2 * 5 for f in res["fig08"]["families"])
    t1 = study.table1
    pi = metrics.PI(t1["fixed"]["metrics"]["mse"], t1["adaptive"]["metrics"]["mse"])
    per = res["table1-mse"]["values"]
    # every Table 1 claim on both platforms, with the three sources, at both η scales
    srcs = ("NN J, increments", "NN J, command → pose", "nominal J")
    assert list(per) == [f"{p}, {s}, η × {e}" for e in ("1", "100")
                         for p in ("PD stand-in", "Pioneer 3-DX") for s in srcs]  # fmt: skip
    assert per["PD stand-in, NN J, increments, η × 1"][0]["mse"] == pytest.approx(pi, rel=1e-9)
    assert len(per["PD stand-in, nominal J, η × 1"]) == 1  # a model-based source has no seed
    nominal = simulate(cfg("table1", *SHORT, "adaptation.jacobian=nominal"))
    assert per["PD stand-in, nominal J, η × 1"][0]["mse"] == pytest.approx(
        metrics.PI(t1["fixed"]["metrics"]["mse"], nominal["metrics"]["mse"]), rel=1e-9
    )
    # Fig. 19 on the steady part (t ≥ T_tr = 5 s): seed 0's flatness from the Table 1 runs
    fs, steady = 1 / 0.05, np.asarray(t1["fixed"]["log"]["t"]) >= 5.0
    f19 = res["fig19"]["values"]["PD stand-in, NN J, increments, η × 1"][0]
    for name, run in (("fixed", t1["fixed"]), ("adaptive", t1["adaptive"])):
        assert f19[name] == pytest.approx(claims._flatness(metrics.e_tr(run["log"])[steady], fs))
    for r in res.values():
        assert r["verdict"] in ("holds", "does not hold", "mixed", "chaotic") or r[
            "verdict"
        ].startswith("depends on "), r["verdict"]
        assert r["n"] == sum(f["word"] != "chaotic" for f in r["families"])
        assert all(len(f["condition"]) + len(f["effect"]) < 300 for f in r["families"])
        assert r["paper"] and r["tested"]
    report = claims.report(claims.ClaimsResult(claims=list(res.values()), sets=[], workdir="x"))
    report = report.splitlines()
    assert report.pop() == "wrote x/claims.json"
    n_holds = sum(r["verdict"] == "holds" for r in res.values())
    assert report[-1].startswith(f"{n_holds} of {len(res)} claims hold in every condition family")
    for r in res.values():
        assert f"[{r['verdict']}] {r['id']}: {r['claim']}" in report


def test_the_dynamic_level_model_is_30_percent_light_by_default():
    """Issue 12: the dynamic-level NN's nominal model has a stated error, not the true robot."""
    p = to_problem(cfg("table1", *DYN, "robot.mass=16.0")).platform
    assert float(p.m0) == pytest.approx(0.7 * 16.0) and float(p.I0) == pytest.approx(0.7 * 0.4)
    assert float(p.a0) == 0.05
    exact = to_problem(cfg("table1", *DYN, "dynamic_nn.model_error=0.0")).platform
    assert (float(exact.m0), float(exact.I0)) == (14.0, 0.4)
    stated = to_problem(cfg("table1", *DYN, "dynamic_nn.nominal_mass=12.0")).platform
    assert float(stated.m0) == 12.0  # a stated nominal value is taken as it is


def _lines(fig):
    return [np.asarray(line.get_ydata(), float) for ax in fig.axes for line in ax.get_lines()]


def _has(fig, y):
    return any(
        len(line) == len(y) and np.allclose(line, y, rtol=0, atol=1e-12) for line in _lines(fig)
    )


def expected_arrays(name, st):
    t1 = [st.table1[k]["log"] for k in ("fixed", "adaptive")]
    lin = [r["log"] for r in st.linear_gamma.values()]
    e = metrics.e_tr
    return {
        "fig07": [e(st.disturbance[k]["log"]) for k in ("indirect", "dynamic")],
        "fig08": [
            r[k]["log"]["s"][:, 1]
            for r in st.trajectories.values()
            for k in ("indirect", "dynamic")
        ],
        "fig11": [log["s"][:, 1] for log in lin],
        "fig12": [log["v_c"][:, i] for log in lin for i in (0, 1)],
        "fig13": [st.linear_gamma[20.0]["log"]["e_p"][:, i] for i in range(3)],
        "fig14": [log["s"][:, 1] for log in t1],
        "fig15": [log["e_p"][:, i] for log in t1 for i in range(3)],
        "fig16": [log["v_c"][:, i] for log in t1 for i in (0, 1)],
        "fig17": [log["K"][:, i] for log in t1 for i in range(3)],
        "fig18": [e(log) for log in t1],
        "fig19": [metrics.welch(e(log), 20.0)[1] for log in t1],
    }[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(figures.FIGURES))
def test_every_figure_plots_the_logged_arrays(study, name, tmp_path):
    study.bar = Bar(total=study.pieces(*figures.FIGURES[name]["stages"]))
    fig = figures.FIGURES[name]["make"](study)
    figures.FIGURES[name]["seeds"](study)
    assert study.bar.done == study.bar.total  # the total, known up front
    for y in expected_arrays(name, study):
        assert _has(fig, y), name
    (png,) = figures.write([name], tmp_path, study)
    assert png.stat().st_size > 10_000
    caption = (tmp_path / f"{name}.md").read_text()
    assert f"wmrjax figures --only {name} --set sim.duration=26.0" in caption
    assert "Every run drawn is network seed 0; among the runs of seeds 0–4" in caption
    assert caption.count(" of 5 by ") == {"fig07": 2, "fig08": 6, "fig11": 4, "fig12": 4}.get(
        name, 1
    )


def test_the_robustifying_term_adds_damping_on_the_velocity_error():
    """B̄τ gains K_Z (‖Ẑ‖_F + Z_M) e_c (Fierro & Lewis): at the first substep, with the weights
    frozen at Ŵ = 0, the torque differs from computed torque by that one positive scalar times
    e_c on both axes, and K_Z = 0 removes it."""
    base = [*DYN, "sim.duration=1", "dynamic_nn.tuning_w=0.0", "dynamic_nn.tuning_v=0.0"]
    c = cfg("table1", *base)
    p = to_problem(c).platform.robot
    B = np.asarray(robot.B_bar(p))

    def first(*extra):
        log = run_log(to_problem(cfg("table1", *base, *extra))).log
        return np.asarray(log["tau"][0, 0]), np.asarray(log["v_c"][0] - log["s"][0, 3:])

    tau, e_c = first()
    off, _ = first("dynamic_nn.robust_gain=0.0")
    gain = (B @ tau - B @ off) / e_c
    assert gain[0] == pytest.approx(gain[1], rel=1e-9)
    assert gain[0] > c.dynamic_nn.robust_gain * c.dynamic_nn.weight_bound  # ‖Ẑ‖_F > 0 adds to Z_M


@pytest.mark.slow
def test_the_eta_study_runs_every_network_seed():
    """The network's rows of the η study hold every seed (one vmapped call), under both of its
    readings; the row's own numbers are seed 0's, each seed is the run with that seed, and the
    model-based sources (nominal, and exact, an oracle) have none."""
    from wmrjax.studies import table1

    c = cfg("table1", "sim.duration=4", "network.warmup=300")
    rows = table1.eta_study(c, scales=(1.0, 50.0), seeds=(0, 3))
    assert [(r["source"], r["reading"]) for r in rows[::2]] == [
        ("nn", "increment"), ("nn", "command"), ("nominal", None), ("exact", None)
    ]  # fmt: skip
    nn = [r for r in rows if r["reading"] == "increment"]
    assert [len(r["per_seed"]) for r in nn] == [2, 2]
    assert all(len(r["per_seed"]) == 1 for r in rows if r["source"] in ("nominal", "exact"))
    command = [r for r in rows if r["reading"] == "command"]
    assert command[0]["mse"] != nn[0]["mse"]  # another network
    for r in nn:
        assert r["mse"] == r["per_seed"][0]["mse"] and r["per_seed"][1]["seed"] == 3
    sets = ("sim.duration=4", "network.warmup=300", "network.seed=3")
    one = run_log(to_problem(cfg("table1", *sets, "adaptation.eta=[45.0, 45.0, 45.0]")))
    assert nn[1]["per_seed"][1]["mse"] == pytest.approx(float(one.metrics.mse), rel=1e-9)
    assert nn[1]["per_seed"][1]["mse"] != nn[1]["per_seed"][0]["mse"]  # the seed matters


def test_two_readings_agree_only_in_sign_and_size():
    from wmrjax.studies.verdicts import readings_agree

    assert readings_agree([[1.6, 2.1], [2.5, 3.0]]) == "both readings agree (adaptation helps)"
    assert readings_agree([[1.6, 2.1], [-7.6, 25.7]]) == (
        "depends on the network's reading (adaptation helps / no clear change)"
    )
    # a ratio of medians would call these apart: both help, by the same rule
    assert readings_agree([[1.6, 2.1], [9.0, 10.0]]) == "both readings agree (adaptation helps)"
    # near zero: 0.1 against 0.3 is no clear change under both
    assert readings_agree([[0.1, 0.1], [0.3, 0.3]]) == "both readings agree (no clear change)"
    assert readings_agree([[-3.0, -2.0], [2.0, 3.0]]).endswith("(worsens / adaptation helps)")
    assert "a seed diverged" in readings_agree([[1.6, None], [2.0, 2.5]])


def test_every_source_is_labelled_one_way_and_a_diverged_seed_is_said():
    from wmrjax.jacobians import label
    from wmrjax.studies.claims import _spread
    from wmrjax.studies.table1_md import source_label

    assert source_label(dict(source="nn", reading="command")) == label("nn", "command")
    assert label("nn", "command") == "NN J, command → pose"
    assert source_label(dict(source="exact", reading=None)) == "exact J (an oracle)"
    assert _spread([1.0, float("nan"), 3.0], " %") == "2 (1 … 3; 1 of 3 diverged) %"
    assert _spread([float("nan")] * 2) == "diverged (every run)"
    assert _spread([0.25]) == "0.25"  # one run (a model-based source)


def test_a_study_plans_its_pieces_before_it_runs():
    """`Study.pieces` counts each stage and those it reads once, and none already run."""
    st = Study(SHORT)
    assert st.pieces("table1_acting") == sum(
        STAGES[s][0] for s in ("table1_acting", "table1_platforms", "table1")
    )
    assert st.pieces("disturbance", "trajectories") == 2 + 6 + 1  # the gain grid once
    st.__dict__["dynamic_gains"] = (1.0, 1.0, 1.0)  # as if run
    assert st.pieces("disturbance", "trajectories") == 2 + 6
    assert st.pieces(*figures.LINEAR_STAGES) == 2 * len(GAMMA_Y)
