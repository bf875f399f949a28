"""Bad input of every class (issue 10, sections 2–4 and 7): one line naming the file, the key
and what was expected, exit 2, before any computation, with nothing written."""

import math
import os
import re
import shutil

import pytest
from helpers import CONFIGS
from helpers import refused as _refused
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmrjax import config as C
from wmrjax.cli import main

LINEAR = str(CONFIGS / "linear.toml")


def _file(tmp_path, name="afile"):
    p = tmp_path / name
    p.write_text("x")
    return p


def _dangling(t):
    (t / "gone").symlink_to(t / "nowhere")
    return t / "gone"


def _folder(p):
    p.mkdir()
    return p


OUT_CASES = {
    "out is a file": (lambda t: ["--out", str(_file(t))], "is a file"),
    "out under a file": (lambda t: ["--out", str(_file(t) / "sub")], "which is a file"),
    "out name too long": (lambda t: ["--out", str(t / ("n" * 300))], "too long"),
    "out a link to nothing": (lambda t: ["--out", str(_dangling(t))], "symbolic link to nothing"),
}
COMMANDS = {
    "run": ["run", LINEAR],
    "table1": ["table1"],
    "jacobians": ["jacobians", LINEAR],
    "sweep": ["sweep", str(CONFIGS / "sweep_eta_gamma.toml")],
    "tune": ["tune", str(CONFIGS / "tune.toml")],
    "robustness": ["robustness", str(CONFIGS / "robustness.toml")],
    "calibrate": ["calibrate", str(CONFIGS / "calibrate.toml")],
    "figures": ["figures"],
    "claims": ["claims"],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("case", OUT_CASES)
def test_bad_out_refused_before_compute(command, case, tmp_path, monkeypatch, capsys):
    args, expect = OUT_CASES[case]
    _refused([*COMMANDS[command], *args(tmp_path)], tmp_path, monkeypatch, capsys, expect)


def test_symlink_loop_refused(tmp_path, monkeypatch, capsys):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    _refused(
        ["run", LINEAR, "--out", str(tmp_path / "a" / "x")], tmp_path, monkeypatch, capsys, "--out"
    )


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_out_refused(tmp_path, monkeypatch, capsys):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    _refused(["run", LINEAR, "--out", str(ro / "x")], tmp_path, monkeypatch, capsys, "not writable")


FIGURE_CASES = {
    "unsupported extension": (lambda t: str(t / "f.xyz"), "unsupported format"),
    "no extension": (lambda t: str(t / "f"), "unsupported format"),
    "under a file": (lambda t: str(_file(t) / "f.png"), "which is a file"),
    "a folder": (lambda t: str(_folder(t / "f.png")), "is a folder"),
}


@pytest.mark.parametrize("command", ["run", "sweep", "robustness", "calibrate"])
@pytest.mark.parametrize("case", FIGURE_CASES)
def test_bad_figure_refused_before_compute(command, case, tmp_path, monkeypatch, capsys):
    path, expect = FIGURE_CASES[case]
    argv = [*COMMANDS[command], "--out", str(tmp_path / "o"), "--figure", path(tmp_path)]
    _refused(argv, tmp_path, monkeypatch, capsys, expect)


def test_an_existing_figure_is_replaced_not_refused(tmp_path):
    from wmrjax import io

    old = tmp_path / "f.png"
    old.write_bytes(b"an older figure")
    io.check_figure(old)  # a rerun writing the same figure again is allowed


def test_default_folder_cannot_escape_results(tmp_path, monkeypatch, capsys):
    cfg = tmp_path / "...toml"
    cfg.write_text((CONFIGS / "linear.toml").read_text())
    _refused(["run", str(cfg)], tmp_path, monkeypatch, capsys, "name one with --out")


SET_CASES = {
    "mass inf": ("robot.mass=inf", "[robot] mass: expected a finite number"),
    "mass nan": ("robot.mass=nan", "[robot] mass: expected a finite number"),
    "kp inf": ("velocity_loop.kp=[inf, 4.4]", "[velocity_loop] kp: expected a list of 2 finite"),
    "eta inf": ("adaptation.eta=[inf, 1.0, 1.0]", "[adaptation] eta"),
    "heading inf": ("reference.heading=-inf", "[reference] heading"),
    "heading beyond exact": ("reference.heading=1e18", "[reference] heading: expected a heading"),
    "pose beyond exact": ("sim.initial_pose=[0.0, 0.0, 2e6]", "[sim] initial_pose: expected a"),
    "com offset inf": ("robot.com_offset=inf", "[robot] com_offset"),
    "nominal mass inf": ("dynamic_nn.nominal_mass=inf", "[dynamic_nn] nominal_mass"),
    "learning rate inf": ("network.learning_rate=inf", "[network] learning_rate"),
    "tune weight inf": ("tune.weight_smc_u=inf", "[tune] weight_smc_u"),
    "duration inf": ("sim.duration=inf", "[sim] duration"),
    "seed 2^32": ("network.seed=4294967296", "[network] seed: expected a seed in [0, 2^32)"),
    "seed huge": ("network.seed=99999999999999999999", "[network] seed"),
    "integer as float": ("tune.steps=1.0", "[tune] steps: expected an integer"),
    "disturbance start after end": ("disturbance.start=5.0", "[disturbance] end: expected"),
    "duration too long": ("sim.duration=1e12", "[sim] duration"),
    "log beyond memory": ("sim.duration=1e9", "of memory"),
    "substeps beyond memory": ("sim.substeps=10000000000", "[sim] substeps: needs about"),
    "a 300-digit duration": ("sim.duration=1e300", "1e+301 periods (+ 0 warm-up)"),
}


@pytest.mark.parametrize("case", SET_CASES)
def test_bad_value_refused(case, tmp_path, monkeypatch, capsys):
    s, expect = SET_CASES[case]
    argv = ["run", LINEAR, "--out", str(tmp_path / "o"), "--set", s]
    _refused(argv, tmp_path, monkeypatch, capsys, expect)


def test_tuning_a_key_without_effect_refused(tmp_path, monkeypatch, capsys):
    argv = ["tune", str(CONFIGS / "tune.toml"), "--out", str(tmp_path / "o")]
    argv += ["--set", 'tune.params=["adaptation.eta"]', "--set", "adaptation.enabled=false"]
    _refused(argv, tmp_path, monkeypatch, capsys, "[tune] params: adaptation.eta has no effect")


def test_tuning_the_wheel_radius_without_a_torque_limit_refused(tmp_path, monkeypatch, capsys):
    argv = ["tune", str(CONFIGS / "tune.toml"), "--out", str(tmp_path / "o")]
    argv += ["--set", 'tune.params=["robot.wheel_radius"]']
    _refused(argv, tmp_path, monkeypatch, capsys, "robot.wheel_radius has no effect without")


def _study_file(tmp_path, name, text):
    for f in CONFIGS.glob("*.toml"):
        (tmp_path / f.name).write_text(f.read_text())
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _line(text, key, value):
    """text with the line `key = ...` set to `key = value`."""
    assert re.search(rf"^{key} = ", text, re.M)
    return re.sub(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)


ROBUSTNESS = (CONFIGS / "robustness.toml").read_text()
SWEEP = (CONFIGS / "sweep_eta_gamma.toml").read_text()
FILE_CASES = {
    "robustness samples float": (
        "robustness",
        _line(ROBUSTNESS, "samples", "4.0"),
        "[robustness] samples: expected an integer",
    ),
    "robustness samples inf": (
        "robustness",
        _line(ROBUSTNESS, "samples", "inf"),
        "[robustness] samples: expected an integer",
    ),
    "robustness samples beyond memory": (
        "robustness",
        _line(ROBUSTNESS, "samples", "1000000000000"),
        "[robustness] samples",
    ),
    "robustness no network seed": (
        "robustness",
        _line(ROBUSTNESS, "network_seeds", "0"),
        "[robustness] network_seeds: expected a positive number",
    ),
    "robustness zero mass range": (
        "robustness",
        _line(ROBUSTNESS, "mass", "[0.0, 0.0]"),
        "[uncertainty] mass: expected [low, high] with a positive low end",
    ),
    "robustness bad set names the study file": (
        "robustness",
        _line(ROBUSTNESS, "set", '["robot.mass=-1"]'),
        "robustness_case.toml: [robustness] set",
    ),
    "sweep inf value": (
        "sweep",
        SWEEP.replace("values = [", "values = [inf, ", 1),
        "expected a list of 3 finite numbers",
    ),
    "sweep member with start > end": (
        "sweep",
        SWEEP + '\n[[axis]]\nkey = "disturbance.start"\nvalues = [0.0, 1.0]\n',
        "member 1 breaks the config's check: expected disturbance start ≤ end",
    ),
    "sweep member with gains out of bounds": (
        "sweep",
        SWEEP + '\n[[axis]]\nkey = "controller.gains[1]"\nvalues = [120.0, 2000.0]\n',
        "expected gains within [gain_min, gain_max], got [1.0, 2000.0, 3.0]",
    ),
    "sweep seed 2^32": (
        "sweep",
        SWEEP + '\n[[axis]]\nkey = "network.seed"\nvalues = [4294967296, 4294967297]\n',
        "a seed in [0, 2^32)",
    ),
}


@pytest.mark.parametrize("case", FILE_CASES)
def test_bad_study_file_refused(case, tmp_path, monkeypatch, capsys):
    command, text, expect = FILE_CASES[case]
    path = _study_file(tmp_path, f"{command}_case.toml", text)
    _refused([command, path, "--out", str(tmp_path / "o")], tmp_path, monkeypatch, capsys, expect)


def test_huge_sweep_refused_before_the_manifest(tmp_path, monkeypatch, capsys):
    axes = "".join(
        f'\n[[axis]]\nkey = "{k}"\nvalues = [{", ".join(str(1.0 + i) for i in range(1000))}]\n'
        for k in ("adaptation.eta", "robot.mass", "robot.inertia")
    )
    text = '[sweep]\nbase = "table1.toml"\nmode = "grid"\n' + axes
    path = _study_file(tmp_path, "sweep_huge.toml", text)
    argv = ["sweep", path, "--out", str(tmp_path / "o")]
    _refused(argv, tmp_path, monkeypatch, capsys, "1e+09 members need")


# Property: every number of every key is checked finite (unless the key takes inf) and every
# integer is an integer, whichever key a new section adds.
NUMERIC = [k for k, m in C.KEYS.items() if m["kind"] in ("float", "vec", "int")]
BAD_NUMBERS = st.sampled_from([math.inf, -math.inf, math.nan])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(NUMERIC), bad=BAD_NUMBERS, half=st.booleans())
def test_every_numeric_key_refuses_non_finite_and_non_integers(name, bad, half):
    meta = C.KEYS[name]
    section, field = name.split(".", 1)
    if meta["kind"] == "int":
        value = 1.5 if half else 2**70 if math.isnan(bad) else bad
    elif meta["kind"] == "vec":
        value = [bad] * (3 if meta["length"] == C.PER_GAIN else meta["length"])
    else:
        value = bad
    each = value if isinstance(value, list) else [value]
    if meta.get("inf_ok") and all(isinstance(v, float) and math.isinf(v) and v > 0 for v in each):
        return  # a torque limit, a disturbance end or the wheels' accelerations may be inf
    raw = {"reference": {"kind": "circle", "speed": 1.0, "radius": 1.0}}
    raw.setdefault(section, {})[field] = value
    with pytest.raises(C.ConfigError, match=rf"\[{section}\] {field}: expected"):
        C.from_dict(raw, "prop.toml")


@settings(max_examples=60, deadline=None)
@given(
    start=st.floats(0, 100, allow_nan=False),
    end=st.one_of(st.floats(0, 100, allow_nan=False), st.just(math.inf)),
)
def test_a_disturbance_window_is_accepted_exactly_when_start_le_end(start, end):
    raw = {
        "reference": {"kind": "circle", "speed": 1.0, "radius": 1.0},
        "disturbance": {"start": start, "end": end},
    }
    if start <= end:
        assert C.from_dict(raw, "prop.toml").disturbance.end == end
    else:
        with pytest.raises(C.ConfigError, match=r"\[disturbance\] end: expected"):
            C.from_dict(raw, "prop.toml")


@pytest.mark.parametrize(
    "argv, expect",
    [
        # a fixed-gain config is no Table 1: its "adaptive" run would be the fixed one
        (["table1", str(CONFIGS / "sinusoid.toml"), "--no-study"], "[adaptation] enabled"),
        (
            ["table1", str(CONFIGS / "table1.toml"), "--set", "adaptation.enabled=false"],
            "[adaptation] enabled",
        ),
        # one --set is one assignment: a newline would hide the second one
        (["run", LINEAR, "--set", "sim.duration=2\nrobot.mass=0"], "one assignment on one line"),
        (["run", LINEAR, "--set", "sim.dura\x00tion=2"], "without control characters"),
        (["run", LINEAR, "--set", "reference.kind=[1]"], "[reference] kind"),
        (["run", LINEAR, "--set", "sim.duration=" + "[" * 3000], "nested too deeply"),
        # a number float32 cannot hold would run as inf
        (["run", LINEAR, "--set", "sim.dtype=float32", "--set", "robot.mass=1e300"], "float32"),
        (["run", LINEAR, "--set", "sim.initial_pose=[" + "1," * 10**6 + "1]"], "characters)"),
        # a tanh output is bounded: the literal reading's absolute pose is not
        (
            ["run", LINEAR, "--set", "network.output=tanh", "--set", "network.inputs=command"],
            "[network] output: expected 'linear'",
        ),
    ],
)
def test_mislabelled_or_garbled_input_is_refused(argv, expect, tmp_path, monkeypatch, capsys):
    _refused([*argv, "--out", str(tmp_path / "o")], tmp_path, monkeypatch, capsys, expect)


def test_an_empty_out_is_refused(tmp_path, monkeypatch, capsys):
    _refused(["run", LINEAR, "--out", ""], tmp_path, monkeypatch, capsys, "--out '': expected")
    _refused(["table1", "--out", " "], tmp_path, monkeypatch, capsys, "--out '': expected")


def test_deep_toml_and_a_fifo_config_are_refused(tmp_path, monkeypatch, capsys):
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    _refused(["run", str(deep)], tmp_path, monkeypatch, capsys, "nested too deeply")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    _refused(["run", str(fifo)], tmp_path, monkeypatch, capsys, "not a regular file")


def test_a_run_folder_holds_one_run(tmp_path, monkeypatch, capsys):
    """A folder holding files no run writes is refused; a run's folder is replaced whole, so a
    rerun without a figure leaves no figure of the run before it."""
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    _refused(["run", LINEAR, "--out", str(other)], tmp_path, monkeypatch, capsys, "notes.txt")
    monkeypatch.undo()
    out = tmp_path / "run"
    sets = ["--set", "sim.duration=0.5"]
    assert main(["run", LINEAR, *sets, "--out", str(out)]) == 0
    assert (out / "run.png").exists()
    assert main(["run", LINEAR, *sets, "--no-figure", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "log.npz", "metrics.json"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_distributed_and_calibrate_options_refused_in_one_line(tmp_path, monkeypatch, capsys):
    sweep = str(CONFIGS / "sweep_eta_gamma.toml")
    peers = ["--distributed", "--num-processes", "2", "--process-id", "1", "--timeout", "2"]
    cases = [
        (["sweep", sweep, "--distributed", "--num-processes", "0", "--process-id", "0",
          "--coordinator", "127.0.0.1:1"], "--num-processes 0: expected a positive integer"),
        (["sweep", sweep, *peers, "--coordinator", "127.0.0.1:99999"], "a port 1 … 65535"),
        (["sweep", sweep, *peers, "--coordinator", "127.0.0.1:1"], "no coordinator answered"),
    ]  # fmt: skip
    for argv, expect in cases:
        _refused([*argv, "--out", str(tmp_path / "o")], tmp_path, monkeypatch, capsys, expect)
    shutil.copytree(CONFIGS, tmp_path / "configs")  # the calibration names its base config
    one = tmp_path / "configs" / "one_eta.toml"
    text = (CONFIGS / "calibrate.toml").read_text()
    one.write_text(re.sub(r"(?m)^etas = .*$", "etas = [1.0]", text))
    argv = [
        "calibrate",
        str(one),
        "--figure",
        str(tmp_path / "c.png"),
        "--out",
        str(tmp_path / "c"),
    ]
    _refused(argv, tmp_path, monkeypatch, capsys, "two or more values")


def test_a_study_folder_damaged_inside_refused_before_compute(tmp_path, monkeypatch, capsys):
    """calibrate's last sweep and robustness's folder are checked before the first runs."""
    from wmrjax.studies import calibrate

    cal = calibrate.load(CONFIGS / "calibrate.toml")
    ts, T = cal.cells[-1][:2]
    (tmp_path / "c" / "predict" / f"Ts{ts:g}_T{T:g}" / "results.npz").mkdir(parents=True)
    argv = ["calibrate", str(CONFIGS / "calibrate.toml"), "--out", str(tmp_path / "c")]
    _refused(argv, tmp_path, monkeypatch, capsys, "results.npz is a folder")
    _file(_folder(tmp_path / "r"), "notes.txt")
    argv = ["robustness", str(CONFIGS / "robustness.toml"), "--out", str(tmp_path / "r")]
    _refused(argv, tmp_path, monkeypatch, capsys, "which this study does not write")
