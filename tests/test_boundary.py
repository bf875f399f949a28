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


def test_setup_asks_for_512_bit_vectors_unless_xla_flags_name_a_width():
    code = (
        "import os, wmrjax\n"
        "print(wmrjax.setup(cache=False)['vector_width'], os.environ['XLA_FLAGS'])"
    )

    def py(**env):
        p = subprocess.run(
            [sys.executable, "-c", code], env={**CLEAN, **env}, capture_output=True, text=True,
            timeout=120, cwd=ROOT,
        )  # fmt: skip
        assert p.returncode == 0, p.stderr[-2000:]
        return p.stdout.split()

    width, *flags = py()
    assert width == "512" and "--xla_cpu_prefer_vector_width=512" in flags
    width, *flags = py(XLA_FLAGS="--xla_cpu_prefer_vector_width=256")
    assert width == "256" and "--xla_cpu_prefer_vector_width=512" not in flags


def test_unrolled_threefry_draws_jax_s_own_bits():
    """`setup()` lowers the Threefry hash unrolled on the CPU: no loop in the program, and every
    kind of draw bit for bit what JAX's own lowering gives."""
    code = (
        "import jax, jax.numpy as jnp, numpy as np, wmrjax\n"
        "wmrjax.setup(cache=False, unrolled_threefry=False)\n"
        "def draws(k):\n"
        "    return (jax.random.uniform(k, (1000,)), jax.random.normal(k, (7, 3), jnp.float32),\n"
        "            jax.random.key_data(jax.random.split(jax.random.fold_in(k, 3), 5)),\n"
        "            jax.random.bits(k, (4097,), jnp.uint32), jax.random.randint(k, (9,), 0, 99))\n"
        "k = jax.random.key(1234)\n"
        "own = [np.asarray(x) for x in jax.jit(draws)(k)]\n"
        "wmrjax.setup(cache=False)\n"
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
