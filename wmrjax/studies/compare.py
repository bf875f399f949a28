"""`wmrjax compare DIR...`: overlay run folders that `wmrjax run` wrote, on one reference and
horizon: x–y paths, e_tr(t) (Eq. 63), the commanded and measured velocities and the gains, and
a metrics table (Eq. 64–66) with the PI of each run against the first (Eq. 67), printed and
written beside the figure (NAME.md)."""

from __future__ import annotations

from pathlib import Path

from .. import io, metrics, plots
from ..config import ConfigError

ROWS = (("MSE [m²]", "mse"), ("RMSE [m]", "rmse"), ("max error [m]", "max_error"),
        ("SMC_u", "smc_u"), ("SMC_ω", "smc_w"))  # fmt: skip


def _differs(a: dict, b: dict, section: str):
    """The first key of [section] whose value differs between two config dicts, or None."""
    keys = sorted(set(a[section]) | set(b[section]), key=lambda k: (k != "kind", k))
    for k in keys:
        if a[section].get(k) != b[section].get(k):
            return k, a[section].get(k), b[section].get(k)
    return None


def load(folders, labels=None) -> dict:
    """The run folders, checked to share the first one's reference and horizon (one line
    naming the folder and the difference otherwise), with their labels."""
    folders = [Path(f) for f in folders]
    if labels is not None and len(labels) != len(folders):
        raise ConfigError(
            f"--labels: {len(labels)} given for {len(folders)} folders (expected one per folder)"
        )
    runs = [io.read_run(f) for f in folders]
    first = runs[0]
    for r in runs[1:]:
        d = _differs(r["config"], first["config"], "reference")
        if d:
            raise ConfigError(
                f"{r['folder']}: [reference] {d[0]} is {d[1]!r}, {first['folder']}'s is {d[2]!r} "
                "(compare overlays runs on the same reference)"
            )
        for k in ("duration", "control_period"):
            v, v0 = r["config"]["sim"][k], first["config"]["sim"][k]
            if v != v0:
                raise ConfigError(
                    f"{r['folder']}: [sim] {k} is {v}, {first['folder']}'s is {v0} "
                    "(compare overlays runs on the same horizon)"
                )
    labels = labels or [r["folder"].name for r in runs]
    return dict(runs=runs, labels=list(labels))


def table(spec: dict) -> list[dict]:
    """Per run: its metrics and its PI against the first run (None where either diverged)."""
    base = spec["runs"][0]["metrics"]
    out = []
    for label, r in zip(spec["labels"], spec["runs"]):
        m = r["metrics"]
        ok = m.get("status", "ok") == "ok" and base.get("status", "ok") == "ok"
        out.append(
            dict(
                label=label,
                folder=str(r["folder"]),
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


def run(spec: dict, workdir: Path) -> dict:
    """`wmrjax compare`: the figure at workdir (a file name) and its table beside it (.md)."""
    out = Path(workdir)
    rows = table(spec)
    md = markdown(rows)
    logs = [metrics.unwrap_log(r["log"]) for r in spec["runs"]]
    io.write_figure(out, plots.compare_figure(logs, spec["labels"]))
    io.write_text(out.with_suffix(".md"), md)
    return dict(rows=rows, markdown=md, out=out)


def report(res: dict) -> str:
    return res["markdown"] + f"wrote {res['out']} and {res['out'].with_suffix('.md')}"
