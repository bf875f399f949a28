"""Where the compiled loop spends its time, kernel by kernel: the 1024-member, 200-period sweep of
`run.compile_sweep` run once under JAX's profiler, with XLA's CPU kernels traced
(`--xla_cpu_enable_xprof_traceme=true`), and each kernel's total time printed in ns per
member-period of one core (the devices' times summed, divided by members × periods), with how
often it ran per period and per device.  Run by hand:

    python benchmarks/trace_kernels.py [--float64] [--top N]

The tracing adds a fixed cost to every kernel launch, so the small kernels (the substeps' ~20
per substep) read high, and the times add up to more than the untraced loop's; the large
per-period kernels (Adam, the network) are timed about as they run.  A kernel's name is XLA's
(the ops it fused); `--hlo FILE` writes the optimised HLO, to look a name up.  Before the
timing it counts the costly elementwise ops over the members in the kernels of each loop body
(cosines, sines, `wmrjax.trig`'s series, tanh, divisions, square roots); `--libm-trig` compiles
with XLA's own float64 cosine and sine instead of `wmrjax.trig`'s.

`--compile` profiles the cold compile instead (`wmrjax.setup(cache=False)`): the XLA stages'
times (among them the SPMD partitioner, which splits the program over the devices, and Shardy's
sharding propagation within it), and the time spent emitting the kernels of each part of the
program (the entry computation, which initialises the carry, the control period's loop body,
the substep's, other loops), summed over the compiler's threads, and the optimised program's
fusion and loop counts; `--rolled-threefry` compiles with JAX's own CPU lowering of the
Threefry hash instead of `wmrjax.setup()`'s unrolled one.
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--float64", action="store_true")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--hlo", type=Path, help="write the optimised HLO here")
    ap.add_argument("--compile", action="store_true", help="profile the compile, not the run")
    ap.add_argument(
        "--rolled-threefry", action="store_true", help="JAX's own CPU lowering of the hash"
    )
    ap.add_argument(
        "--libm-trig", action="store_true", help="float64 cos/sin by XLA's, not wmrjax.trig's"
    )
    args = ap.parse_args(argv)
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + " --xla_cpu_enable_xprof_traceme=true"
    ).strip()
    import jax

    import wmrjax

    wmrjax.setup(cache=False, unrolled_threefry=not args.rolled_threefry)
    sys.path.insert(0, str(HERE))
    import run as bench

    if args.libm_trig:
        from experiments import patch

        patch(["libm-trig"])

    dtype, M, N = ("float64" if args.float64 else "float32"), 1024, 200
    if args.compile:
        return compile_profile(dtype, M, N, bench)
    compiled, etas, _ = bench.compile_sweep(dtype, M, N)
    if args.hlo:
        args.hlo.write_text(compiled.as_text())
    print("elementwise ops over the members, per run of each loop body and the kernels it calls:")
    for where, ops in transcendentals(compiled.as_text()).items():
        print(f"  {where}: " + ", ".join(f"{n} {op}" for op, n in sorted(ops.items())))
    jax.block_until_ready(compiled(etas))
    total, calls = collections.Counter(), collections.Counter()
    for ev in profiled(lambda: jax.block_until_ready(compiled(etas))):
        total[ev.name] += ev.duration_ns
        calls[ev.name] += 1
    devices = len(jax.devices())
    # XLA's kernels: fusions, copies and the like, not the runtime's wrappers or while loops
    kernels = {
        k: v
        for k, v in total.items()
        if not k.startswith(("$", "Thunk", "Pjit", "while", "conditional"))
        and calls[k] >= N * devices
    }
    per = M * N  # member-periods; the kernels' times are summed over the devices (cores)
    print(f"{dtype}, {M} members on {devices} devices, {N} periods: {len(kernels)} kernels")
    print(f"{'ns / member-period':>18}  {'runs / period':>13}  kernel")
    for name, ns in sorted(kernels.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"{ns / per:18.1f}  {calls[name] / (N * devices):13.0f}  {name}")
    print(f"{sum(kernels.values()) / per:18.1f}  {'':13s}  all {len(kernels)} kernels")
    return 0


def transcendentals(hlo: str) -> dict:
    """The costly elementwise ops on member-sized arrays (a last axis over 1) of the optimised
    HLO, by the loop body whose kernels compute them (the period's, the substep's): cosines and
    sines (XLA's, a C library call each), `wmrjax.trig`'s series (counted by its rounding of
    x 2/π), tanh, divisions and square roots."""
    import re

    from experiments import computations, kernels

    comps = computations(hlo)
    caller = {}  # computation -> the computation whose instruction calls it
    for name, lines in comps.items():
        for line in lines:
            for callee in re.findall(r"(?:calls|to_apply|body|condition)=%([\w.\-]+)", line):
                caller.setdefault(callee, name)
    loops = kernels(hlo)
    parts = {loops["period_body"]: "period loop", loops["substep_body"]: "substep loop"}

    def part(name):
        while name not in parts and name in caller:
            name = caller[name]
        return parts.get(name)

    ops = {"period loop": collections.Counter(), "substep loop": collections.Counter()}
    wanted = {"sine": "sine", "cosine": "cosine", "round-nearest-even": "trig.cos_sin series",
              "tanh": "tanh", "divide": "divide", "sqrt": "sqrt"}  # fmt: skip
    for name, lines in comps.items():
        where = part(name)
        for line in lines if where else ():
            m = re.match(r"\s*(?:ROOT )?%\S+ = \w+\[([\d,]*)\]\S* ([\w-]+)\(", line)
            if m and m.group(2) in wanted and int((m.group(1) or "1").split(",")[-1]) > 1:
                ops[where][wanted[m.group(2)]] += 1
    return ops


def profiled(f) -> list:
    """Every event JAX's profiler recorded while f() ran (XLA's and the runtime's)."""
    import jax
    from jax._src.lib import _profile_data

    with tempfile.TemporaryDirectory() as folder:
        jax.profiler.start_trace(folder)
        f()
        jax.profiler.stop_trace()
        trace = glob.glob(f"{folder}/**/*.xplane.pb", recursive=True)[0]
        profile = _profile_data.ProfileData.from_file(trace)
        return [ev for plane in profile.planes for line in plane.lines for ev in line.events]


def compile_profile(dtype: str, M: int, N: int, bench) -> int:
    """The cold compile of the sweep under the profiler: XLA's stages, then the kernels' emission
    time by the part of the program that runs them."""
    import re

    from experiments import kernels

    out = {}
    events = profiled(lambda: out.setdefault("c", bench.compile_sweep(dtype, M, N)))
    compiled, _, seconds = out["c"]
    print(f"{dtype}, {M} members: compile_sweep {seconds:.2f} s (tracing and lowering included)")
    hlo = compiled.as_text()
    print(f"optimised HLO: {hlo.count(' fusion(')} fusions, {hlo.count(' while(')} while loops")
    # XLA's whole compile, its CPU backend, LLVM's code generation; then, among the HLO passes
    # before the backend, the SPMD partitioner (over the devices) and Shardy's propagation in it
    stages = (
        "PjRtCpuClient::Compile",
        "CpuCompiler::RunBackend",
        "Codegen",
        "spmd-partitioner",
        "shardy-xla",
    )
    for name in stages:
        ns = sum(e.duration_ns for e in events if e.name.split(" (")[0] == name)
        print(f"{ns / 1e9:8.2f} s  {name}")
    part, comp = {}, None  # kernel name -> the computation that holds it
    for line in hlo.splitlines():
        head = re.match(r"^(ENTRY )?%(\S+) .*\{$", line)
        if head:
            comp = "entry" if head.group(1) else head.group(2)
        elif (m := re.match(r"\s*(?:ROOT )?%(\S+) = ", line)) and comp:
            part[m.group(1)] = comp
    loops = kernels(hlo)
    names = {loops["period_body"]: "period loop", loops["substep_body"]: "substep loop"}
    ns, count, each = collections.Counter(), collections.Counter(), []
    for e in events:
        if e.name == "FusionCompiler::Compile":
            stats = dict(e.stats)
            module = stats.get("module", "")
            kernel = module.removeprefix("__compute_module_").removesuffix("_kernel_module")
            where = part.get(kernel, "?")
            where = "entry" if where == "entry" else names.get(where, "other loops")
            ns[where] += e.duration_ns
            count[where] += 1
            each.append((int(stats.get("op_count", 0)), e.duration_ns / 1e6))
    print("kernel emission (MLIR to LLVM IR), summed over the compiler's threads:")
    for where in ("entry", "period loop", "substep loop", "other loops"):
        print(f"{ns[where] / 1e6:8.0f} ms  {count[where]:4d} kernels  {where}")
    if not each:  # `--xla_cpu_use_fusion_emitters=false`: the older emitter writes LLVM IR itself
        print("  (no fusion emitter ran: XLA's fusion emitters are off)")
        return 0
    each.sort()
    ms = sorted(t for _, t in each)
    print(f"per kernel: {ms[0]:.1f} … {ms[-1]:.1f} ms, median {ms[len(ms) // 2]:.1f}; the five of")
    print("fewest ops: " + ", ".join(f"{n} ops {t:.1f} ms" for n, t in each[:5]))
    print("most ops:   " + ", ".join(f"{n} ops {t:.1f} ms" for n, t in each[-5:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
