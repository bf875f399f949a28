"""The sweep store: the manifest that claims a folder, the chunk files, and the results.

Each finished chunk is written at once, atomically, under `DIR/chunks/`, beside
`DIR/manifest.json`; a folder holding another sweep is refused.  At the end the chunks are
collected into `results.npz`, `results.csv` and `summary.json`.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from ... import io
from ...config import ConfigError
from .spec import METRICS, Sweep

STATUS = {0: "ok", 1: "diverged: non-finite state", 2: "diverged: error above bound"}


def claim(out: Path, manifest: dict, sw: Sweep):
    """Refuse a non-empty folder that holds another sweep; write the manifest otherwise."""
    mf = out / "manifest.json"
    if mf.exists():
        old = json.loads(mf.read_text())
        if old.get("digest") == manifest["digest"] and old.get("chunk") == manifest["chunk"]:
            return
        raise ConfigError(
            f"{sw.source}: --out {out}: holds the results of a different sweep "
            f"({old.get('source')}, digest {old.get('digest')}); refusing to "
            "overwrite them (choose another --out)"
        )
    if out.exists() and any(out.iterdir()):
        raise ConfigError(
            f"{sw.source}: --out {out}: is not empty and holds no sweep manifest; "
            "refusing to write into it (choose another --out)"
        )
    if jax.process_index() == 0:
        io.write_json(mf, manifest)


def collect(out: Path, sw: Sweep, values: dict, n_chunks: int) -> dict:
    parts = [dict(np.load(out / "chunks" / f"chunk_{c:05d}.npz")) for c in range(n_chunks)]
    res = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    cols = {"member": res.pop("members")}
    for a in sw.axes:
        v = values[a.name]
        if a.key == "reference":
            cols[a.name] = np.asarray([a.values[i] for i in v])
        elif v.ndim == 2:  # vector values: one column per element
            cols.update({f"{a.name}[{j}]": v[:, j] for j in range(v.shape[1])})
        elif a.relative:  # the value the member ran with, not its multiplier
            section, field = a.key.split(".", 1)
            b = getattr(getattr(sw.base, section), field)
            if isinstance(b, tuple) and a.index is None:
                cols[f"{a.name} (x base)"] = v
            else:
                cols[a.name] = v * (b[a.index] if isinstance(b, tuple) else b)
        else:
            cols[a.name] = v
    for k in METRICS:
        cols[k] = res[k]
    for i, g in enumerate(("K_x", "K_y", "K_theta")):
        cols[f"final_{g}"] = res["final_gains"][:, i]
    cols["status"] = np.asarray([STATUS[int(s)] for s in res["status"]])
    return cols


def write_results(out: Path, sw: Sweep, table: dict):
    cols = {k: v for k, v in table.items() if k != "seconds"}
    io.write_npz(out / "results.npz", cols)
    names = list(cols)
    lines = [",".join(names)]
    for i in range(len(cols["member"])):
        lines.append(",".join(_csv(cols[k][i]) for k in names))
    io.write_text(out / "results.csv", "\n".join(lines) + "\n")
    ok = cols["status"] == "ok"
    order = np.argsort(np.where(ok, cols["mse"], np.inf))[: min(10, int(ok.sum()))]
    best = [{k: _py(cols[k][i]) for k in names} for i in order]
    io.write_json(
        out / "summary.json",
        dict(
            source=sw.source,
            members=len(cols["member"]),
            ok=int(ok.sum()),
            diverged=int((~ok).sum()),
            seconds=table["seconds"],
            devices=jax.device_count(),
            best=best,
            provenance=io.provenance(),
        ),
    )


def _py(x):
    return x.item() if hasattr(x, "item") else x


def _csv(x):
    x = _py(x)
    if isinstance(x, str):
        return '"' + x.replace('"', '""') + '"' if "," in x else x
    return repr(x) if isinstance(x, float) else str(x)
