"""`[identify] model = "pi"` (wmrjax/studies/identify_pi.py): the pi platform fitted to a log,
on a log planted by the pi platform itself, and the integral the log gives checked by hand."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from wmrjax.studies import excite, identify_pi
from wmrjax.studies.identify_settings import IdentifySection

BODY = (9.5, 0.0975, 0.165)
TRUE = dict(inertia=0.23, com_offset=-0.048, kp=0.165, torque_limit=1.5, integral=1.0,
            scrub_torque=1.0, scrub_rate=0.3)  # fmt: skip


def _planted(duration=60.0, firmware=None):
    """A log of the pi platform with TRUE under identify's excitation, from rest; `firmware`
    (an `identify_firmware.Firmware`) acts on the commands first, the log keeps those sent."""
    from wmrjax.studies import identify_firmware as F

    cmds = excite.commands(excite.ExciteSection(duration=duration, block=10.0))
    Ts = float(cmds["t"][1] - cmds["t"][0])
    P = identify_pi.platform(jnp.asarray([TRUE[k] for k in identify_pi.NAMES]), BODY)
    rest = np.zeros(len(cmds["t"]))
    a = F.acted(dict(cmds, u=rest, w=rest, Ts=Ts), firmware or F.Firmware())
    c = jnp.asarray(np.stack([a["u_ref"], a["w_ref"]], 1))
    v = identify_pi.simulate(P, jnp.zeros(2), jnp.zeros(2), c[:-1], Ts, 10)
    v = np.concatenate([np.zeros((1, 2)), np.asarray(v)])
    return dict(t=cmds["t"], u_ref=cmds["u_ref"], w_ref=cmds["w_ref"], u=v[:, 0], w=v[:, 1], Ts=Ts)


def test_the_integral_the_log_gives_is_summed_and_bounded_by_hand():
    log = _planted(20.0)
    P = identify_pi.platform(jnp.asarray([TRUE[k] for k in identify_pi.NAMES]), BODY)
    v, c = (np.stack([log[a], log[b]], 1) for a, b in (("u", "w"), ("u_ref", "w_ref")))
    xi = np.asarray(identify_pi.integrals(P, jnp.asarray(v), jnp.asarray(c), log["Ts"]))
    m, R, L = BODY
    reach, x = 1.5 / (0.165 * 1.0), np.zeros(2)
    for k in range(len(v)):
        np.testing.assert_allclose(xi[k], x, rtol=1e-12, atol=1e-15)
        e = c[k] - v[k]
        x = np.clip(x + np.array([e[0] + L * e[1], e[0] - L * e[1]]) / R * log["Ts"], -reach, reach)


def test_the_planted_log_is_its_own_free_run():
    """The platform that made the log runs free over it without error: the free run starts
    where the log does, with the loop's integral the log gives."""
    log = _planted(20.0)
    h = identify_pi.free_run(TRUE, BODY, log, 100, 10)
    assert h["u"]["rmse"] < 1e-9 and h["w"]["rmse"] < 1e-9


@pytest.mark.slow
def test_a_planted_pi_platform_is_recovered():
    """Noise-free, from identify's start: 200 Adam steps leave the fit short of the planted
    platform, and Levenberg–Marquardt finishes it, each parameter to 1e-9 (a to 1e-12 m); the
    σ of an exact fit vanish, and the bootstrap's draws are the fit itself."""
    from wmrjax.studies.identify_model import DRAWS

    log = _planted()
    split = len(log["t"]) * 4 // 5
    spec = dataclasses.replace(IdentifySection(), steps=200, robot=BODY)
    theta = (0.3, 0.3, 0.0, 1.0, 0.0, 1.0)  # a velocity-input start: τ = 0.3 s
    found = identify_pi.fit(log, split, spec, BODY, theta)
    assert found["loss_descent"] > 1e-6 > 1e-20 > found["loss"]
    for k, v in TRUE.items():
        got = found["params"][k]
        assert (abs(got - v) < 1e-12) if k == "com_offset" else got == pytest.approx(v, rel=1e-9), k
    assert max(found["std"] + found["std_bootstrap"]) < 1e-12
    truth = [TRUE[k] for k in identify_pi.NAMES]
    assert len(found["draws"]) == DRAWS
    np.testing.assert_allclose(found["draws"], [truth] * DRAWS, rtol=1e-9, atol=1e-12)


def test_the_pi_file_and_the_config_predict_builds_are_the_same_platform(tmp_path):
    """What identify writes (platform.toml, read back with --platform) and what predict runs
    (`on_config`) hold the same pi platform: the log's command limits, the ramps its own fit
    kept, none of the velocity-input fit's."""
    from helpers import CONFIGS

    from wmrjax import config as C

    body = dict(zip(("mass", "wheel_radius", "half_axle"), BODY))
    found = dict(params=TRUE, body=body, ramps=dict(du_max=2.0, dw_max=None))
    limits = dict(u_max=1.1, w_max=None, du_max=3.0, dw_max=None)  # the velocity-input fit's
    path = tmp_path / "platform.toml"
    path.write_text(identify_pi.platform_toml(found, limits, "a log", path))
    base = CONFIGS / "table1_pioneer3dx.toml"
    read = C.load(base, platform=path)
    built = identify_pi.on_config(C.load(base), found, limits)
    for sec in C.PLATFORM_SECTIONS:
        assert getattr(read, sec) == getattr(built, sec), sec
    assert read.platform.kind == "pi" and read.platform.u_max == 1.1
    assert read.platform.du_max == 2.0 and read.platform.w_max == 5.236  # the config's
    assert read.robot.scrub == (1.0, 0.3) and read.velocity_loop.integral == 1.0


@pytest.mark.slow
def test_identify_with_the_pi_model_writes_a_pi_platform_that_runs(tmp_path, capsys):
    """`[identify] model = "pi"` on the planted log: the printout is its folder's, read back;
    platform.toml is the pi platform, near the planted one, and `run --platform` takes it."""
    import json

    from helpers import CONFIGS, write_log

    from wmrjax.cli import main
    from wmrjax.studies import identify

    path = write_log(tmp_path / "log.csv", _planted())
    (tmp_path / "s.toml").write_text('[identify]\nmodel = "pi"\nrobot = [9.5, 0.0975, 0.165]\n')
    out = tmp_path / "id"
    assert main(["identify", str(path), "--out", str(out), "--settings", str(tmp_path / "s.toml"),
                 "--quiet"]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert identify.report(identify.IdentifyResult.read(out)) + "\n" == printed
    assert "the pi platform (its body given: m 9.5 kg" in printed and "held out, pi:" in printed
    pi = json.loads((out / "identify.json").read_text())["pi"]
    assert pi["params"]["scrub_torque"] == pytest.approx(TRUE["scrub_torque"], rel=0.2)
    assert 'kind = "pi"' in (out / "platform.toml").read_text()
    argv = ["run", str(CONFIGS / "table1_pioneer3dx.toml"), "--quiet", "--no-figure",
            "--platform", str(out / "platform.toml"), "--out", str(tmp_path / "r"),
            "--set", "sim.duration=3"]  # fmt: skip
    assert main(argv) == 0


@pytest.mark.slow
def test_a_setpoint_ramp_is_kept_only_where_it_cuts_the_pi_fits_loss():
    """The firmware step's ramps (du_max, dω_max) go into the pi platform where the log has
    them, and not where they only distort a log without one."""
    from wmrjax.studies import identify_firmware as F

    fw = F.Firmware(du_max=1.0, dw_max=4.0)
    spec = dataclasses.replace(IdentifySection(), robot=BODY)
    theta = (0.3, 0.3, 0.0, 1.0, 0.0, 1.0)
    for log, kept in ((_planted(30.0, fw), True), (_planted(30.0), False)):
        found = identify_pi.identified(log, fw, len(log["t"]) * 4 // 5, spec, theta)
        assert (found["ramps"] == dict(du_max=1.0, dw_max=4.0)) == kept, found["ramps"]
