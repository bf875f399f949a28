"""Benchmark of the NN-adaptive closed loop (issue: sweeps at scale).  Run by hand:

    python benchmarks/run.py [--quick]

Measures, on this machine, in one run:
- throughput in control periods per second of the full NN-adaptive loop (10 plant substeps per
  period, the network trained and its Jacobian taken every period, the gains adapted every
  period; warm-up off, metrics-only mode) for 1, 64, 1024 and 8192 members, float32 and float64,
  each member with its own η so that the batch is not one repeated computation;
- compile time of each;
- time against horizon and members (linearity);
- peak resident memory in metrics-only mode against the horizon (each in a fresh process);
- a plain numpy implementation of the same loop (`numpy_loop.py`), checked to give the same MSE
  as wmrjax in float64, and the speed-up of wmrjax's 1024-member float32 sweep over it.
Writes benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def problem(dtype: str, periods: int):
    import wmrjax

    cfg = wmrjax.load(
        ROOT / "configs" / "table1.toml",
        [f"sim.dtype='{dtype}'", "network.warmup=0", f"sim.duration={periods * 0.05}"],
    )
    return cfg, wmrjax.to_problem(cfg)


def sweep_fn(pb):
    import equinox as eqx
    import jax

    from wmrjax.rollout import run

    def one(eta):
        return run(eqx.tree_at(lambda p: p.gains.law.eta, pb, eta), log=False).metrics.mse

    return jax.jit(jax.vmap(one))


def time_sweep(dtype: str, members: int, periods: int, repeats: int = 3):
    import jax
    import jax.numpy as jnp
    from jax.sharding import NamedSharding, PartitionSpec

    from wmrjax.studies import sweep

    _, pb = problem(dtype, periods)
    eta = pb.gains.law.eta
    etas = eta * jnp.linspace(0.5, 2.0, members, dtype=eta.dtype)[:, None]
    m = sweep.mesh()
    if members % m.size == 0:  # shard the members over the devices, as `wmrjax sweep` does
        etas = jax.device_put(etas, NamedSharding(m, PartitionSpec("members")))
    f = sweep_fn(pb)
    t0 = time.perf_counter()
    compiled = f.lower(etas).compile()
    t_compile = time.perf_counter() - t0
    jax.block_until_ready(compiled(etas))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(etas))
        ts.append(time.perf_counter() - t0)
    t = min(ts)
    return dict(
        dtype=dtype,
        members=members,
        periods=periods,
        compile_s=t_compile,
        run_s=t,
        periods_per_s=members * periods / t,
        devices=len(etas.sharding.device_set),
    )


def numpy_check(periods: int):
    """wmrjax (float64, one member) against the numpy loop: same MSE, and their times."""
    import equinox as eqx
    import jax
    import numpy as np

    sys.path.insert(0, str(HERE))
    import numpy_loop

    from wmrjax import rollout

    cfg, pb = problem("float64", periods)
    carry = eqx.filter_jit(rollout.init)(pb)
    mlp = eqx.combine(carry.sources[0].params, pb.gains.source.static(pb.s0.dtype))
    net = dict(
        W1=mlp.layers[0].weight,
        b1=mlp.layers[0].bias,
        W2=mlp.layers[1].weight,
        b2=mlp.layers[1].bias,
    )
    r, ad, rb = cfg.robot, cfg.adaptation, cfg.reference
    p = dict(
        m=r.mass,
        I_c=r.inertia,
        a=r.com_offset,
        R=r.wheel_radius,
        L=r.half_axle,
        tau_max=r.torque_limit,
        kp=cfg.velocity_loop.kp,
        kd=cfg.velocity_loop.kd,
        Ts=cfg.sim.control_period,
        n=cfg.sim.substeps,
        gamma=ad.gamma,
        eta=ad.eta,
        beta=ad.beta,
        K_min=ad.gain_min,
        K_max=ad.gain_max,
        lr=cfg.network.learning_rate,
        v=rb.speed,
        A=rb.amplitude,
        P=rb.period,
        s0=cfg.sim.initial_pose + cfg.sim.initial_velocity,
        K0=cfg.controller.gains,
    )
    t0 = time.perf_counter()
    ref = numpy_loop.run(p, {k: np.asarray(v) for k, v in net.items()}, periods)
    t_np = time.perf_counter() - t0
    out = jax.jit(lambda q: rollout.run(q, log=False))(pb).metrics
    return dict(
        periods=periods,
        numpy_s=t_np,
        numpy_periods_per_s=periods / t_np,
        numpy_mse=ref["mse"],
        wmrjax_mse=float(out.mse),
        numpy_smc_w=ref["smc_w"],
        wmrjax_smc_w=float(out.smc_w),
        mse_rel_diff=abs(ref["mse"] - float(out.mse)) / ref["mse"],
    )


def peak_memory(periods: int, members: int) -> float:
    """Peak RSS [MiB] of a fresh process running one metrics-only sweep of that horizon."""
    code = (
        f"import sys; sys.path.insert(0, {str(HERE)!r}); import run as b, resource, jax; "
        f"r = b.time_sweep('float32', {members}, {periods}, repeats=1); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(p.stdout.strip().splitlines()[-1])


def machine() -> str:
    import jax

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"jax {jax.__version__} on {jax.default_backend()} ({jax.devices()[0].device_kind})"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer periods, no 8192 (a smoke run)")
    ap.add_argument("--out", type=Path, default=HERE / "RESULTS.md")
    args = ap.parse_args()
    import wmrjax

    wmrjax.setup()

    P = 50 if args.quick else 200
    sizes = (1, 64, 1024) if args.quick else (1, 64, 1024, 8192)
    rows = [time_sweep(d, b, P) for d in ("float32", "float64") for b in sizes]
    for r in rows:
        print(json.dumps(r))
    horizon = [time_sweep("float32", 1024, h, repeats=2) for h in (P, 2 * P, 4 * P)]
    check = numpy_check(P)
    print(json.dumps(check))
    mem = [] if args.quick else [(h, peak_memory(h, 64)) for h in (1000, 10000, 100000)]
    f32 = next(r for r in rows if r["dtype"] == "float32" and r["members"] == 1024)
    speedup = f32["periods_per_s"] / check["numpy_periods_per_s"]

    lines = [
        "# Benchmark: the NN-adaptive closed loop",
        "",
        f"Machine: {machine()}.  Command: `python benchmarks/run.py"
        f"{' --quick' if args.quick else ''}`.",
        "",
        "The loop: configs/table1.toml (10 substeps per period, the network trained and its "
        "Jacobian taken every period, the gains adapted every period), warm-up off, "
        f"metrics-only mode, {P} periods, every member with its own η; the members are "
        "sharded over the JAX devices (wmrjax exposes one CPU device per core).",
        "",
        "| dtype | members | devices | compile [s] | run [s] | control periods / s |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['dtype']} | {r['members']} | {r['devices']} | {r['compile_s']:.2f} | "
        f"{r['run_s']:.4f} | {r['periods_per_s']:.3g} |"
        for r in rows
    ]
    lines += [
        "",
        "Time against horizon (float32, 1024 members):",
        "",
        "| periods | run [s] | periods / s |",
        "|---|---|---|",
    ]
    lines += [f"| {r['periods']} | {r['run_s']:.4f} | {r['periods_per_s']:.3g} |" for r in horizon]
    lines += [
        "",
        "Numpy loop (one robot, float64, a Python loop over periods and substeps, "
        "`benchmarks/numpy_loop.py`) against wmrjax on the same run:",
        "",
        f"- MSE numpy {check['numpy_mse']:.12g}, wmrjax {check['wmrjax_mse']:.12g} "
        f"(relative difference {check['mse_rel_diff']:.2g}); SMC_ω numpy "
        f"{check['numpy_smc_w']:.10g}, wmrjax {check['wmrjax_smc_w']:.10g}",
        f"- numpy: {check['numpy_periods_per_s']:.3g} periods / s",
        f"- **speed-up of the 1024-member float32 sweep over the numpy loop: {speedup:.0f}×**",
    ]
    if mem:
        lines += [
            "",
            "Peak resident memory of a fresh process, metrics-only, 64 members, float32:",
            "",
            "| periods | peak RSS [MiB] |",
            "|---|---|",
        ]
        lines += [f"| {h} | {m:.0f} |" for h, m in mem]
    # keep the section benchmarks/tune_memory.py appends to the same file
    old = args.out.read_text() if args.out.exists() else ""
    mark = "\n## Memory of a rollout gradient"
    kept = old[old.index(mark) :] if mark in old else ""
    args.out.write_text("\n".join(lines) + "\n" + kept)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
