"""What a command may ask of this machine: checked before anything runs or is written.

A run's cost is its substeps, N periods × n substeps × members (plus the warm-up's); its memory
is the log (`rollout.run(pb, log=True)`: about 400 bytes a period in float64, 150 more per
recorded Jacobian source, measured with `jax.eval_shape` on the shipped configs, and the n
substeps' torques) held three or four times over (device, host copy, unwrapped copy, the file),
a period's arrays of its n substeps, and a sweep's table (about 1 kB a member as arrays, CSV
text and chunks).  A request past either bound is refused with one line
instead of failing in XLA (`RESOURCE_EXHAUSTED`), in numpy (`MemoryError`) or after hours.
"""

from __future__ import annotations

import os

from .config import ConfigError

MAX_SUBSTEPS = 10**13  # ≈ 5 days at this machine's 2.3e7 substeps/s (benchmarks/RESULTS.md)
LOG_BYTES = 400  # a logged period, float64
RECORD_BYTES = 150  # each recorded Jacobian source, a period
SUBSTEP_LOG_BYTES = 16  # a substep's torque (2 float64), logged every period
SUBSTEP_BYTES = 64  # a substep's arrays within a period: its index, torque, noise, their copies
COPIES = 4  # device, host, unwrapped host copy, the npz being written
MEMBER_BYTES = 1024  # a sweep member's row: values, metrics, chunk, CSV text


def available() -> int:
    """Bytes of memory this process may still use (MemAvailable, or all of it)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _gib(b: float) -> str:
    return f"{b / 2**30:.3g} GiB"


def _n(x: int) -> str:
    """A count as a message shows it: whole below a million, else to 3 significant digits."""
    return f"{x}" if x < 10**6 else f"{x:.3g}"


def check(
    cfg, members: int = 1, log: bool = True, recorded: int = 0, repeats: int = 1, where: str = ""
) -> None:
    """Refuse (ConfigError) `repeats` runs of `cfg` × members whose substeps or memory exceed the
    machine (a tuning step counts as 3 runs: forward and reverse)."""
    where = where or cfg.source
    warmup = cfg.network.warmup if cfg.adaptation.enabled and cfg.adaptation.jacobian == "nn" else 0
    substeps = (cfg.N + warmup) * cfg.sim.substeps * members * repeats
    if substeps > MAX_SUBSTEPS:
        raise ConfigError(
            f"{where}: [sim] duration: {_n(cfg.N)} periods (+ {_n(warmup)} warm-up) × "
            f"{_n(cfg.sim.substeps)} substeps × {_n(members)} members × {repeats} = {substeps:.3g} "
            "substeps, "
            f"more than this tool runs ({MAX_SUBSTEPS:.0e}); expected a shorter run"
        )
    scale = 1 if cfg.sim.dtype == "float64" else 0.5
    n = cfg.sim.substeps
    need = members * MEMBER_BYTES if members > 1 else 0
    need += members * n * SUBSTEP_BYTES * scale
    if log:
        period = LOG_BYTES + recorded * RECORD_BYTES + n * SUBSTEP_LOG_BYTES
        need += COPIES * members * cfg.N * period * scale
    have = available()
    if need > have:
        what = "[sim] duration" if members == 1 else "members"
        if members * n * SUBSTEP_BYTES * scale > have:
            what = "[sim] substeps"
        raise ConfigError(
            f"{where}: {what}: needs about {_gib(need)} of memory for {_n(members)} member(s) of "
            f"{_n(cfg.N)} periods of {_n(n)} substeps, more than the {_gib(have)} available; "
            "expected a smaller run"
        )


def check_members(source: str, members: int, where: str = "members") -> None:
    """Refuse a sweep of more members than their table fits in memory."""
    need, have = members * MEMBER_BYTES, available()
    if need > have:
        raise ConfigError(
            f"{source}: {where}: {members:.4g} members need about {_gib(need)} for their results, "
            f"more than the {_gib(have)} available; expected fewer members"
        )
