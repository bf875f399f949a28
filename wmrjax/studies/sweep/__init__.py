"""Sweeps (`wmrjax sweep`): many closed-loop runs in members-last loops (`rollout.sweep`),
sharded over the devices, resumable.

`spec` reads and validates a sweep file into a `Sweep` and draws its members; `engine` runs
chunks of members sharded over the devices; `store` claims the output folder, keeps the chunks
and writes the results; `tables` gives the PI table; `variants` runs a sweep's [[variant]]
tables side by side.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import numpy as np

from ... import io
from ...config import ConfigError
from ..result import Result
from ..study import source_of
from . import variants
from .engine import RESUME_RTOL, TRACES, chunk_problem, chunks, mesh, run_sweep
from .spec import METRICS, Axis, Sweep, lhs, load_sweep, members
from .store import STATUS, check_paths, read_manifest
from .tables import pi_table

__all__ = [
    "METRICS", "RESUME_RTOL", "STATUS", "TRACES", "Axis", "Sweep", "check_paths", "chunk_problem",
    "SweepResult", "VariantsResult", "chunks", "lhs", "load_sweep", "members", "mesh",
    "read_manifest", "run_sweep",
]  # fmt: skip


@dataclasses.dataclass(frozen=True, kw_only=True)
class SweepResult(Result):
    """One sweep's result: its `table` (a column per axis and metric, one row per member, as
    DIR/results.npz holds it; `read(folder)` reads it back), the sweep file and the Jacobian
    its adaptive law uses (None with adaptation off)."""

    table: dict
    source: str
    source_of_J: str | None = None

    @classmethod
    def read(cls, folder) -> SweepResult:
        folder = Path(folder)
        try:
            with np.load(folder / "results.npz") as z:
                table = {k: z[k] for k in z.files}
            summary = json.loads((folder / "summary.json").read_text())
        except (OSError, ValueError) as e:
            raise ConfigError(f"{folder}: cannot read it as a sweep's folder ({e})") from None
        return cls(workdir=folder, table=dict(table, seconds=summary["seconds"]),
                   source=summary["source"])  # fmt: skip


@dataclasses.dataclass(frozen=True, kw_only=True)
class VariantsResult(Result):
    """A sweep with [[variant]] tables: each variant's `SweepResult` and comparison.md's
    text (empty where there is no PI to compare)."""

    variants: dict
    source: str
    comparison: str


def run(sw: Sweep, workdir, quiet: bool = False, figure=None) -> SweepResult | VariantsResult:
    """`wmrjax sweep`: run or resume the sweep in workdir, then its figure; a sweep with
    [[variant]] tables runs each variant into workdir/<variant>/ (`variants`)."""
    if sw.variants:
        return VariantsResult(
            workdir=Path(workdir), **variants.run_variants(sw, Path(workdir), quiet, figure, _one)
        )
    return _one(sw, Path(workdir), figure, None, quiet)


def _one(sw: Sweep, workdir: Path, figure, bar, quiet: bool = True) -> SweepResult:
    """One sweep into workdir, then its figure; its progress on `bar` if given."""
    from ... import plots  # matplotlib, only when a figure is asked for

    table = run_sweep(sw, workdir, quiet=quiet, bar=bar)
    if (sw.heatmap or sw.profile) and jax.process_index() == 0:

        def column(name):  # a relative vector axis' column holds its multiplier
            return name if name in table else f"{name} (x base)"

        heatmap = tuple(column(n) for n in sw.heatmap) if sw.heatmap else None
        profile = column(sw.profile) if sw.profile else None
        for path in [workdir / "sweep.png"] + ([figure] if figure else []):
            io.write_figure(path, plots.sweep_figure(table, heatmap, profile, Path(sw.source).name))
    J = source_of(sw.base) if sw.base.adaptation.enabled else None
    return SweepResult(workdir=workdir, table=table, source=sw.source, source_of_J=J)


def report(res: SweepResult | VariantsResult) -> str:
    if isinstance(res, VariantsResult):
        lines = [_head(r) for r in res.variants.values()]
        if res.comparison:
            lines += ["", res.comparison]
        folders = ", ".join(f"{r.workdir.name}/" for r in res.variants.values())
        done = "comparison.md, " if res.comparison else ""
        return "\n".join([*lines, f"wrote {res.workdir}/: {done}{folders}"])
    lines = [_head(res)]
    if "PI_mse" in res.table:
        lines += ["", pi_table(res.table)]
    lines.append(f"wrote {res.workdir}/")
    return "\n".join(lines)


def _head(res: SweepResult) -> str:
    """A sweep's first lines: its members, the Jacobian its law uses, its best member."""
    table = res.table
    n = len(table["member"])
    ok = table["status"] == "ok"
    lines = [
        f"{res.source}: {n} members, {int(ok.sum())} ok, {n - int(ok.sum())} diverged, "
        f"{table['seconds']:.1f} s"
    ]
    if res.source_of_J:
        lines.append(f"  the adaptive law's Jacobian: {res.source_of_J}")
    if ok.any():
        best = int(np.argmin(np.where(ok, table["mse"], np.inf)))
        vals = ", ".join(
            f"{k}={table[k][best]}"
            for k in table
            if k not in ("member", "status", "seconds", *METRICS)
            and not k.startswith(("final_", "PI_"))
        )
        lines.append(f"  best MSE {table['mse'][best]:.6g} m² at {vals}")
    return "\n".join(lines)
