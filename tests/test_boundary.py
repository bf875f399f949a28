"""The library boundary: importing wmrjax changes no global setting; float64 needs setup()."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CLEAN = {"JAX_PLATFORMS": "cpu", "PATH": "/usr/bin:/bin"}


def _py(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code],
        env=CLEAN,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def test_import_changes_nothing_global():
    p = _py(
        "import matplotlib, jax\n"
        "before = (jax.config.jax_enable_x64, matplotlib.get_backend())\n"
        "import wmrjax, wmrjax.plots, wmrjax.cli, wmrjax.studies.sweep\n"
        "after = (jax.config.jax_enable_x64, matplotlib.get_backend())\n"
        "assert before == after, (before, after)\n"
        "assert len(jax.devices()) == 1, jax.devices()\n"
        "print('ok')"
    )
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr[-2000:]


def test_float64_config_without_x64_is_one_clear_error():
    p = _py(
        "import wmrjax\n"
        "cfg = wmrjax.load('configs/sinusoid.toml')\n"
        "try:\n"
        "    wmrjax.to_problem(cfg)\n"
        "except wmrjax.ConfigError as e:\n"
        "    print('refused:', e)\n"
    )
    assert "refused:" in p.stdout and "wmrjax.setup()" in p.stdout, p.stdout + p.stderr[-2000:]


def test_setup_turns_on_float64_and_devices():
    p = _py(
        "import jax, wmrjax\n"
        "print(wmrjax.setup(cpu_devices=3))\n"
        "assert jax.config.jax_enable_x64 and len(jax.devices()) == 3\n"
        "print('ok')"
    )
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr[-2000:]
