"""Sweeps (`wmrjax sweep`): many closed-loop runs as one `jit(vmap(run))`, sharded, resumable.

`spec` reads and validates a sweep file into a `Sweep` and draws its members; `engine` runs
chunks of members sharded over the devices; `store` claims the output folder, keeps the chunks
and writes the results.
"""

from .engine import TRACES, chunk_problem, mesh, run_sweep
from .spec import METRICS, Axis, Sweep, lhs, load_sweep, members
from .store import STATUS

__all__ = [
    "METRICS", "STATUS", "TRACES", "Axis", "Sweep", "chunk_problem", "lhs", "load_sweep",
    "members", "mesh", "run_sweep",
]  # fmt: skip


def run(sw: Sweep, workdir, quiet: bool = False, figure=None) -> dict:
    """`wmrjax sweep`: run or resume the sweep in workdir, then its figure."""
    from pathlib import Path

    from ... import io, plots

    workdir = Path(workdir)
    table = run_sweep(sw, workdir, quiet=quiet)
    if sw.heatmap or sw.profile:
        for path in [workdir / "sweep.png"] + ([figure] if figure else []):
            io.write_figure(
                path, plots.sweep_figure(table, sw.heatmap, sw.profile, Path(sw.source).name)
            )
    return dict(table=table, source=sw.source, workdir=workdir)


def report(res: dict) -> str:
    import numpy as np

    table = res["table"]
    n = len(table["member"])
    ok = table["status"] == "ok"
    lines = [
        f"{res['source']}: {n} members, {int(ok.sum())} ok, {n - int(ok.sum())} diverged, "
        f"{table['seconds']:.1f} s"
    ]
    if ok.any():
        best = int(np.argmin(np.where(ok, table["mse"], np.inf)))
        vals = ", ".join(
            f"{k}={table[k][best]}"
            for k in table
            if k not in ("member", "status", "seconds", *METRICS) and not k.startswith("final_")
        )
        lines.append(f"  best MSE {table['mse'][best]:.6g} m² at {vals}")
    lines.append(f"wrote {res['workdir']}/")
    return "\n".join(lines)
