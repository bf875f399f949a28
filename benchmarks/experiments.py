"""Speed ideas of issue 13, each timed beside the package in one process: the package's
1024-member, 200-period sweep (`run.compile_sweep`) is compiled, then the variant's, and the two
are timed in alternation (6 rounds, best of 2 calls each), so that the machine's drifting load
falls on both alike.  Prints one JSON line per dtype: both speeds, ratio = package time /
variant time (> 1: the variant is faster), both compile times and the largest relative
difference of the members' MSEs.

    python benchmarks/experiments.py base             # the package against itself: the noise
    python benchmarks/experiments.py "unroll 10"
    python benchmarks/experiments.py at c5d207d       # an earlier commit's package
    python benchmarks/experiments.py --ynn vmap       # with XLA's YNNPACK fusions left on

`--noise STD` gives both the velocity measurement noise STD (m/s and rad/s) of
`sim.velocity_noise`, so that every period draws it (the default workload has none).
`--seeds` gives every member its own network seed too, so that each draws its own numbers (as
a sweep over seeds, the robustness study's, does).
`--ynn` runs both with `wmrjax.setup(ynn=True)`, XLA's CPU defaults (the flag is read once per
process, so it applies to the package and the variant alike).  Two variants of the earlier,
member-first package (`elementwise`, `unrolled-linear`: the network's layers without `dot`)
are in the history at commit f185c5c; the package now computes its layers that way.

- `base`: nothing changed;
- `unroll K`: `lax.scan(..., unroll=K)` over the substeps of `platform.period`;
- `vmap`: the package's `rollout.run` under `jax.vmap` (member axis first) instead of
  `rollout.sweep` (member axis last);
- `shared-copied`: `rollout.sweep` with every leaf the members share copied for each member
  (the package gives them a member axis of size 1);
- `stacked-plant`: the plant's lifted state as one stacked 7-vector, as before commit ee6b43f;
- `stage-barrier`: each RK4 stage behind `lax.optimization_barrier`, so that XLA computes it once
  instead of in every component's kernel;
- `columns`: the 2×2 products B̄ τ and B̄⁻¹ τ̄ of each substep written as columns, not `dot`;
- `libm-trig`: float64's cosine and sine by `jnp.cos` and `jnp.sin` (XLA's, a call of the C
  library per element) instead of `wmrjax.trig`'s vectorised series;
- `stand-in-trig`: not a method but a bound: every cos_sin replaced by 1 − x²/2 and x − x³/6,
  wrong numbers at a multiply-add's cost, in both dtypes; what a cheaper cosine and sine could
  buy at most (the MSE difference it prints is the stand-ins' error);
- `stand-in-lift`: a bound, as `stand-in-trig` but for the plant's lift alone
  (`platform._lift`, the cos θ and sin θ that start each period's integration, 2 of the 6
  kernels that evaluate a series in float64): what carrying them over from the period before
  could buy at most;
- `rolled-threefry`: `jax.random`'s hash lowered as JAX's own CPU rule, a loop of 5 iterations,
  instead of `wmrjax.setup()`'s unrolled one (the same bits);
- `padded-threefry`: the unrolled hash as one jitted function of 64 counters, every draw of
  64 or fewer numbers flattened and padded to it, so that a program lowers the hash once for
  all of its small draws (the network's initial weights, the key splits) instead of once per
  shape (the same bits);
- `kernels [REV]`: not a timing: the kernels XLA runs in a control period's and a substep's loop
  body of the float32 sweep (the package's, or commit REV's), from its optimised HLO;
- `flag NAME=VALUE`: the package compiled with the XLA option NAME (a DebugOptions field, as
  in XLA_FLAGS without the dashes) set for that compile alone (`Lowered.compile`'s
  compiler_options), so that a flag is timed beside the package in one process (the package
  itself compiles with `wmrjax.setup()`'s XLA_FLAGS: `flag xla_cpu_prefer_vector_width=256`
  times LLVM's default width against the package's 512);
- `at REV`: the package as it was at commit REV (`git archive`, imported under another name);
  the ratio then says how much faster the package is than it was (< 1: faster now).
What they did is in benchmarks/RESULTS.md ("Ideas tested for speed").
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def patch(variant: list[str]) -> None:
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    import wmrjax.platform

    if variant[0] == "unroll":

        class Lax:  # jax.lax, but its scan unrolled K times (platform.period's substeps)
            scan = staticmethod(functools.partial(jax.lax.scan, unroll=int(variant[1])))

            def __getattr__(self, name):
                return getattr(jax.lax, name)

        wmrjax.platform.lax = Lax()
    elif variant[0] == "shared-copied":  # rollout.sweep with every shared leaf copied per member
        import wmrjax.rollout as ro

        def sweep(varying, fixed, **kw):
            M = jax.tree.leaves(varying)[0].shape[0]
            copied = jax.tree.map(lambda x: jnp.broadcast_to(x, (M, *jnp.shape(x))), fixed)
            both = eqx.combine(varying, copied)
            varies = jax.tree.map(lambda _: True, both)
            if fixed.ref.kind is not None:  # a shared kind stays one kind (static)
                both = eqx.tree_at(lambda p: p.ref.kind, both, fixed.ref.kind)
                varies = eqx.tree_at(lambda p: p.ref.kind, varies, False)
            return original(*eqx.partition(both, varies), **kw)

        original = ro.sweep
        ro.sweep = sweep
    elif variant[0] == "columns":  # the 2x2 products of the substep as columns, no dot
        import wmrjax.controllers as ctl
        import wmrjax.robot as rb

        def v_dot(v, tau, d, p):
            u, w = v[0], v[1]
            B = rb.B_bar(p)
            tau_bar = B[:, 0] * tau[0] + B[:, 1] * tau[1] + d
            u_dot = p.a * w**2 + tau_bar[0] / p.m
            w_dot = (tau_bar[1] - p.m * p.a * w * u) / (p.I_c + p.m * p.a**2)
            return jnp.stack([u_dot, w_dot])

        def pd_torque(e_c, e_c_prev, dt, loop, robot):
            tau_bar = loop.kp * e_c + loop.kd * (e_c - e_c_prev) / dt
            Bi = rb.B_bar_inv(robot)
            tau = Bi[:, 0] * tau_bar[0] + Bi[:, 1] * tau_bar[1]
            return jnp.clip(tau, -robot.tau_max, robot.tau_max)

        rb.v_dot = v_dot
        ctl.pd_torque = pd_torque
        wmrjax.platform.pd_torque = pd_torque
    elif variant[0] == "stacked-plant":  # the lifted state as one 7-vector (before ee6b43f)
        import wmrjax.platform as pl
        import wmrjax.robot as rb

        def dynamics_cs(z, tau, d, p):
            u, w, c, s = z[3], z[4], z[5], z[6]
            return jnp.concatenate(
                [
                    jnp.stack([u * c, u * s, w]),
                    rb.v_dot(z[3:5], tau, d, p),
                    jnp.stack([-s * w, c * w]),
                ]
            )

        def measured(z, noise, j):
            return z[3:5] if noise is None else z[3:5] + noise[j.astype(jnp.int32)]

        pl.dynamics_cs = dynamics_cs
        pl.measured = measured
        pl._lift = lambda s: jnp.concatenate([s, jnp.stack([jnp.cos(s[2]), jnp.sin(s[2])])])
        pl._drop = lambda z: z[:5]
    elif variant[0] == "stage-barrier":  # each RK4 stage materialised: no recompute per output
        import wmrjax.integrators as itg

        bar = jax.lax.optimization_barrier

        def rk4(f):
            def step(s, t, dt):
                k1 = bar(f(s, t))
                k2 = bar(f(itg._axpy(s, 0.5 * dt, k1), t + 0.5 * dt))
                k3 = bar(f(itg._axpy(s, 0.5 * dt, k2), t + 0.5 * dt))
                k4 = f(itg._axpy(s, dt, k3), t + dt)
                return jax.tree.map(
                    lambda s, a, b, c, d: s + (dt / 6.0) * (a + 2.0 * b + 2.0 * c + d),
                    s,
                    k1,
                    k2,
                    k3,
                    k4,
                )

            return step

        itg.INTEGRATORS["rk4"] = rk4
    elif variant[0] == "stand-in-lift":  # a bound: the lift's cos and sin at a multiply-add's cost
        import wmrjax.platform as pl

        def lift(s):
            z = s[2] * s[2]
            return (s[0], s[1], s[2], s[3], s[4], 1 - 0.5 * z, s[2] - s[2] * z / 6)

        pl._lift = lift
    elif variant[0] == "rolled-threefry":
        from jax._src.random import threefry2x32 as jax_threefry
        from jax.extend.random import threefry2x32_p
        from jax.interpreters import mlir

        rule = jax_threefry._threefry2x32_cpu_lowering_rule
        mlir.register_lowering(threefry2x32_p, rule, platform="cpu")
    elif variant[0] == "padded-threefry":  # the hash lowered once for every small draw
        import numpy as np
        from jax.extend.random import threefry2x32_p
        from jax.interpreters import mlir

        from wmrjax._setup import threefry2x32

        hash64 = jax.jit(threefry2x32)

        def rule(*words):  # the same bits: the hash is elementwise in (key, counter)
            shape = jnp.broadcast_shapes(*(w.shape for w in words))
            n = int(np.prod(shape))
            size = max(n, 64)
            flat = [jnp.pad(jnp.broadcast_to(w, shape).reshape(-1), (0, size - n)) for w in words]
            return tuple(y[:n].reshape(shape) for y in hash64(*flat))

        mlir.register_lowering(threefry2x32_p, mlir.lower_fun(rule, multiple_results=True), "cpu")
    elif variant[0] == "libm-trig":  # float64 cos and sin by XLA's own (the C library's)
        import wmrjax.trig

        wmrjax.trig._cos_sin64 = lambda x: (jnp.cos(x), jnp.sin(x))
    elif variant[0] == "stand-in-trig":  # a bound, not a method: cheap and wrong cos and sin
        import wmrjax.trig

        def cos_sin(x):
            z = x * x
            return 1 - 0.5 * z, x - x * z / 6

        wmrjax.trig.cos_sin = cos_sin
        for module in (wmrjax.controllers, wmrjax.platform, wmrjax.robot):
            module.cos_sin = cos_sin
    elif variant[0] not in ("base", "at", "vmap", "flag"):
        raise SystemExit(f"experiments.py: unknown variant {' '.join(variant)!r}")


def package_at(rev: str):
    """The package as it was at commit `rev`, imported as `wmrjax_at` (its imports are relative)."""
    import importlib
    import io
    import subprocess
    import tarfile
    import tempfile

    out = Path(tempfile.mkdtemp(prefix="wmrjax_at_"))
    tar = subprocess.run(
        ["git", "-C", str(HERE.parent), "archive", rev, "wmrjax"], capture_output=True, check=True
    ).stdout
    tarfile.open(fileobj=io.BytesIO(tar)).extractall(out, filter="data")
    (out / "wmrjax").rename(out / "wmrjax_at")
    sys.path.insert(0, str(out))
    return importlib.import_module("wmrjax_at")


def computations(hlo: str) -> dict:
    """An optimised HLO module's computations: name -> the lines of its body."""
    import re

    comps, cur = {}, None
    for line in hlo.splitlines():
        head = re.match(r"^(?:ENTRY )?%(\S+) .*\{$", line)
        if head:
            cur = head.group(1)
            comps[cur] = []
        elif line.startswith("}"):
            cur = None
        elif cur:
            comps[cur].append(line)
    return comps


def kernels(hlo: str) -> dict:
    """The kernels XLA's CPU runs (fusions, matrix products, copies, …: every instruction but
    parameters, tuples, constants and bitcasts) in the loop body of a control period, the
    module's largest, and in the substep loop nested in it, from an optimised HLO module."""
    import collections
    import re

    comps = computations(hlo)

    def bodies(lines):
        return [
            m.group(1) for m in (re.search(r" while\(.*?body=%([\w.\-]+)", x) for x in lines) if m
        ]

    def count(name):
        ops = collections.Counter()
        for line in comps[name]:
            m = re.match(r"\s*(?:ROOT )?%\S+ = \S+ ([\w-]+)\(", line)
            if m and m.group(1) not in ("parameter", "get-tuple-element", "tuple", "constant",
                                        "bitcast"):  # fmt: skip
                ops[m.group(1)] += 1
        return dict(kernels=sum(ops.values()), by_op=dict(ops.most_common()))

    every = [b for lines in comps.values() for b in bodies(lines)]
    period = max(every, key=lambda b: count(b)["kernels"])
    substep = bodies(comps[period])[0]
    return dict(
        period=count(period), substep=count(substep), period_body=period, substep_body=substep
    )


def main(argv=None) -> int:
    argv = list(argv if argv is not None else sys.argv[1:])
    ynn = "--ynn" in argv
    argv = [a for a in argv if a != "--ynn"]
    overrides = ()
    if "--noise" in argv:
        i = argv.index("--noise")
        std = float(argv[i + 1])
        overrides = (f"sim.velocity_noise=[{std}, {std}]",)
        del argv[i : i + 2]
    seeds = "--seeds" in argv
    argv = [a for a in argv if a != "--seeds"]
    variant = " ".join(argv).split() or ["base"]
    import numpy as np

    import wmrjax

    wmrjax.setup(ynn=ynn, cache=False)  # cold compile times
    sys.path.insert(0, str(HERE))
    import run as bench

    if variant[0] == "kernels":  # the kernels per loop body of the float32 sweep, not timed
        pkg = package_at(variant[1]) if len(variant) > 1 else None
        compiled = bench.compile_sweep("float32", 1024, 200, pkg)[0]
        print(json.dumps(dict(variant=" ".join(variant), **kernels(compiled.as_text()))))
        return 0

    # the package and the variant compiled in this one process, then timed in alternation, so
    # that the machine's drifting load falls on both alike; ratio = variant / package
    dtypes, M, N, rounds = ("float32", "float64"), 1024, 200, 6
    base = {d: bench.compile_sweep(d, M, N, overrides=overrides, seeds=seeds) for d in dtypes}
    pkg = package_at(variant[1]) if variant[0] == "at" else None
    patch(variant)
    layout = "vmap" if variant[0] == "vmap" else "members-last"
    options = dict([variant[1].split("=", 1)]) if variant[0] == "flag" else None
    var = {d: bench.compile_sweep(d, M, N, pkg, layout, overrides, options, seeds) for d in dtypes}
    for d in dtypes:
        tb, tv = [], []
        for _ in range(rounds):
            tb.append(bench.best_time(*base[d][:2], repeats=2))
            tv.append(bench.best_time(*var[d][:2], repeats=2))
        mb, mv = (np.asarray(c[0](c[1])) for c in (base[d], var[d]))
        row = dict(
            variant=" ".join(variant),
            ynn=ynn,
            noise=overrides[0] if overrides else None,
            seeds=seeds,
            dtype=d,
            package_periods_per_s=M * N / min(tb),
            variant_periods_per_s=M * N / min(tv),
            ratio=min(tb) / min(tv),
            package_compile_s=base[d][2],
            variant_compile_s=var[d][2],
            max_rel_mse_diff=float(np.max(np.abs(mv - mb) / np.abs(mb))),
        )
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
