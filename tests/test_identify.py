"""`wmrjax excite` and `wmrjax identify`: a planted θ of the velocity-input model recovered from
a noisy log of the tool's own simulation, and bad logs refused in one line."""

import json

import numpy as np
import pytest
from helpers import CONFIGS, NOISE, PIONEER, write_log

from wmrjax.cli import main
from wmrjax.studies import excite, identify
from wmrjax.studies import identify_firmware as F


def _planted(tmp_path, theta):
    cmds = excite.commands(excite.load_excite(CONFIGS / "identify.toml"))
    return write_log(tmp_path / "log.csv", identify.synthetic_log(theta, cmds, noise=NOISE, seed=1))


@pytest.mark.slow
@pytest.mark.parametrize("which", ["laser", "no laser"])
def test_a_planted_theta_is_recovered_and_step_2_is_never_worse(tmp_path, capsys, which):
    theta = np.asarray(PIONEER[which])
    log = _planted(tmp_path, theta)
    out = tmp_path / "id"
    assert main(["identify", str(log), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "held out" in printed and "warning" not in printed
    res = json.loads((out / "identify.json").read_text())
    assert all(v is None for v in res["limits"].values()) and not res["delay"]  # none planted
    assert res["wheel_accel"] is None
    got = np.asarray(res["step2"]["theta"])
    big = [0, 1, 3, 5]  # θ1, θ2, θ4, θ6 within 5 %; θ3 and θ5 (near 0) within 0.02
    assert np.all(np.abs(got[big] - theta[big]) <= 0.05 * np.abs(theta[big])), got
    assert np.all(np.abs(got[[2, 4]] - theta[[2, 4]]) <= 0.02), got
    assert res["step2"]["loss"] <= res["step2"]["loss_step1"]
    for ch, sigma in zip(("u", "w"), NOISE):  # the held-out fit is at the noise floor
        assert res["step2"]["held_out"][ch]["rmse"] < 1.2 * sigma
        assert res["step2"]["held_out"][ch]["explained"] > 0.9
    text = (out / "platform.toml").read_text()
    assert 'kind = "velocity_input"' in text and (out / "identify.png").stat().st_size > 10_000
    # the identified platform is a config section every command reads
    assert main(["run", str(CONFIGS / "table1.toml"), "--out", str(tmp_path / "r"), "--no-figure",
                 "--set", "sim.duration=1", "--set", "network.warmup=10",
                 "--set", 'platform.kind="velocity_input"',
                 "--set", "platform.theta=[" + ",".join(map(str, got)) + "]"]) == 0  # fmt: skip


def test_excite_writes_a_sequence_within_its_limits(tmp_path):
    assert main(["excite", "--out", str(tmp_path / "e"), "--validation"]) == 0
    rows = np.loadtxt(tmp_path / "e" / "excitation.csv", delimiter=",", skiprows=1)
    ex = excite.load_excite(CONFIGS / "identify.toml")
    assert rows.shape == (round(ex.duration / ex.control_period), 3)
    large = excite.commands(ex)["large"]
    assert large.mean() == pytest.approx(ex.large, abs=ex.block / ex.duration)
    small, big = rows[~large], rows[large]  # multisines in the small-signal range
    assert small[:, 1].min() >= ex.u_min - 1e-6 and small[:, 1].max() <= ex.u_max + 1e-6
    assert np.abs(small[:, 2]).max() <= ex.w_max + 1e-6 and np.ptp(small[:, 2]) > ex.w_max
    for r in (big, np.loadtxt(tmp_path / "e" / "validation.csv", delimiter=",", skiprows=1)):
        # large-signal blocks reach both command limits, reversals included, and no further
        assert np.abs(r[:, 1]).max() == pytest.approx(ex.u_large, abs=1e-6) and r[:, 1].min() < 0
        assert np.abs(r[:, 2]).max() == pytest.approx(ex.w_large, abs=1e-6) and r[:, 2].min() < 0
    val = excite.validation_commands(ex)
    assert val["u_ref"].shape == rows[:, 1].shape and not np.allclose(val["u_ref"], rows[:, 1])


def _refused(argv, capsys, expect, out):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("wmrjax: error: ") and err.count("\n") == 1 and expect in err, err
    assert not out.exists()


def test_bad_logs_are_refused_in_one_line_with_nothing_written(tmp_path, capsys):
    t = np.arange(400) * 0.05
    good = dict(t=t, u_ref=np.sin(t), w_ref=np.cos(t), u=np.sin(t), w=np.cos(t))
    out = tmp_path / "out"
    cases = {
        "missing column(s) w": (dict(good), ("t", "u_ref", "w_ref", "u")),
        "not increasing at sample 11": (dict(good, t=np.where(np.arange(400) == 10, 0.2, t)),),
        "not evenly sampled": (dict(good, t=t + np.where(np.arange(400) > 200, 0.01, 0.0)),),
        "sample 6 is not finite": (dict(good, u=np.where(np.arange(400) == 5, np.nan, t)),),
        "too short": ({k: v[:50] for k, v in good.items()},),
        "u_ref is constant": (dict(good, u_ref=np.ones(400)),),
    }
    for i, (expect, (log, *cols)) in enumerate(cases.items()):
        path = write_log(tmp_path / f"bad{i}.csv", log, *cols)
        _refused(["identify", str(path), "--out", str(out)], capsys, expect, out)
    _refused(["identify", str(tmp_path / "none.csv"), "--out", str(out)], capsys, "cannot read",
             out)  # fmt: skip
    (tmp_path / "text.csv").write_text("t,u_ref,w_ref,u,w\n0,1,2,x,4\n")
    _refused(["identify", str(tmp_path / "text.csv"), "--out", str(out)], capsys, "row 2", out)


@pytest.mark.slow
def test_a_run_folder_is_a_log_and_its_closed_loop_is_seen_in_any_file(tmp_path, capsys):
    """A run folder reads as a log and is warned as closed-loop by what it is; the same log as
    a file is warned by its numbers: its velocities explain much of its next command beyond
    the command's own past (`identify_firmware.feedback`)."""
    run = tmp_path / "run"
    assert main(["run", str(CONFIGS / "table1_pioneer3dx.toml"), "--out", str(run), "--no-figure",
                 "--set", "sim.duration=30", "--set", "network.warmup=10"]) == 0  # fmt: skip
    log = identify.read_log(run)
    npz = np.load(run / "log.npz")
    np.testing.assert_array_equal(log["u"], npz["s"][:, 3])
    np.testing.assert_array_equal(log["w_ref"], npz["v_c"][:, 1])
    assert log["Ts"] == pytest.approx(0.05)
    fit = identify.identify(log, identify.IdentifySection(steps=5))
    fit.pop("curves")
    assert min(fit["feedback"].values()) > 3 * F.FEEDBACK
    for source, said in ((run, "closed-loop commands"), (tmp_path / "log.csv", "follow its vel")):
        res = identify.IdentifyResult(**fit, source=str(source), workdir=tmp_path)
        warned = [x for x in identify.report(res).splitlines() if "closed-loop" in x]
        assert len(warned) == 1 and said in warned[0], warned


@pytest.mark.slow  # two identifications of 600 steps
def test_a_command_limit_the_log_shows_is_found_and_written(tmp_path, capsys):
    """The robot clipped u_ref at 0.6 m/s (the log holds the commands it was sent, up to
    0.8): identify finds the limit within 5 %, fits θ on the clipped commands and writes the
    limit into platform.toml; a log without a limit gets none (the planted test above)."""
    cmds = excite.commands(excite.load_excite(CONFIGS / "identify.toml"))
    theta = np.asarray(PIONEER["laser"])
    log = identify.synthetic_log(theta, cmds, noise=NOISE, seed=1, limits=(0.6, None))
    path = write_log(tmp_path / "sat.csv", log)
    out = tmp_path / "id"
    assert main(["identify", str(path), "--out", str(out)]) == 0
    assert "firmware limits" in capsys.readouterr().out
    res = json.loads((out / "identify.json").read_text())
    assert res["limits"]["u_max"] == pytest.approx(0.6, rel=0.05) and res["limits"]["w_max"] is None
    got = np.asarray(res["step2"]["theta"])
    assert np.all(np.abs(got[[0, 1, 3, 5]] - theta[[0, 1, 3, 5]]) <= 0.05 * theta[[0, 1, 3, 5]])
    assert f"u_max = {res['limits']['u_max']:.4g}\n" in (out / "platform.toml").read_text()


def test_step_1_alone_recovers_theta_on_a_log_that_satisfies_its_regression():
    """Step 1 by itself, so that step 2 cannot hide a slip in it: u and ω quadratic in time
    (the Savitzky–Golay filter keeps them exactly) and the commands made from the regression
    form with a planted θ; least squares returns θ to 1e-6."""
    theta = np.asarray(PIONEER["no laser"])
    k = np.arange(400.0)
    Ts = 0.05
    u, w = 0.2 + 1e-3 * k - 2e-6 * k**2, -0.5 + 4e-3 * k - 1e-5 * k**2
    du, dw = np.diff(u) / Ts, np.diff(w) / Ts
    um, wm = (u[1:] + u[:-1]) / 2, (w[1:] + w[:-1]) / 2
    u_ref = np.append(theta[0] * du - theta[2] * wm**2 + theta[3] * um, 0.0)
    w_ref = np.append(theta[1] * dw + theta[4] * um * wm + theta[5] * wm, 0.0)
    log = dict(t=k * Ts, u_ref=u_ref, w_ref=w_ref, u=u, w=w, Ts=Ts)
    np.testing.assert_allclose(identify.least_squares(log, 3)["theta"], theta, rtol=1e-6, atol=1e-9)


def test_the_held_out_fit_is_the_free_run_against_the_measured_velocity():
    """`held_out` by hand: the model run free from the first held-out sample's measured
    velocity, its RMSE and 1 − var(error)/var(measured) per channel."""
    cmds = excite.commands(excite.ExciteSection(duration=60.0))
    log = identify.check_log("x", identify.synthetic_log(PIONEER["laser"], cmds, noise=NOISE))
    theta, split = np.asarray(PIONEER["laser"]) * 1.1, 960
    h = identify.held_out(theta, log, split, 10)
    v = np.stack([log["u"], log["w"]], 1)[split:]
    c = np.stack([log["u_ref"], log["w_ref"]], 1)[split:-1]
    sim = np.asarray(identify.simulate(theta, v[0], c, log["Ts"], 10))
    for i, ch in enumerate(("u", "w")):
        e = sim[:, i] - v[:, i]
        assert h[ch]["rmse"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
        assert h[ch]["explained"] == pytest.approx(1 - np.var(e) / np.var(v[:, i]), rel=1e-12)
