"""The golden record: the numbers every shipped config and every command's main output give.

A refactor moves no number.  This script runs each command of the CLI into a temporary folder,
reads the numbers back from the files the command wrote (so it depends only on the CLI and its
output files, not on the library's internals), and either writes them to `golden.json` beside
this file (`--write`) or compares them with it and prints every difference.

    python tests/golden/record.py            # compare (exit 1 on any difference)
    python tests/golden/record.py --write    # record anew (say why in the commit message)
    python tests/golden/record.py --only runs,table1
    python tests/golden/record.py --stock --rtol 1e-9   # without the CPU tuning, to a tolerance

The record is made as the `wmrjax` script runs, with the CPU tuning (`setup(cpu_tuning=True)`);
`--stock` runs with stock JAX and XLA (`setup()`) and `--rtol` compares to a relative tolerance.

Parts: `runs` (every shipped run config), `table1` and `table1_pioneer3dx` (each with its η
studies), `jacobians`, `claims`, `sweep` (configs/sweep_eta_gamma.toml), `tune`
(configs/tune.toml, 5 steps), `robustness` (16 draws), `calibrate` (calibrate.toml beside
this file: the shipped family, one short cell), `transfer` (table1.toml, --quick).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("golden.json")
RUN_CONFIGS = (
    "linear", "sinusoid", "circle", "square", "figure8", "table1", "disturbance",
    "table1_pioneer3dx",
)  # fmt: skip
PARTS = (
    "runs", "table1", "table1_pioneer3dx", "jacobians", "claims", "sweep", "tune", "robustness",
    "calibrate", "transfer",
)  # fmt: skip


def _cli(*argv):
    from wmrjax.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        rc = main([str(a) for a in argv])
    if rc != 0:
        raise RuntimeError(f"wmrjax {' '.join(map(str, argv))} exited {rc}")
    return buf.getvalue()


def _flat(prefix: str, obj, out: dict):
    """Every number (and bool) of a JSON tree as {dotted.path: value}; a chaotic seed (one
    whose 1e-12 nudge moves its PI by more than 5 points, `verdicts.chaos`) by its flag alone,
    and a row whose first seed is chaotic by its seeds alone, so that a chaotic cell compares
    by its flag, not its digits."""
    if isinstance(obj, dict) and obj.get("chaotic") is True:
        if "per_seed" not in obj:
            out[f"{prefix}.chaotic"] = True
            return
        obj = {k: v for k, v in obj.items() if k == "per_seed" or isinstance(v, str)}
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k in ("provenance", "seconds", "config", "source", "sets") or (
                k == "command" and not isinstance(v, dict)  # a dict: calibrate's bound source
            ):
                continue
            _flat(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _flat(f"{prefix}[{i}]", v, out)
    elif isinstance(obj, bool) or isinstance(obj, (int, float)) or obj is None:
        out[prefix] = obj
    elif isinstance(obj, str) and prefix.endswith(("status", "holds", "verdict")):
        out[prefix] = obj


def _json(path: Path):
    return json.loads(path.read_text())


def collect(parts=PARTS) -> dict:
    out: dict = {}
    cfg = ROOT / "configs"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "runs" in parts:
            for name in RUN_CONFIGS:
                _cli("run", cfg / f"{name}.toml", "--out", tmp / name, "--no-figure")
                _flat(f"runs.{name}", _json(tmp / name / "metrics.json"), out)
        if "table1" in parts:
            _cli("table1", cfg / "table1.toml", "--out", tmp / "t1")
            _flat("table1", _json(tmp / "t1" / "table1.json"), out)
        if "table1_pioneer3dx" in parts:
            _cli("table1", cfg / "table1_pioneer3dx.toml", "--out", tmp / "t1p")
            _flat("table1_pioneer3dx", _json(tmp / "t1p" / "table1.json"), out)
        if "jacobians" in parts:
            _cli("jacobians", cfg / "table1.toml", "--out", tmp / "jac")
            j = _json(tmp / "jac" / "jacobians.json")
            _flat("jacobians", {k: j[k] for k in ("stats", "per_seed")}, out)
        if "claims" in parts:
            _cli("claims", "--out", tmp / "claims")
            for c in _json(tmp / "claims" / "claims.json")["claims"]:
                _flat(f"claims.{c['id']}", {k: c.get(k) for k in ("values", "holds")}, out)
        if "sweep" in parts:
            _cli("sweep", cfg / "sweep_eta_gamma.toml", "--out", tmp / "sw", "--quiet")
            res = np.load(tmp / "sw" / "results.npz")
            for k in res.files:
                if res[k].dtype.kind in "fiu":
                    _flat(f"sweep.{k}", res[k].tolist(), out)
                else:
                    _flat(f"sweep.{k}.status", [str(x) for x in res[k]], out)
        if "tune" in parts:
            _cli("tune", cfg / "tune.toml", "--out", tmp / "tune", "--set", "tune.steps=5")
            t = _json(tmp / "tune" / "tune.json")
            _flat(
                "tune",
                {k: t[k] for k in ("initial", "tuned", "history", "evaluation") if k in t},
                out,
            )
        if "robustness" in parts:
            _cli(
                "robustness",
                cfg / "robustness.toml",
                "--out",
                tmp / "rob",
                "--samples",
                "16",
                "--quiet",
            )
            _flat("robustness", _json(tmp / "rob" / "robustness.json"), out)
        if "transfer" in parts:
            _cli("transfer", cfg / "table1.toml", "--quick", "--out", tmp / "tr", "--quiet")
            t = _json(tmp / "tr" / "transfer.json")
            _flat("transfer", {k: t[k] for k in ("tuned_gains", "conditions")}, out)
        if "calibrate" in parts:
            _cli("calibrate", GOLDEN.with_name("calibrate.toml"), "--out", tmp / "cal", "--quiet")
            _flat("calibrate", _json(tmp / "cal" / "calibration.json"), out)
    return out


def compare(new: dict, old: dict, rtol: float = 0.0) -> list[str]:
    diffs = []
    for k in sorted(set(new) | set(old)):
        if k not in old or k not in new:
            diffs.append(f"{k}: {'new' if k not in old else 'missing'}")
            continue
        a, b = old[k], new[k]
        floats = isinstance(a, float) and isinstance(b, float)
        same = a == b or (floats and math.isnan(a) and math.isnan(b))
        same = same or (floats and math.isclose(a, b, rel_tol=rtol, abs_tol=1e-300))
        if not same:
            rel = ""
            if isinstance(a, (int, float)) and isinstance(b, (int, float)) and a:
                rel = f" (rel {abs(b - a) / abs(a):.2e})"
            diffs.append(f"{k}: {a!r} -> {b!r}{rel}")
    return diffs


def by_part(diffs: list[str]) -> list[tuple]:
    """(part, how many differ, the largest relative difference, its key) per part."""
    parts: dict = {}
    for d in diffs:
        k = d.split(": ")[0]
        rel = float(d.rsplit("(rel ", 1)[1][:-1]) if d.endswith(")") else math.inf
        n, top, at = parts.get(k.split(".")[0], (0, -1.0, ""))
        parts[k.split(".")[0]] = (n + 1, *((rel, k) if rel > top else (top, at)))
    return [(p, *v) for p, v in sorted(parts.items())]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="record golden.json anew")
    p.add_argument("--only", default=",".join(PARTS), help="comma-separated parts")
    p.add_argument("--stock", action="store_true", help="without the CPU tuning")
    p.add_argument("--rtol", type=float, default=0.0, help="relative tolerance (default: exact)")
    a = p.parse_args(argv)
    parts = tuple(a.only.split(","))
    import wmrjax

    if a.stock and a.write:
        p.error("the record is written with the CPU tuning, as the wmrjax script runs")
    wmrjax.setup(cpu_tuning=not a.stock)
    new = collect(parts)
    if a.write:
        old = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        old = {k: v for k, v in old.items() if k.split(".")[0] not in parts}
        GOLDEN.write_text(json.dumps(dict(sorted({**old, **new}.items())), indent=1) + "\n")
        print(f"wrote {len(new)} numbers to {GOLDEN}")
        return 0
    old = {k: v for k, v in json.loads(GOLDEN.read_text()).items() if k.split(".")[0] in parts}
    diffs = compare(new, old, a.rtol)
    how = f" beyond {a.rtol:g} relative" if a.rtol else ""
    print(f"{len(new)} numbers compared with {GOLDEN.name}: {len(diffs)} differ{how}")
    for d in diffs[:200]:
        print("  " + d)
    for part, n, rel, k in by_part(diffs):  # every difference counted, not only the 200 above
        print(f"{part}: {n} differ, the largest by {rel:.2e} ({k})")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
