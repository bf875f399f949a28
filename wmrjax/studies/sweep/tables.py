"""A sweep's PI table (Eq. 67): each adaptive member against its η = 0 (fixed-gain) twin,
over the whole run and its transient and steady parts, and the SMCs."""

import numpy as np

from .spec import METRICS
from .store import PI_METRICS


def pi_table(table: dict, most: int = 60, agree=None) -> str:
    """The adaptive members' PI against their η = 0 (fixed-gain) twins, as a markdown table;
    with a `network.seed` axis, one row per setting of the other axes: the median and range of
    the PI over the seeds, and how many seeds are not finite.  A `variant` column (`variants`)
    puts each setting's variants in adjacent rows, and `agree(per_variant)`, given the lists of
    their per-seed PI(MSE), says in the first row whether they agree."""
    skip = {"member", "status", "seconds", *METRICS}
    axes = [k for k in table if k not in skip and not k.startswith(("final_", "PI_"))]
    pis = tuple(f"PI_{k}" for k in PI_METRICS)
    adaptive = np.flatnonzero(np.asarray(table["adaptation.eta"], float) != 0.0)
    seeded = "network.seed" in axes
    shown = [k for k in axes if k not in ("network.seed", "variant")]
    shown += ["variant"] if "variant" in axes else []
    groups: dict = {}
    for i in adaptive:
        groups.setdefault(tuple(str(table[k][i]) for k in shown), []).append(i)
    if "variant" in axes:  # a setting's variants side by side, in the order of the variants
        first = {}
        for key, rows in groups.items():
            first.setdefault(key[:-1], rows[0])
        order = list(dict.fromkeys(str(v) for v in table["variant"]))
        groups = dict(
            sorted(groups.items(), key=lambda g: (first[g[0][:-1]], order.index(g[0][-1])))
        )

    def fmt(k, i):
        return table[k][i] if isinstance(table[k][i], str) else f"{table[k][i]:.4g}"

    def pi(k, rows):
        v = np.asarray(table[k], float)[rows]
        ok = np.isfinite(v)
        if not ok.any():  # these members or their fixed-gain twins diverged
            mine = [table["status"][i] != "ok" for i in rows]
            own = table.get(k[3:])  # the member's own metric: NaN where a part is empty
            if own is not None and not any(mine) and np.isnan(np.asarray(own, float)[rows]).all():
                return "—"  # a part without samples (the run ends before T_tr)
            if all(mine):
                return "diverged"
            return "fixed-gain twin diverged" if not any(mine) else "diverged, or its twin"
        if len(rows) == 1:
            return f"{v[0]:.1f} %"
        bad = f"; {int((~ok).sum())} of {len(v)} not finite" if not ok.all() else ""
        return f"{np.median(v[ok]):.1f} % ({v[ok].min():.1f} … {v[ok].max():.1f}{bad})"

    names = ["PI MSE", "PI MSE t < T_tr", "PI MSE t ≥ T_tr", "PI SMC_u", "PI SMC_ω"]
    names += ["PI MSE across the variants"] if agree else []
    note = ""
    if seeded:
        n = len(set(table["network.seed"]))
        note = f", median (min … max) over {n} network seeds (of those whose PI is finite)"
    head = "| " + " | ".join([*shown, *names]) + " |"
    lines = [f"PI against the same member with η = 0 (fixed gains){note}:", "", head]
    lines.append("|" + "---|" * (len(shown) + len(names)))
    said = set()
    for key, rows in list(groups.items())[:most]:
        cells = [*(fmt(k, rows[0]) for k in shown), *(pi(k, rows) for k in pis)]
        if agree:
            setting = key[:-1]
            if setting not in said:
                said.add(setting)
                same = [r for k, r in groups.items() if k[:-1] == setting]
                per = [[float(x) if np.isfinite(x) else None
                        for x in np.asarray(table["PI_mse"], float)[r]] for r in same]  # fmt: skip
                cells.append(agree(per))
            else:
                cells.append("")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
