"""`wmrjax identify` beyond θ: the firmware a log shows (a delay, command and acceleration
limits, torque-limited wheels), its warnings, the bootstrap σ and the validation log, each on
a planted truth or against a computation by hand."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CONFIGS, NOISE, PIONEER, write_log

from wmrjax.cli import main
from wmrjax.platform import torque_limited
from wmrjax.studies import excite, identify, identify_model
from wmrjax.studies import identify_firmware as F
from wmrjax.studies.identify_firmware import Firmware

THETA = np.asarray(PIONEER["laser"])
SHORT = excite.ExciteSection(duration=60.0)  # every kind of block, half the shipped length


def _fit(tmp_path, capsys, firmware, ex=SHORT, *more):
    log = identify.synthetic_log(THETA, excite.commands(ex), noise=NOISE, seed=1,
                                 firmware=firmware)  # fmt: skip
    out = tmp_path / "id"
    path = write_log(tmp_path / "log.csv", log)
    assert main(["identify", str(path), "--out", str(out), *more]) == 0
    printed = capsys.readouterr().out
    assert identify.report(identify.IdentifyResult.read(out)) + "\n" == printed  # read back
    return json.loads((out / "identify.json").read_text()), printed


def test_torque_limited_wheels_by_hand():
    """Each wheel's share u̇/a_u ± ω̇/a_ω is clipped to ±1; a = inf leaves the demand, and its
    gradient, as they are."""
    a = jnp.array([2.0, 4.0])
    for demand, want in [((1.0, 1.0), (1.0, 1.0)),  # shares 0.75, 0.25: within
                         ((3.0, 0.0), (2.0, 0.0)),  # both wheels at +1
                         ((1.0, 4.0), (0.5, 3.0)),  # right 1.5 → 1, left −0.5
                         ((-5.0, -9.0), (-1.25, -1.5))]:  # right −1, left −0.25  # fmt: skip
        np.testing.assert_allclose(torque_limited(*demand, a), want, rtol=1e-12)
    free = jnp.array([jnp.inf, jnp.inf])
    np.testing.assert_array_equal(torque_limited(3.0, -7.0, free), (3.0, -7.0))
    g = jax.grad(lambda x: sum(torque_limited(x, 2 * x, free)))(1.0)
    assert g == 3.0


def test_the_bootstrap_sigma_is_the_gauss_newton_one_where_the_residuals_are_independent():
    """On a linear model with independent residuals the two σ agree (to the bootstrap's
    spread); `refine` warns only where they differ by more than × DISAGREE."""
    rng = np.random.default_rng(3)
    B, R = 200, 30
    J = rng.normal(size=(B, R, 6)) * np.array([1, 2, 0.5, 1, 3, 1])
    r = rng.normal(size=(B, R)) * 0.1
    u = identify_model.uncertainty(J, r)
    boot = u["std_bootstrap"]
    Jf, rf = J.reshape(-1, 6), r.reshape(-1)
    gn = np.sqrt(np.diag(np.linalg.inv(Jf.T @ Jf)) * (rf @ rf) / (rf.size - 6))
    np.testing.assert_allclose(u["std"], gn, rtol=1e-10)
    np.testing.assert_allclose(boot, gn, rtol=0.2)
    assert u["steps"].shape == (identify_model.BOOTSTRAP, 6)
    assert identify_model.disagree(gn, boot, identify.NAMES) == []
    wide = gn * [1, 4, 1, 1, 1, 1]
    assert "θ2" in identify_model.disagree(gn, wide, identify.NAMES)[0]


def test_levenberg_marquardt_reaches_the_least_squares_fit_from_afar():
    """`polish` on a noise-free exponential, y = A exp(−k t), over windows: from (A, k) off by
    × 3 it reaches the planted (A, k) to 1e-8, and ends at the least loss it evaluated."""
    t = np.linspace(0, 3, 60).reshape(6, 10)
    y = 2.0 * np.exp(-1.5 * t)

    def residuals(z):
        return z[0] * np.exp(-z[1] * t) - y

    def jacobian(z):
        return np.stack([np.exp(-z[1] * t), -z[0] * t * np.exp(-z[1] * t)], -1)

    seen = []

    def watched(z):
        r = residuals(z)
        seen.append(float(np.mean(r**2)))
        return r

    z, L, r, J = identify_model.polish(watched, jacobian, np.array([6.0, 0.5]))
    np.testing.assert_allclose(z, [2.0, 1.5], rtol=1e-8)
    assert L < 1e-16 and r.shape == (6, 10) and J.shape == (6, 10, 2)
    assert L == min(seen)  # it ends at the least loss it saw: no step raised it


def test_the_feedback_test_is_quiet_on_an_open_loop_log():
    """Open loop (identify's excitation on the Pioneer model, with and without noise, and its
    multisine alone): the velocities explain under 5 % of the next command beyond the
    command's own past, and nothing of a multisine, which its own past predicts exactly; a
    short log is not tested.  (A closed loop: tests/test_identify.py, a run folder's log.)"""
    for large, noise in ((0.5, (0.0, 0.0)), (0.5, NOISE), (0.0, NOISE)):
        cmds = excite.commands(excite.ExciteSection(duration=120.0, large=large))
        log = identify.synthetic_log(PIONEER["laser"], cmds, noise=noise)
        fb = F.feedback(log)
        assert max(fb.values()) < F.FEEDBACK, (large, noise, fb)
        if large == 0.0:
            assert fb == dict(u=0.0, w=0.0)
    assert F.feedback({k: x[:500] for k, x in log.items()}) is None


def test_a_planted_delay_is_found_and_written(tmp_path, capsys):
    res, printed = _fit(tmp_path, capsys, Firmware(delay=1))
    assert res["delay"] == 1 and not res["misaligned"]
    assert all(v is None for v in res["limits"].values()) and res["wheel_accel"] is None
    assert "control delay of 1 period" in printed and "timing slip" not in printed
    assert "sim.control_delay=1" in (tmp_path / "id" / "platform.toml").read_text()
    got = np.asarray(res["step2"]["theta"])
    assert np.all(np.abs(got[[0, 1, 3, 5]] - THETA[[0, 1, 3, 5]]) <= 0.05 * THETA[[0, 1, 3, 5]])


def test_a_run_beyond_the_identified_envelope_is_warned_once(tmp_path, capsys):
    """identify writes the range its log explored into platform.toml's [platform] envelope; a
    run that takes the model beyond it says so in one line, and metrics.json says where."""
    text = identify.platform_toml(PIONEER["laser"], "a log", envelope=dict(u=0.2, w=0.5, du=9,
                                                                           dw=9))  # fmt: skip
    assert "envelope = [0.2, 0.5, 9, 9]" in text
    (tmp_path / "platform.toml").write_text(text)
    argv = ["run", str(CONFIGS / "table1_pioneer3dx.toml"), "--platform",
            str(tmp_path / "platform.toml"), "--set", "sim.duration=5", "--set",
            "network.warmup=20", "--no-figure", "--out"]  # fmt: skip
    assert main([*argv, str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert out.count("warning:") == 1 and "|u| [m/s] up to" in out and "envelope" in out
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert m["envelope"]["outside"] and m["envelope"]["envelope"] == [0.2, 0.5, 9, 9]
    assert m["envelope"]["peak"][0] > 0.2 and 0 < m["envelope"]["share"] <= 1
    # without an envelope, nothing is said and nothing is written
    assert main([*argv[:2], *argv[4:], str(tmp_path / "q")]) == 0
    assert "warning" not in capsys.readouterr().out
    assert "envelope" not in json.loads((tmp_path / "q" / "metrics.json").read_text())


def test_velocities_a_row_early_are_a_timing_slip_not_a_delay(tmp_path, capsys):
    log = identify.synthetic_log(THETA, excite.commands(SHORT), noise=NOISE, seed=1)
    for ch in ("u", "w"):  # row k holds the velocity of t_k+1
        log[ch] = np.append(log[ch][1:], log[ch][-1])
    out = tmp_path / "id"
    path = write_log(tmp_path / "log.csv", log)
    assert main(["identify", str(path), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    res = json.loads((out / "identify.json").read_text())
    assert res["misaligned"] and res["delay"] == 0
    assert "warning: the commands shifted one sample earlier fit better" in printed


@pytest.mark.slow  # three identifications
@pytest.mark.parametrize(
    "planted, found",
    [
        (Firmware(du_max=1.0, dw_max=6.0), dict(du_max=1.0, dw_max=6.0)),
        (Firmware(u_max=0.9, w_max=3.0), dict(u_max=0.9, w_max=3.0)),
        (Firmware(delay=1, u_max=0.9, du_max=1.0), dict(delay=1, u_max=0.9, du_max=1.0)),
    ],
)
def test_planted_limits_are_found_within_ten_percent_and_no_others(tmp_path, capsys, planted,
                                                                   found):  # fmt: skip
    res, printed = _fit(tmp_path, capsys, planted, excite.load_excite(CONFIGS / "identify.toml"))
    for k, v in dict(res["limits"], delay=res["delay"]).items():
        if k in found:
            assert v == pytest.approx(found[k], rel=0.1), (k, v)
        else:
            assert not v, (k, v)
    assert "firmware limits" in printed


def test_validation_is_the_free_run_over_the_second_log_by_hand(tmp_path, capsys):
    """--validate LOG2: the fitted model run free over all of LOG2 from its first measured
    velocity, RMSE and share of RMS per channel; a LOG2 of another period is refused."""
    other = identify.synthetic_log(THETA, excite.validation_commands(SHORT), noise=NOISE, seed=2)
    path = write_log(tmp_path / "val.csv", other)
    bad = write_log(tmp_path / "bad.csv", dict(other, t=other["t"] * 2))
    assert main(["identify", str(path), "--validate", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "T_s = 0.1 s" in capsys.readouterr().err and not (tmp_path / "x").exists()
    res, printed = _fit(tmp_path, capsys, None, SHORT, "--validate", str(path))
    assert f"validation on {path}" in printed
    v = np.stack([other["u"], other["w"]], 1)
    c = np.stack([other["u_ref"], other["w_ref"]], 1)[:-1]
    sim = np.asarray(identify.simulate(jnp.asarray(res["step2"]["theta"]), jnp.asarray(v[0]),
                                       jnp.asarray(c), 0.05, 10))  # fmt: skip
    for i, ch in enumerate(("u", "w")):
        rmse = np.sqrt(np.mean((sim[:, i] - v[:, i]) ** 2))
        assert res["validation"][ch]["rmse"] == pytest.approx(rmse, rel=1e-6)  # the CSV: 9 digits
        assert res["validation"][ch]["of_rms"] == pytest.approx(
            rmse / np.sqrt(np.mean(v[:, i] ** 2)), rel=1e-6)  # fmt: skip
        assert rmse < 1.5 * NOISE[i]  # the right model, on another kind of signal


def test_a_planted_dead_zone_is_warned_and_a_clean_log_is_quiet():
    """ω_ref within ±0.4 rad/s moves nothing and beyond it moves the robot as ω_ref − 0.4:
    the small-command bins of ω's residual are flagged, u's and a clean log's are not."""
    cmds = excite.commands(excite.load_excite(CONFIGS / "identify.toml"))
    w = cmds["w_ref"]
    dead = dict(cmds, w_ref=np.where(np.abs(w) < 0.4, 0.0, w - 0.4 * np.sign(w)))
    log = dict(identify.synthetic_log(THETA, dead, noise=NOISE, seed=1), w_ref=w, Ts=0.05)
    split = len(w) * 4 // 5
    found = F.dead_zone(log, Firmware(), split, 3)
    assert found["u"] is None and found["w"]["share"] > 0.5 and found["w"]["below"] < 1.0
    line = identify._dead_zone(found)
    assert len(line) == 1 and line[0].startswith("warning: ω's small commands (|w_ref| ≤ ")
    clean = dict(identify.synthetic_log(THETA, cmds, noise=NOISE, seed=1), Ts=0.05)
    assert F.dead_zone(clean, Firmware(), split, 3) == {"u": None, "w": None}
    assert identify._dead_zone({"u": None, "w": None}) == []


@pytest.mark.slow  # a tuning through the whole loop
def test_a_tuned_run_beyond_the_identified_envelope_is_warned_once(tmp_path, capsys):
    """tune's run with the tuned values says in one line where it leaves the envelope, and
    tune.json holds where; without an envelope it says nothing."""
    text = identify.platform_toml(PIONEER["laser"], "a log", envelope=dict(u=0.2, w=0.5, du=9,
                                                                           dw=9))  # fmt: skip
    (tmp_path / "platform.toml").write_text(text)
    argv = ["tune", str(CONFIGS / "tune.toml"), "--set", "tune.steps=1", "--set",
            "sim.duration=3", "--set", "network.warmup=20", "--quiet", "--out"]  # fmt: skip
    assert main([*argv, str(tmp_path / "t"), "--platform", str(tmp_path / "platform.toml")]) == 0
    out = capsys.readouterr().out
    assert out.count("warning:") == 1 and "the run with the tuned values takes" in out
    assert json.loads((tmp_path / "t" / "tune.json").read_text())["envelope"]["outside"]
    assert main([*argv, str(tmp_path / "q")]) == 0
    assert "warning" not in capsys.readouterr().out
    assert "envelope" not in json.loads((tmp_path / "q" / "tune.json").read_text())
