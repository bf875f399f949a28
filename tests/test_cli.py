"""The CLI: a run writes its four files; every kind of bad input exits 2 with one clear line."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import CONFIGS

from wmrjax.cli import main

BASE = (CONFIGS / "linear.toml").read_text()


def test_run_writes_metrics_log_config_and_figure(tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        main(["run", str(CONFIGS / "linear.toml"), "--out", str(out), "--set", "sim.duration=5"])
        == 0
    )
    printed = capsys.readouterr().out
    assert "MSE" in printed and "SMC_u" in printed
    m = json.loads((out / "metrics.json").read_text())
    for k in ["mse", "rmse", "max_error", "smc_u", "smc_w", "final_gains"]:
        assert k in m
    log = np.load(out / "log.npz")
    assert log["s"].shape == (50, 5) and log["v_c"].shape == (50, 2)
    e = np.hypot(log["s"][:, 0] - log["q_r"][:, 0], log["s"][:, 1] - log["q_r"][:, 1])
    np.testing.assert_allclose(m["mse"], np.mean(e**2), rtol=1e-12)
    c = json.loads((out / "config.json").read_text())
    assert c["config"]["sim"]["duration"] == 5.0
    assert c["provenance"]["jax"] and c["provenance"]["wmrjax"]
    assert (out / "run.png").stat().st_size > 10_000


BAD = {
    "missing file": (None, "no such file"),
    "toml syntax": ("[robot\nmass = 1", "TOML syntax error"),
    "unknown section": (BASE + "\n[robott]\nmass = 1\n", "[robott]: unknown section"),
    "unknown key": (BASE.replace("mass = 14.0", "mas = 14.0"), "[robot] mas: unknown key"),
    "wrong type": (
        BASE.replace("mass = 14.0", 'mass = "heavy"'),
        "[robot] mass: expected a finite number",
    ),
    "vector length": (
        BASE.replace("kp = [140.0, 4.4]", "kp = [140.0]"),
        "[velocity_loop] kp: expected a list of 2 finite numbers",
    ),
    "mass": (BASE.replace("mass = 14.0", "mass = 0.0"), "[robot] mass: expected a positive"),
    "inertia": (BASE.replace("inertia = 0.4", "inertia = -1.0"), "[robot] inertia: expected a pos"),
    "wheel radius": (
        BASE.replace("wheel_radius = 0.0746", "wheel_radius = 0"),
        "[robot] wheel_radius: expected a positive",
    ),
    "half axle": (
        BASE.replace("half_axle = 0.165", "half_axle = -0.165"),
        "[robot] half_axle: expected a positive",
    ),
    "period": (
        BASE.replace("control_period = 0.1", "control_period = 0.0"),
        "[sim] control_period: expected a positive",
    ),
    "duration": (
        BASE.replace("duration = 30.0", "duration = -3.0"),
        "[sim] duration: expected a positive",
    ),
    "substeps": (BASE.replace("substeps = 10", "substeps = 0"), "[sim] substeps: expected a pos"),
    "substeps type": (
        BASE.replace("substeps = 10", "substeps = 2.5"),
        "[sim] substeps: expected an integer",
    ),
    "kind": (BASE.replace('kind = "linear"', 'kind = "spiral"'), "[reference] kind: expected one"),
    "integrator": (
        BASE.replace('integrator = "rk4"', 'integrator = "rk45"'),
        "[sim] integrator: expected one of 'rk4', 'euler'",
    ),
    "kind key": (
        BASE.replace("heading = 0.5235987755982988", "radius = 2.0"),
        "[reference] radius: not a key of kind 'linear'",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line_and_writes_nothing(case, tmp_path, capsys):
    text, message = BAD[case]
    assert text != BASE  # the edit found its text in the config (a stale edit tests nothing)
    path = tmp_path / "bad.toml"
    if text is not None:
        path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and message in err, err
    assert not out.exists()


def test_bad_override_and_existing_results_are_kept(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("earlier results")
    assert (
        main(["run", str(CONFIGS / "linear.toml"), "--out", str(out), "--set", "sim.substeps=-1"])
        == 2
    )
    assert "--set sim.substeps=-1" in capsys.readouterr().err
    assert (out / "metrics.json").read_text() == "earlier results"
    assert main(["run", str(CONFIGS / "linear.toml"), "--set", "substeps"]) == 2
    assert "expected section.key=value" in capsys.readouterr().err


def test_no_traceback_from_the_console_script(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "wmrjax.cli", "run", str(tmp_path / "nope.toml")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "nope.toml: no such file" in p.stderr


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--help"])
    assert e.value.code == 0
    h = capsys.readouterr().out
    for opt in ["--out", "--set", "--no-figure", "config"]:
        assert opt in h


def test_a_diverging_run_says_when_and_exits_3(tmp_path, capsys):
    """A 0.1 g robot under the PD loop blows up in the first period: the run says so, writes
    status = diverged and diverged_at in strict JSON (null for the undefined metrics)."""
    out = tmp_path / "out"
    argv = ["run", str(CONFIGS / "linear.toml"), "--out", str(out), "--no-figure"]
    assert main([*argv, "--set", "robot.mass=1e-4", "--set", "sim.duration=5"]) == 3
    assert "diverged at t = 0.1 s" in capsys.readouterr().out

    def refuse(c):
        raise ValueError(f"not JSON: {c}")

    m = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
    assert m["status"] == "diverged" and m["diverged_at"] == 0.1 and m["mse"] is None
    assert main([*argv, "--set", "sim.duration=5"]) == 0
    m = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
    assert m["status"] == "ok" and m["diverged_at"] is None and m["mse"] > 0


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o077, 0o600)])
def test_files_follow_the_umask(tmp_path, umask, mode):
    from wmrjax import io

    old = os.umask(umask)
    try:
        io.write_json(tmp_path / "a.json", {"x": float("nan")})
        io.write_npz(tmp_path / "b.npz", {"x": np.zeros(2)})
    finally:
        os.umask(old)
    for f in ("a.json", "b.npz"):
        assert (tmp_path / f).stat().st_mode & 0o777 == mode
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": None}


@pytest.mark.slow
def test_bad_device_counts_in_the_environment_are_one_line(tmp_path):
    for env in ({"WMRJAX_CPU_DEVICES": "abc"}, {"WMRJAX_CPU_DEVICES": "0"},
                {"JAX_NUM_CPU_DEVICES": "0"}):  # fmt: skip
        p = subprocess.run(
            [sys.executable, "-m", "wmrjax.cli", "keys"],
            env={**os.environ, **env}, capture_output=True, text=True, timeout=300, cwd=tmp_path,
        )  # fmt: skip
        name = next(iter(env))
        assert p.returncode == 2 and p.stderr.startswith(f"wmrjax: error: {name}"), p.stderr
        assert p.stderr.count("\n") == 1 and not p.stdout


def test_configs_lists_the_shipped_files_and_copies_them_once(tmp_path, capsys):
    assert main(["configs"]) == 0
    listed = capsys.readouterr().out
    assert "table1.toml" in listed and "sweep_eta_gamma.toml" in listed
    dest = tmp_path / "mine"
    assert main(["configs", "--copy", str(dest)]) == 0
    shipped = sorted(p.name for p in CONFIGS.glob("*.toml"))
    assert sorted(p.name for p in dest.iterdir()) == shipped
    assert (dest / "table1.toml").read_bytes() == (CONFIGS / "table1.toml").read_bytes()
    capsys.readouterr()
    (dest / "table1.toml").write_text("# mine\n")
    assert main(["configs", "--copy", str(dest)]) == 2  # nothing is overwritten
    err = capsys.readouterr().err
    assert err.startswith("wmrjax: error: ") and err.count("\n") == 1 and "already exists" in err
    assert (dest / "table1.toml").read_text() == "# mine\n"
