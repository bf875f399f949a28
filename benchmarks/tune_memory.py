"""Peak memory of one gradient of the rollout loss (`wmrjax tune`'s step) against the horizon,
with and without `jax.checkpoint` on the period step.  Each case runs in a fresh process.

    python benchmarks/tune_memory.py

The loop is configs/table1.toml (NN-adaptive, warm-up off), float64, one member; the gradient
is taken with respect to the initial gains.  Appends a section to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
CODE = """
import resource, sys, jax
import wmrjax
wmrjax.setup(cache=False)
from wmrjax.studies import tune
periods, ck = int(sys.argv[1]), sys.argv[2] == "1"
c = wmrjax.load({cfg!r}, ["network.warmup=0", f"sim.duration={{periods * 0.05}}"])
pb = wmrjax.to_problem(c)
refs, s0s = tune.members(c, (), ())
th = tune.initial_theta(c, ("controller.gains",))
g = jax.jit(jax.grad(lambda t: tune.loss_fn(t, pb, refs, s0s, c.tune, ck)[0]))(th)
jax.block_until_ready(g)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def peak(periods: int, checkpoint: bool) -> float:
    code = CODE.format(cfg=str(HERE.parent / "configs" / "table1.toml"))
    p = subprocess.run(
        [sys.executable, "-c", code, str(periods), str(int(checkpoint))],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(p.stdout.strip().splitlines()[-1])


def main():
    horizons = (500, 8000, 32000)
    rows = [(h, peak(h, False), peak(h, True)) for h in horizons]
    lines = [
        "",
        "## Memory of a rollout gradient (`python benchmarks/tune_memory.py`)",
        "",
        "Peak RSS of a fresh process taking one gradient of the Table 1 loop's MSE with "
        "respect to the gains (float64, one member, warm-up off):",
        "",
        "| periods | without checkpoint [MiB] | with jax.checkpoint [MiB] |",
        "|---|---|---|",
    ]
    lines += [f"| {h} | {a:.0f} | {b:.0f} |" for h, a, b in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    results = HERE / "RESULTS.md"
    old = results.read_text() if results.exists() else ""
    old = old.split("\n## Memory of a rollout gradient")[0].rstrip("\n") + "\n"
    results.write_text(old + text)


if __name__ == "__main__":
    main()
