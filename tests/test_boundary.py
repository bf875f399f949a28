"""The library boundary: importing wmrjax changes no global setting; float64 needs setup()."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.mark.slow
def test_setup_keeps_the_compilation_cache_where_asked(tmp_path):
    """`setup()` puts JAX's compilation cache in WMRJAX_CACHE, else under XDG_CACHE_HOME; a
    second process loads what the first stored and gets the same numbers; off stores nothing."""
    code = (
        "import jax, jax.numpy as jnp, wmrjax\n"
        "print(wmrjax.setup()['cache'])\n"
        "jax.config.update('jax_persistent_cache_min_compile_time_secs', 0)\n"
        "print(repr(float(jax.jit(lambda x: jnp.sin(x) * jnp.exp(x))(0.3))))\n"
    )

    def py(**env):
        p = subprocess.run(
            [sys.executable, "-c", code],
            env={**CLEAN, **env},
            capture_output=True,
            text=True,
            timeout=120,
            cwd=ROOT,
        )
        assert p.returncode == 0, p.stderr[-2000:]
        return p.stdout.split()

    folder = tmp_path / "mine"
    first, second = py(WMRJAX_CACHE=str(folder)), py(WMRJAX_CACHE=str(folder))
    assert first == second and first[0] == str(folder)
    assert any(f.name.endswith("-cache") for f in folder.iterdir())
    assert py(XDG_CACHE_HOME=str(tmp_path / "xdg"))[0] == str(tmp_path / "xdg" / "wmrjax" / "xla")
    off = py(WMRJAX_CACHE="off", XDG_CACHE_HOME=str(tmp_path / "never"))
    assert off[0] == "None" and off[1] == first[1] and not (tmp_path / "never").exists()


MINE = "--xla_cpu_enable_fast_math=false"  # a flag of the user's own


def test_default_setup_leaves_xla_and_jax_random_as_stock():
    """The default `setup()` adds no XLA flag and registers no lowering: a `jax.random` program
    lowers to the text stock JAX gives it; the CPU tuning does change it (so the test can tell)."""
    code = (
        "import os, jax\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "def draws(k):\n"
        "    return jax.random.uniform(k, (1000,)), jax.random.normal(jax.random.split(k)[1])\n"
        "def text():\n"
        "    jax.clear_caches()\n"
        "    return jax.jit(draws).lower(jax.random.key(7)).as_text()\n"
        "stock = text()\n"
        "import wmrjax\n"
        "wmrjax.setup(cache=False)\n"
        f"assert os.environ.get('XLA_FLAGS') == {MINE!r}, os.environ.get('XLA_FLAGS')\n"
        "assert text() == stock\n"
        "wmrjax.setup(cache=False, cpu_tuning=True)\n"
        "assert text() != stock\n"
        "print('ok')"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], env={**CLEAN, "XLA_FLAGS": MINE}, capture_output=True,
        text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr[-2000:]


@pytest.mark.slow
def test_cpu_tuning_keeps_the_user_s_flags_and_drops_unknown_ones(tmp_path):
    """`setup(cpu_tuning=True)` adds the tuning's flags, except one the user named (kept as set)
    or one this jaxlib refuses (left out with one warning, never a crash); what the jaxlib
    accepts is probed once and remembered in the cache folder."""
    code = (
        "import os, warnings, wmrjax, wmrjax.cpu_tuning as t\n"
        "t.FLAGS = t.FLAGS + ('--xla_cpu_no_such_flag_of_wmrjax=1',)\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    print(wmrjax.setup(cpu_tuning=True)['cpu_devices'])\n"
        "print(len(w), os.environ['XLA_FLAGS'])\n"
        "import jax; jax.devices()"
    )

    def py(**env):
        p = subprocess.run(
            [sys.executable, "-c", code], env={**CLEAN, "WMRJAX_CACHE": str(tmp_path), **env},
            capture_output=True, text=True, timeout=300, cwd=ROOT,
        )  # fmt: skip
        assert p.returncode == 0, p.stderr[-2000:]
        return p.stdout.split()

    devices, warned, *flags = py()
    assert int(devices) == (os.cpu_count() or 1)
    assert warned == "1" and "--xla_cpu_prefer_vector_width=512" in flags
    assert not any("no_such_flag" in f for f in flags)
    assert (tmp_path / "accepted-xla-flags.json").exists()
    _, _, *flags = py(XLA_FLAGS="--xla_cpu_prefer_vector_width=256", WMRJAX_CPU_DEVICES="3")
    assert "--xla_cpu_prefer_vector_width=256" in flags
    assert "--xla_cpu_prefer_vector_width=512" not in flags


@pytest.mark.slow
def test_unrolled_threefry_draws_jax_s_own_bits():
    """The CPU tuning lowers the Threefry hash unrolled: no loop in the program, and every kind
    of draw bit for bit what JAX's own lowering gives."""
    code = (
        "import jax, jax.numpy as jnp, numpy as np, wmrjax\n"
        "wmrjax.setup(cache=False)\n"
        "def draws(k):\n"
        "    return (jax.random.uniform(k, (1000,)), jax.random.normal(k, (7, 3), jnp.float32),\n"
        "            jax.random.key_data(jax.random.split(jax.random.fold_in(k, 3), 5)),\n"
        "            jax.random.bits(k, (4097,), jnp.uint32), jax.random.randint(k, (9,), 0, 99))\n"
        "k = jax.random.key(1234)\n"
        "own = [np.asarray(x) for x in jax.jit(draws)(k)]\n"
        "wmrjax.setup(cache=False, cpu_tuning=True)\n"
        "jax.clear_caches()\n"
        "f = jax.jit(draws)\n"
        "assert ' while(' not in f.lower(k).compile().as_text()\n"
        "assert all(np.array_equal(a, np.asarray(b)) for a, b in zip(own, f(k)))\n"
        "print('ok')"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], env=CLEAN, capture_output=True, text=True, timeout=120,
        cwd=ROOT,
    )  # fmt: skip
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr[-2000:]
