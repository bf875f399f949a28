"""Sweeps (`wmrjax sweep`): many closed-loop runs in members-last loops (`rollout.sweep`),
sharded over the devices, resumable.

`spec` reads and validates a sweep file into a `Sweep` and draws its members; `engine` runs
chunks of members sharded over the devices; `store` claims the output folder, keeps the chunks
and writes the results.
"""

from pathlib import Path

import numpy as np

from ... import io
from ..study import source_of
from .engine import RESUME_RTOL, TRACES, chunk_problem, chunks, mesh, run_sweep
from .spec import METRICS, Axis, Sweep, lhs, load_sweep, members
from .store import PI_METRICS, STATUS, check_paths, read_manifest

__all__ = [
    "METRICS", "RESUME_RTOL", "STATUS", "TRACES", "Axis", "Sweep", "check_paths", "chunk_problem",
    "chunks", "lhs", "load_sweep", "members", "mesh", "read_manifest", "run_sweep",
]  # fmt: skip


def run(sw: Sweep, workdir, quiet: bool = False, figure=None) -> dict:
    """`wmrjax sweep`: run or resume the sweep in workdir, then its figure."""
    from ... import plots  # matplotlib, only when a figure is asked for

    workdir = Path(workdir)
    table = run_sweep(sw, workdir, quiet=quiet)
    if sw.heatmap or sw.profile:

        def column(name):  # a relative vector axis' column holds its multiplier
            return name if name in table else f"{name} (x base)"

        heatmap = tuple(column(n) for n in sw.heatmap) if sw.heatmap else None
        profile = column(sw.profile) if sw.profile else None
        for path in [workdir / "sweep.png"] + ([figure] if figure else []):
            io.write_figure(path, plots.sweep_figure(table, heatmap, profile, Path(sw.source).name))
    J = source_of(sw.base) if sw.base.adaptation.enabled else None
    return dict(table=table, source=sw.source, workdir=workdir, source_of_J=J)


def report(res: dict) -> str:
    table = res["table"]
    n = len(table["member"])
    ok = table["status"] == "ok"
    lines = [
        f"{res['source']}: {n} members, {int(ok.sum())} ok, {n - int(ok.sum())} diverged, "
        f"{table['seconds']:.1f} s"
    ]
    if res.get("source_of_J"):
        lines.append(f"  the adaptive law's Jacobian: {res['source_of_J']}")
    if ok.any():
        best = int(np.argmin(np.where(ok, table["mse"], np.inf)))
        vals = ", ".join(
            f"{k}={table[k][best]}"
            for k in table
            if k not in ("member", "status", "seconds", *METRICS)
            and not k.startswith(("final_", "PI_"))
        )
        lines.append(f"  best MSE {table['mse'][best]:.6g} m² at {vals}")
    if "PI_mse" in table:
        lines += ["", _pi_table(table)]
    lines.append(f"wrote {res['workdir']}/")
    return "\n".join(lines)


def _pi_table(table: dict, most: int = 60) -> str:
    """The adaptive members' PI against their η = 0 (fixed-gain) twins, as a markdown table;
    with a `network.seed` axis, one row per setting of the other axes: the median and range of
    the PI over the seeds, and how many seeds are not finite."""
    skip = {"member", "status", "seconds", *METRICS}
    axes = [k for k in table if k not in skip and not k.startswith(("final_", "PI_"))]
    pis = tuple(f"PI_{k}" for k in PI_METRICS)
    adaptive = np.flatnonzero(np.asarray(table["adaptation.eta"], float) != 0.0)
    seeded = "network.seed" in axes
    shown = [k for k in axes if k != "network.seed"]
    groups: dict = {}
    for i in adaptive:
        groups.setdefault(tuple(str(table[k][i]) for k in shown), []).append(i)

    def fmt(k, i):
        return table[k][i] if isinstance(table[k][i], str) else f"{table[k][i]:.4g}"

    def pi(k, rows):
        v = np.asarray(table[k], float)[rows]
        ok = np.isfinite(v)
        if not ok.any():  # these members or their fixed-gain twins diverged
            mine = [table["status"][i] != "ok" for i in rows]
            if all(mine):
                return "diverged"
            return "fixed-gain twin diverged" if not any(mine) else "diverged, or its twin"
        if len(rows) == 1:
            return f"{v[0]:.1f} %"
        bad = f"; {int((~ok).sum())} of {len(v)} not finite" if not ok.all() else ""
        return f"{np.median(v[ok]):.1f} % ({v[ok].min():.1f} … {v[ok].max():.1f}{bad})"

    names = ["PI MSE", "PI MSE t < T_tr", "PI MSE t ≥ T_tr", "PI SMC_u", "PI SMC_ω"]
    note = ""
    if seeded:
        n = len(set(table["network.seed"]))
        note = f", median (min … max) over {n} network seeds (of those whose PI is finite)"
    head = "| " + " | ".join([*shown, *names]) + " |"
    lines = [f"PI against the same member with η = 0 (fixed gains){note}:", "", head]
    lines.append("|" + "---|" * (len(shown) + len(names)))
    for rows in list(groups.values())[:most]:
        cells = [*(fmt(k, rows[0]) for k in shown), *(pi(k, rows) for k in pis)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
