"""`wmrjax compare DIR...`: overlay run folders that `wmrjax run` wrote, on one reference and
horizon: x–y paths, e_tr(t) (Eq. 63), the commanded and measured velocities and the gains, and
a metrics table (Eq. 64–66) with the PI of each run against the first (Eq. 67), printed and
written beside the figure (NAME.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .. import io, metrics, plots
from ..config import ConfigError
from .result import Result
from .run import RunResult

ROWS = (("MSE [m²]", "mse"), ("RMSE [m]", "rmse"), ("max error [m]", "max_error"),
        ("SMC_u", "smc_u"), ("SMC_ω", "smc_w"))  # fmt: skip


@dataclasses.dataclass(frozen=True)
class CompareSpec:
    """The run folders to overlay (`RunResult.read`) and their labels."""

    runs: tuple
    labels: tuple


def _differs(a: dict, b: dict, section: str):
    """The first key of [section] whose value differs between two config dicts, or None."""
    keys = sorted(set(a[section]) | set(b[section]), key=lambda k: (k != "kind", k))
    for k in keys:
        if a[section].get(k) != b[section].get(k):
            return k, a[section].get(k), b[section].get(k)
    return None


def load(folders, labels=None) -> CompareSpec:
    """The run folders, checked to share the first one's reference and horizon (one line
    naming the folder and the difference otherwise), with their labels."""
    folders = [Path(f) for f in folders]
    if labels is not None and len(labels) != len(folders):
        raise ConfigError(
            f"--labels: {len(labels)} given for {len(folders)} folders (expected one per folder)"
        )
    runs = [RunResult.read(f) for f in folders]
    first = runs[0]
    for r in runs[1:]:
        d = _differs(r.config, first.config, "reference")
        if d:
            raise ConfigError(
                f"{r.workdir}: [reference] {d[0]} is {d[1]!r}, {first.workdir}'s is {d[2]!r} "
                "(compare overlays runs on the same reference)"
            )
        for k in ("duration", "control_period"):
            v, v0 = r.config["sim"][k], first.config["sim"][k]
            if v != v0:
                raise ConfigError(
                    f"{r.workdir}: [sim] {k} is {v}, {first.workdir}'s is {v0} "
                    "(compare overlays runs on the same horizon)"
                )
    labels = labels or [r.workdir.name for r in runs]
    return CompareSpec(tuple(runs), tuple(labels))


def table(spec: CompareSpec) -> list[dict]:
    """Per run: its metrics and its PI against the first run (None where either diverged)."""
    base = spec.runs[0].metrics
    out = []
    for label, r in zip(spec.labels, spec.runs):
        m = r.metrics
        ok = m.get("status", "ok") == "ok" and base.get("status", "ok") == "ok"
        out.append(
            dict(
                label=label,
                folder=str(r.workdir),
                status=m.get("status", "ok"),
                **{k: m.get(k) for _, k in ROWS},
                final_gains=m.get("final_gains"),
                PI={
                    k: metrics.PI(base[k], m[k]) if ok else None for k in ("mse", "smc_u", "smc_w")
                },
            )
        )
    return out


def markdown(rows: list[dict]) -> str:
    def num(x):
        return "—" if x is None else f"{x:.6g}"

    def pct(x):
        return "—" if x is None else f"{x:.2f} %"

    head = (
        "| run | "
        + " | ".join(n for n, _ in ROWS)
        + " | final gains | PI MSE | PI SMC_u | PI SMC_ω |"
    )
    lines = [head, "|" + "---|" * (len(ROWS) + 5)]
    for r in rows:
        g = (
            "—"
            if not r["final_gains"]
            else "(" + ", ".join(f"{x:.4g}" for x in r["final_gains"]) + ")"
        )
        cells = [num(r[k]) if r["status"] == "ok" else "diverged" for _, k in ROWS]
        pis = [pct(r["PI"][k]) for k in ("mse", "smc_u", "smc_w")]
        lines.append(f"| {r['label']} | " + " | ".join([*cells, g, *pis]) + " |")
    return (
        "\n".join(lines) + f"\n\nPI (Eq. 67) of each run against the first, {rows[0]['label']}.\n"
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class CompareResult(Result):
    """`wmrjax compare`'s result: the figure (`workdir`, a file) and, beside it (.md), the
    table of `rows`."""

    rows: list  # `table`


def run(spec: CompareSpec, workdir: Path) -> CompareResult:
    """`wmrjax compare`: the figure at workdir (a file name) and its table beside it (.md)."""
    out = Path(workdir)
    rows = table(spec)
    logs = [metrics.unwrap_log(r.log) for r in spec.runs]
    io.write_figure(out, plots.compare_figure(logs, list(spec.labels)))
    io.write_text(out.with_suffix(".md"), markdown(rows))
    return CompareResult(workdir=out, rows=rows)


def report(res: CompareResult) -> str:
    return markdown(res.rows) + f"wrote {res.workdir} and {res.workdir.with_suffix('.md')}"
