"""A sweep's [[variant]] tables: the whole sweep once per variant, side by side.

Each variant is a sweep of its own (its base changed by its `set`, a static key such as
`network.inputs` too) in DIR/<variant>/, claimed, chunked and resumed as any sweep; every
folder is checked before the first one runs.  DIR/comparison.md holds one PI table with each
setting's variants in adjacent rows, and whether they agree (`verdicts.readings_agree`: one sign
in every seed, medians within a factor of two); variants that differ only in the network's
reading are said to agree or to depend on the network's reading.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from ... import io
from ...config import ConfigError
from ...progress import Bar
from .engine import chunks
from .spec import Sweep, folder_of, members
from .store import check_claim, manifest_of
from .tables import pi_table

OUTPUTS = ("comparison.md",)


def figure_of(figure: Path, name: str) -> Path:
    """`--figure PATH` of a variant: PATH with the variant's folder name before its suffix."""
    return figure.with_name(f"{figure.stem}-{folder_of(name)}{figure.suffix}")


def check_folder(sw: Sweep, out: Path, figure: Path | None) -> None:
    """Refuse `out` where it holds what this sweep does not write, or where a variant's folder
    holds another sweep: before any variant runs."""
    if not out.exists():
        return
    if not out.is_dir():
        raise ConfigError(f"{sw.source}: --out {out}: is a file (expected a folder)")
    mine = {folder_of(n) for n, _ in sw.variants} | set(OUTPUTS)
    if figure is not None and Path(figure).resolve().parent == out.resolve():
        mine |= {figure_of(Path(figure), n).name for n, _ in sw.variants}
    for p in sorted(out.iterdir(), key=lambda p: (p.name.startswith("."), p.name)):
        if p.name not in mine:
            raise ConfigError(
                f"{sw.source}: --out {out}: holds {p.name!r}, which this sweep's variants do not "
                "write; refusing to write into it (choose another --out)"
            )
    for name, v in sw.variants:
        sub = out / folder_of(name)
        M = len(next(iter(members(v).values())))
        check_claim(sub, manifest_of(v, M), v)


def differing(sw: Sweep) -> list[str]:
    """The config keys whose values differ between the variants' bases."""
    flat = [
        {f"{s}.{k}": x for s, t in v.base.to_dict().items() for k, x in t.items()}
        for _, v in sw.variants
    ]
    return sorted(k for k in flat[0] if any(f.get(k) != flat[0][k] for f in flat[1:]))


def agreement(sw: Sweep):
    """`verdicts.readings_agree`, naming what the variants differ in."""
    from ..verdicts import readings_agree

    if differing(sw) == ["network.inputs"]:
        return readings_agree
    return lambda per: readings_agree(per, what="the variant", both="the variants")


def run_variants(sw: Sweep, out: Path, quiet: bool, figure: Path | None, one) -> dict:
    """Each variant's sweep into out/<variant>/ (`one(variant, folder, figure, bar)` runs it),
    then comparison.md: {variants (name -> its result), source, comparison}."""
    out = Path(out)
    check_folder(sw, out, figure)
    total = sum(chunks(v.chunk, len(next(iter(members(v).values())))) for _, v in sw.variants)
    res = {}
    with Bar(Path(sw.source).stem, quiet or jax.process_index() != 0, total=total) as bar:
        for name, v in sw.variants:
            fig = figure_of(Path(figure), name) if figure else None
            res[name] = one(v, out / folder_of(name), fig, bar)
    text = comparison(sw, combined({n: r.table for n, r in res.items()}))
    if text and jax.process_index() == 0:
        io.write_text(out / "comparison.md", f"# {sw.source}\n\n{text}\n")
    return dict(variants=res, source=sw.source, comparison=text)


def comparison(sw: Sweep, table: dict) -> str:
    """comparison.md's PI table; whether the variants agree only where there are two or more."""
    if "PI_mse" not in table:
        return ""
    return pi_table(table, agree=agreement(sw) if len(sw.variants) > 1 else None)


def combined(tables: dict) -> dict:
    """The variants' tables as one, with a `variant` column after the axes."""
    first = next(iter(tables.values()))
    keys = [k for k in first if k != "seconds"]
    out = {k: np.concatenate([np.asarray(t[k]) for t in tables.values()]) for k in keys}
    out["variant"] = np.concatenate([[n] * len(t["member"]) for n, t in tables.items()])
    return out
