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
  take effect before the backend has started.
"""

from __future__ import annotations

import os

import jax

YNN_OFF = "--xla_cpu_experimental_ynn_fusion_type="


def setup(x64: bool = True, cpu_devices: int | None = None, ynn: bool = False) -> dict:
    """Set float64, the CPU device count and XLA's CPU fusions; returns what is now asked."""
    jax.config.update("jax_enable_x64", bool(x64))
    flags = os.environ.get("XLA_FLAGS", "")
    if not ynn and "xla_cpu_experimental_ynn_fusion_type" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {YNN_OFF}".strip()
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
    ynn_off = YNN_OFF in os.environ.get("XLA_FLAGS", "").split()
    return dict(x64=bool(jax.config.jax_enable_x64), cpu_devices=cpu_devices, ynn=not ynn_off)


def require_dtype(dtype: str, source: str) -> None:
    """Refuse a float64 run when x64 is off (JAX would silently compute in float32)."""
    if dtype == "float64" and not jax.config.jax_enable_x64:
        from .config import ConfigError

        raise ConfigError(
            f"{source}: [sim] dtype: 'float64' needs JAX's x64 mode: call wmrjax.setup() "
            "(or set JAX_ENABLE_X64=1) before running, or choose dtype = 'float32'"
        )
