"""`setup()`: the process-wide JAX settings a research run wants, made explicit.

Importing wmrjax changes nothing global.  A script, the CLI, the tests and the benchmarks call
`wmrjax.setup()` once, before they first touch a JAX array:
- `x64=True` turns on `jax_enable_x64`, so float64 configs (the default `[sim] dtype`) can run;
  a float64 config run without it is refused by `to_problem` with one line, never silently
  computed in float32;
- `cpu_devices` exposes that many JAX CPU devices (default: one per core, or
  WMRJAX_CPU_DEVICES), because XLA runs one device's program on one core and sweeps shard their
  members over the devices.  It is left alone where JAX_NUM_CPU_DEVICES or XLA_FLAGS already
  sets a device count, and it can only take effect before the JAX backend has started;
- `ynn=False` turns off XLA's CPU YNNPACK fusions (`--xla_cpu_experimental_ynn_fusion_type=`,
  added to XLA_FLAGS unless they already name it): the reductions over a member's small axes,
  with the member axis last (`rollout.sweep`), then run in XLA's own loops, about 5× faster in
  float32 on this machine (issue 13, benchmarks/RESULTS.md).  Like the device count it can only
  take effect before the backend has started;
- `vector_width=512` asks XLA's CPU code generator for 512-bit vectors
  (`--xla_cpu_prefer_vector_width=512`, added to XLA_FLAGS unless they already name it; None
  leaves LLVM's choice, 256 bits on these Intel cores): members last, the loops run over the
  members, and with AVX-512 the wider vectors made the sweep 1.03–1.24× faster in both
  dtypes (four paired runs), with the same numbers (benchmarks/RESULTS.md); where the CPU has
  no AVX-512 it is capped at what it has;
- `unrolled_threefry=True` lowers JAX's Threefry-2x32 hash (every `jax.random` draw) on the
  CPU as its 20 rounds written out (`threefry2x32`) instead of JAX's CPU default, a loop of 5
  iterations: XLA fuses the unrolled hash into one kernel, where each iteration of the loop ran
  3 kernels and 13 copies.  The bits are the same (tests/test_boundary.py); a sweep's program
  has 98 kernels instead of 158 and compiles a little faster, at the same speed
  (benchmarks/RESULTS.md).  It stays for the rest of the process;
- `cache` keeps JAX's persistent compilation cache in a folder, so that a program compiled
  once (the same config up to the values of its arrays: gains, rates, robot parameters, the
  reference's numbers) loads in a fraction of a second in any later process instead of
  compiling again (about 2 s for a sweep here; issue 13).  By default (or `cache=True`) the folder
  is WMRJAX_CACHE, else $XDG_CACHE_HOME/wmrjax/xla (~/.cache/wmrjax/xla); `cache=False` or
  WMRJAX_CACHE=off turns it off, as the benchmarks do to time cold compiles.  JAX keys each
  entry by the program, the jax version, the devices and XLA_FLAGS, and the cache is
  size-capped with least-recently-used eviction under a file lock (`CACHE_MAX_BYTES`), so that
  processes running at once share it safely.  A folder that cannot be created leaves it off.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

YNN_OFF = "--xla_cpu_experimental_ynn_fusion_type="
WIDTH = "--xla_cpu_prefer_vector_width="
CACHE_MAX_BYTES = 2 * 1024**3
_threefry_unrolled = False  # registered by an earlier setup() of this process


def setup(
    x64: bool = True,
    cpu_devices: int | None = None,
    ynn: bool = False,
    cache: str | os.PathLike | bool | None = None,
    vector_width: int | None = 512,
    unrolled_threefry: bool = True,
) -> dict:
    """Set float64, the CPU device count, XLA's CPU fusions and vector width, the CPU lowering
    of the Threefry hash and the compilation cache; returns what is now asked."""
    jax.config.update("jax_enable_x64", bool(x64))
    flags = os.environ.get("XLA_FLAGS", "")
    if not ynn and "xla_cpu_experimental_ynn_fusion_type" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {YNN_OFF}".strip()
    flags = os.environ.get("XLA_FLAGS", "")
    if vector_width is not None and WIDTH.strip("-=") not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {WIDTH}{int(vector_width)}".strip()
    preset = "JAX_NUM_CPU_DEVICES" in os.environ or "device_count" in os.environ.get(
        "XLA_FLAGS", ""
    )
    if cpu_devices is None and not preset:
        cpu_devices = int(os.environ.get("WMRJAX_CPU_DEVICES") or os.cpu_count() or 1)
    if cpu_devices is not None:
        try:
            jax.config.update("jax_num_cpu_devices", int(cpu_devices))
        except RuntimeError:  # the backend is already up: keep its devices
            pass
    global _threefry_unrolled
    if unrolled_threefry and not _threefry_unrolled:
        from jax.extend.random import threefry2x32_p
        from jax.interpreters import mlir

        rule = mlir.lower_fun(threefry2x32, multiple_results=True)
        mlir.register_lowering(threefry2x32_p, rule, platform="cpu")
        _threefry_unrolled = True
    ynn_off = YNN_OFF in os.environ.get("XLA_FLAGS", "").split()
    width = [f for f in os.environ.get("XLA_FLAGS", "").split() if f.startswith(WIDTH)]
    return dict(
        x64=bool(jax.config.jax_enable_x64),
        cpu_devices=cpu_devices,
        ynn=not ynn_off,
        vector_width=int(width[-1].removeprefix(WIDTH)) if width else None,
        unrolled_threefry=_threefry_unrolled,
        cache=_compilation_cache(cache),
    )


def threefry2x32(k1, k2, x1, x2):
    """The Threefry-2x32 block cipher of 20 rounds (Salmon et al., "Parallel random numbers: as
    easy as 1, 2, 3", SC 2011) on uint32 arrays: key (k1, k2), counter (x1, x2); the hash
    `jax.random` is built on, written out round by round."""
    import numpy as np

    ks = (k1, k2, k1 ^ k2 ^ np.uint32(0x1BD11BDA))  # the key schedule's parity word
    rotations = ((13, 15, 26, 6), (17, 29, 16, 24))
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for i in range(5):  # five groups of four rounds, the key injected after each group
        for r in rotations[i % 2]:
            x1 = x1 + x2
            x2 = (x2 << np.uint32(r)) | (x2 >> np.uint32(32 - r))
            x2 = x1 ^ x2
        x1 = x1 + ks[(i + 1) % 3]
        x2 = x2 + ks[(i + 2) % 3] + np.uint32(i + 1)
    return x1, x2


def _compilation_cache(cache) -> str | None:
    """Point JAX's persistent compilation cache at `cache` (module docstring); its folder or
    None when it is off."""
    if cache is None or cache is True:
        env = os.environ.get("WMRJAX_CACHE")
        if env is not None:
            cache = False if env.strip().lower() in ("", "0", "off", "false", "no") else env
        else:
            base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
            cache = Path(base) / "wmrjax" / "xla"
    if cache is False:
        jax.config.update("jax_enable_compilation_cache", False)
        return None
    folder = Path(cache).expanduser()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        jax.config.update("jax_enable_compilation_cache", False)
        return None
    jax.config.update("jax_enable_compilation_cache", True)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_compilation_cache_max_size", CACHE_MAX_BYTES)
    return str(folder)


def require_dtype(dtype: str, source: str) -> None:
    """Refuse a float64 run when x64 is off (JAX would silently compute in float32)."""
    if dtype == "float64" and not jax.config.jax_enable_x64:
        from .config import ConfigError

        raise ConfigError(
            f"{source}: [sim] dtype: 'float64' needs JAX's x64 mode: call wmrjax.setup() "
            "(or set JAX_ENABLE_X64=1) before running, or choose dtype = 'float32'"
        )
