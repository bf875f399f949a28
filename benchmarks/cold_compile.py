"""Cold compile time of `run.py`'s 1024-member, 200-period sweep, the package against the
package as it was at an earlier commit, each in fresh processes (issue 13):

    python benchmarks/cold_compile.py REV [--rounds 6] [--members 1024]
    python benchmarks/cold_compile.py REV --profile [--float32]   # where REV's tracing goes
    python benchmarks/cold_compile.py - --env JAX_USE_SHARDY_PARTITIONER=false   # a variant

A process compiles once, with the compilation cache off (`wmrjax.setup(cache=False)`), and
times tracing, lowering and XLA's compile apart (`jit(f).trace`, `.lower`, `.compile`), so the
one-time costs of a process fall on every measurement alike, and counts the lowered program's
lines (StableHLO).  Each round runs, for float64 and then float32, REV's process and then the
package's, so that a drifting load falls on both.
Prints one JSON line per process, then per dtype the range and median of tracing plus lowering
and of the whole compile for each side, and in how many rounds the package's was the shorter.
`--profile` instead traces and lowers REV's sweep once (REV '-': the package's; float64 unless
`--float32`) under cProfile and prints the package's functions that took longest, cumulatively
(the profiler slows tracing about twofold).  `experiments.py` times a variant beside the
package in one process instead (its second compile skips what the first paid once).

A variant of the package takes REV's place with REV '-' and any of: `--env NAME=VALUE` (an
environment variable of REV's processes alone, e.g. a JAX option), `--patch VARIANT` (one of
`experiments.py`'s variants, applied in REV's processes: "libm-trig", "padded-threefry"),
`--override KEY=VALUE` (a config override of REV's workload, e.g. "network.optimizer='sgd'");
each may be given more than once.  The package's own processes run without them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(
    rev: str, dtype: str, members: int, profile: bool = False, patch=(), overrides=()
) -> dict:
    """One cold compile of the sweep in this process; rev '-' is the package itself, with
    `experiments.py`'s variants `patch` applied and the config `overrides`; `profile`: trace and
    lower it under cProfile and print where the package's time went."""
    sys.path.insert(0, str(HERE))
    import jax
    import jax.numpy as jnp
    import run
    from jax.sharding import NamedSharding, PartitionSpec

    import wmrjax
    from wmrjax.studies import sweep

    wmrjax.setup(cache=False)
    if rev == "-":
        pkg = None
    else:
        from experiments import package_at

        pkg = package_at(rev)
    if patch:
        from experiments import patch as apply

        for variant in patch:
            apply(variant.split())
    _, pb = run.problem(dtype, 200, pkg, tuple(overrides))
    eta = pb.gains.law.eta
    etas = eta * jnp.linspace(0.5, 2.0, members, dtype=eta.dtype)[:, None]
    m = sweep.mesh()
    if members % m.size == 0:
        etas = jax.device_put(etas, NamedSharding(m, PartitionSpec("members")))
    f = run.sweep_fn(pb, pkg, "members-last", False)
    if profile:
        import cProfile
        import pstats

        with cProfile.Profile() as prof:
            f.trace(etas).lower()
        stats = pstats.Stats(prof).sort_stats("cumulative")
        stats.print_stats(r"wmrjax(_at)?/(?!_setup)", 25)  # the package's own functions
        return {}
    t0 = time.perf_counter()
    traced = f.trace(etas)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    lowered.compile()
    t3 = time.perf_counter()
    lines = lowered.as_text().count("\n")  # the size of the lowered program (StableHLO)
    return dict(
        rev=rev, dtype=dtype, trace=t1 - t0, lower=t2 - t1, xla=t3 - t2, total=t3 - t0, lines=lines
    )


def spread(xs: list) -> str:
    return f"{min(xs):.2f}–{max(xs):.2f} s (median {statistics.median(xs):.2f})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rev", help="the earlier commit to compile beside the package")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--members", type=int, default=1024)
    ap.add_argument("--profile", action="store_true", help="cProfile REV's tracing and lowering")
    ap.add_argument("--float32", action="store_true", help="with --profile: the float32 sweep")
    ap.add_argument("--env", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--patch", action="append", default=[], metavar="VARIANT")
    ap.add_argument("--override", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--child", nargs=2, metavar=("REV", "DTYPE"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    variant = a.env or a.patch or a.override
    if (a.patch or a.override) and a.rev != "-":
        ap.error("--patch and --override change the package: give REV as '-'")
    if a.rev == "-" and not (variant or a.profile or a.child):
        ap.error("REV '-' needs a variant (--env, --patch or --override) to compare")
    if a.profile:
        child(a.rev, "float32" if a.float32 else "float64", a.members, True, a.patch, a.override)
        return 0
    if a.child:
        rev, dtype = a.child
        if rev == "variant":  # REV's side with the variant's patches and overrides
            rev, patch, overrides = a.rev, a.patch, a.override
        else:
            patch, overrides = (), ()
        print(json.dumps(child(rev, dtype, a.members, False, patch, overrides)))
        return 0
    first = "variant" if variant else a.rev  # REV's side: the package at REV, or a variant
    label = ("variant" if a.rev == "-" else f"at {a.rev}") + (
        " with " + " ".join([*a.env, *a.patch, *a.override]) if variant else ""
    )
    env = dict(os.environ, **dict(e.split("=", 1) for e in a.env))
    rows = []
    for _ in range(a.rounds):
        for dtype in ("float64", "float32"):
            for rev in (first, "-"):
                cmd = [sys.executable, __file__, a.rev, "--members", str(a.members)]
                cmd += [f"--patch={p}" for p in a.patch] + [f"--override={o}" for o in a.override]
                out = subprocess.run(
                    cmd + ["--child", rev, dtype],
                    capture_output=True,
                    text=True,
                    check=True,
                    env=env if rev == first else os.environ,
                )
                rows.append(dict(json.loads(out.stdout.strip().splitlines()[-1]), rev=rev))
                print(json.dumps(rows[-1]), flush=True)
    for dtype in ("float64", "float32"):
        here = [r for r in rows if r["dtype"] == dtype]
        side = {rev: [r for r in here if r["rev"] == rev] for rev in (first, "-")}
        for rev, name in ((first, label), ("-", "package")):
            tl = [r["trace"] + r["lower"] for r in side[rev]]
            print(
                f"{dtype} {name}: trace+lower {spread(tl)}, "
                f"whole compile {spread([r['total'] for r in side[rev]])}"
            )
        shorter = sum(p["total"] < q["total"] for p, q in zip(side["-"], side[first]))
        print(f"{dtype}: the package's compile the shorter in {shorter} of {a.rounds} rounds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
