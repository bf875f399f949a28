"""The opt-in CPU tuning of `setup(cpu_tuning=True)`: what the CLI and the benchmarks run with.

Three process-wide changes that make the members-last sweep loops (`members`) faster on XLA's
CPU backend, none of which changes what a program computes beyond the last bits of a sum:
- one JAX CPU device per core, since XLA runs one device's program on one core and a sweep
  shards its members over the devices;
- two XLA flags (`FLAGS`): YNNPACK's fusions off, so the reductions over a member's small axes
  run in XLA's own loops, and 512-bit vectors where the CPU has them.  A flag the user already
  names in XLA_FLAGS is left as the user set it, and a flag the installed jaxlib does not know
  is dropped with one warning (`accepted`), since XLA ends the process at an unknown flag;
- JAX's Threefry-2x32 hash (every `jax.random` draw) lowered on the CPU as its 20 rounds written
  out (`threefry2x32`), which XLA fuses into one kernel, instead of JAX's loop of 5 iterations:
  the same bits.  A lowering cannot be unregistered: it stays for the rest of the process.

`benchmarks/run.py` measures what the tuning buys.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

FLAGS = ("--xla_cpu_experimental_ynn_fusion_type=", "--xla_cpu_prefer_vector_width=512")
_accepted: dict = {}  # this process's answers of `accepted`, by flag


def _name(flag: str) -> str:
    return flag.lstrip("-").split("=", 1)[0]


def _probe(flags: tuple) -> bool:
    """Whether a fresh process starts JAX's CPU backend under these XLA flags."""
    env = dict(os.environ, XLA_FLAGS=" ".join(flags), JAX_PLATFORMS="cpu")
    code = "import jax; jax.devices('cpu')"
    try:
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return p.returncode == 0


def accepted(flags: tuple, memo: Path | None = None) -> tuple:
    """The flags the installed jaxlib accepts, probed once in a subprocess and remembered in
    `memo` (a JSON file, per jaxlib version) where there is one."""
    import jaxlib

    version = getattr(jaxlib, "__version__", "?")
    known = {}
    if memo is not None:
        try:
            known = json.loads(memo.read_text()).get(version, {})
        except (OSError, ValueError, AttributeError):
            known = {}
    todo = tuple(f for f in flags if f not in known and f not in _accepted)
    if todo:
        if _probe(todo):
            _accepted.update(dict.fromkeys(todo, True))
        else:
            _accepted.update({f: _probe((f,)) for f in todo})
        if memo is not None:
            try:
                memo.parent.mkdir(parents=True, exist_ok=True)
                memo.write_text(json.dumps({version: {**known, **_accepted}}))
            except OSError:
                pass
    ok = {**known, **_accepted}
    refused = [f for f in flags if not ok[f]]
    if refused:
        warnings.warn(
            f"wmrjax: this jaxlib ({version}) does not accept {' '.join(refused)}: not added to "
            "XLA_FLAGS, XLA's default stays",
            stacklevel=3,
        )
    return tuple(f for f in flags if ok[f])


def apply_flags(memo: Path | None = None) -> tuple:
    """Append the accepted `FLAGS` the user has not named to XLA_FLAGS; the flags added."""
    flags = os.environ.get("XLA_FLAGS", "")
    named = {_name(f) for f in flags.split()}
    wanted = tuple(f for f in FLAGS if _name(f) not in named)
    added = accepted(wanted, memo) if wanted else ()
    if added:
        os.environ["XLA_FLAGS"] = " ".join([flags, *added]).strip()
    return added


_threefry_registered = False


def register_threefry() -> None:
    """Lower `jax.random`'s Threefry hash on the CPU as `threefry2x32` (once per process)."""
    global _threefry_registered
    if _threefry_registered:
        return
    from jax.extend.random import threefry2x32_p
    from jax.interpreters import mlir

    rule = mlir.lower_fun(threefry2x32, multiple_results=True)
    mlir.register_lowering(threefry2x32_p, rule, platform="cpu")
    _threefry_registered = True


def threefry2x32(k1, k2, x1, x2):
    """The Threefry-2x32 block cipher of 20 rounds (Salmon et al., "Parallel random numbers: as
    easy as 1, 2, 3", SC 2011) on uint32 arrays: key (k1, k2), counter (x1, x2)."""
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
