"""calibration.md: the results of `wmrjax calibrate` (`calibrate.calibrate`) as a page: the
fit, the prediction under each Jacobian source, the bound, each refined protocol and the
search's cells."""

from __future__ import annotations

import numpy as np

from ..jacobians import label
from . import bound as B
from .paper import PAPER_PI
from .verdicts import readings_agree


def _pi(p: dict, e: int, j: int) -> str:
    """'mean % (min … max)' over the seeds, and how many diverged."""
    d = p["diverged"][e]
    if d == len(p["PI"][e]):
        return f"all {d} diverged"
    text = f"{p['PI_mean'][e][j]:.1f} % ({p['PI_min'][e][j]:.1f} … {p['PI_max'][e][j]:.1f})"
    return text + (f", {d} diverged" if d else "")


def _by_source(res: dict) -> list:
    """calibration.md's prediction at the first η under each Jacobian source, per refined
    protocol, and whether the network's two readings agree (`table1.readings_agree`)."""
    others = list(res.get("summary_by_source") or {})
    if not others or not res["protocols"]:
        return []
    other = {label("nn", "increment"): "command", label("nn", "command"): "increment"}
    pair = other.get(res["jacobian"]) if other.get(res["jacobian"]) in others else None
    heads = [res["jacobian"], *(B.LABELS[s] for s in others)]
    heads += ["the network's two readings"] if pair else []
    lines = [
        "",
        f"The prediction at η = {res['etas'][0]:g} under each Jacobian source: PI(MSE) mean "
        f"(min … max) over network seeds {res['seeds']}.",
        "",
        "| T_s [s] | T [s] | fits | " + " | ".join(heads) + " |",
        "|" + "---|" * (3 + len(heads)),
    ]
    for p in res["protocols"]:
        cells = [_pi(p, 0, 0), *(_pi(p["by_source"][s], 0, 0) for s in others)]
        if pair:
            per = [[x[0] if np.isfinite(x[0]) else None for x in q["PI"][0]]
                   for q in (p, p["by_source"][pair])]  # fmt: skip
            cells.append(readings_agree(per))
        lines.append(
            f"| {p['control_period']:g} | {p['duration']:g} | {'yes' if p['fits'] else 'no'} | "
            + " | ".join(cells) + " |"
        )  # fmt: skip
    return lines


def _num(x) -> str:
    return f"{x:.4g}" if np.isfinite(x) else "–"


def markdown(res: dict) -> str:
    """calibration.md: the family and whether any protocol fits, the PI over the fitting ones,
    by source, the bound, the refined protocols, PI against η, and the search."""
    names = [a["name"] for a in res["axes"]]
    lines = [*_head(res), *_summary(res), *_by_source(res)]
    if res.get("bound"):
        lines += B.markdown(res["bound"], names)
    lines += [*_protocols(res, names), *_against_eta(res), *_search(res)]
    return "\n".join(lines) + "\n"


def _head(res: dict) -> list[str]:
    t, tol = res["target"], res["tolerance"]
    n_fit = res["fitting"]
    lines = [
        f"Calibration ({res['source']}): protocols reproducing the fixed-gain row "
        f"MSE {t[0]:g} m², SMC_u {t[1]:g}, SMC_ω {t[2]:g} (K = (1, 120, 3)) within {tol:.0%}.",
        "",
        "Family: T_s × T cells "
        + ", ".join(f"({c['control_period']:g} s, {c['duration']:g} s)" for c in res["cells"])
        + "; "
        + ", ".join(
            f"{a['name']} {a['range'][0]:g}–{a['range'][1]:g}{' × base' if a['relative'] else ''}"
            for a in res["axes"]
        )
        + ".",
        "",
    ]
    if n_fit:
        lines.append(f"**{n_fit} of {len(res['protocols'])} refined protocols fit.**")
    else:
        lines.append(
            f"**No protocol in this family fits within {tol:.0%}**; the nearest are shown "
            "(misfit d = Σ log²(m / m*))."
        )
    return lines


def _summary(res: dict) -> list[str]:
    lines = []
    if any("mean_min" in r and r["mean_min"] is not None for r in res["summary"]):
        lines += [
            "",
            f"Over the {res['summary'][0]['protocols']} protocols that fit: the range of their "
            "mean PI over the seeds, and (in brackets) of every seed's PI; runs that diverged are "
            "left out of the ranges and counted.",
            "",
            "| η | PI MSE | PI SMC_u | PI SMC_ω | diverged runs | protocols reaching 59 % "
            "(no seed diverged) |",
            "|---|---|---|---|---|---|",
        ]
        for r in res["summary"]:
            if r.get("mean_min") is None:
                lines.append(f"| {r['eta']:g} | every run diverged | | | | |")
                continue
            cells = [
                f"{r['mean_min'][j]:.1f} … {r['mean_max'][j]:.1f} % "
                f"({r['seed_min'][j]:.1f} … {r['seed_max'][j]:.1f})"
                for j in range(3)
            ]
            lines.append(
                f"| {r['eta']:g} | " + " | ".join(cells)
                + f" | {r['diverged']} of {r['runs']} | {r['reaching']} of {r['protocols']} |"
            )  # fmt: skip
    return lines


def _protocols(res: dict, names: list) -> list[str]:
    t = res["target"]
    lines = []
    lines += [
        "",
        f"Refined protocols, fixed gains beside the paper's, and the prediction of the adaptive "
        f"law at η = {res['etas'][0]:g}: PI mean (min … max) over network seeds {res['seeds']}. "
        f"The paper's adaptive row: PI {PAPER_PI[0]} %, {PAPER_PI[1]} %, {PAPER_PI[2]} %.",
        "",
        "| T_s [s] | T [s] | "
        + " | ".join(names)
        + " | MSE | SMC_u | SMC_ω | misfit (searched → refined) | fits | PI MSE | PI SMC_u | "
        "PI SMC_ω |",
        "|" + "---|" * (len(names) + 10),
    ]
    lines.append(
        "| paper | | " + " | ".join("" for _ in names)
        + f" | {t[0]:g} | {t[1]:g} | {t[2]:g} | | | {PAPER_PI[0]} % | {PAPER_PI[1]} % | "
        f"{PAPER_PI[2]} % |"
    )  # fmt: skip
    for p in res["protocols"]:
        pis = [_pi(p, 0, j) for j in range(3)]
        lines.append(
            f"| {p['control_period']:g} | {p['duration']:g} | "
            + " | ".join(f"{p['values'][n]:.4g}" for n in names)
            + " | "
            + " | ".join(_num(x) for x in p["fixed"])
            + f" | {_num(p['searched']['misfit'])} → {_num(p['misfit'])}"
            + f" | {'yes' if p['fits'] else 'no'} | "
            + " | ".join(pis)
            + " |"
        )
    return lines


def _against_eta(res: dict) -> list[str]:
    lines = []
    if len(res["etas"]) > 1:
        lines += [
            "",
            "PI(MSE) of each refined protocol against η (mean (min … max) over the seeds), and "
            "the least η on the list whose mean reaches the paper's 59.18 %:",
            "",
            "| T_s [s] | T [s] | fits | "
            + " | ".join(f"η = {e:g}" for e in res["etas"])
            + " | η reaching 59 % |",
            "|" + "---|" * (len(res["etas"]) + 4),
        ]
        for p in res["protocols"]:
            reach = p["eta_reaching_paper"]
            lines.append(
                f"| {p['control_period']:g} | {p['duration']:g} | {'yes' if p['fits'] else 'no'} | "
                + " | ".join(_pi(p, e, 0) for e in range(len(res["etas"])))
                + f" | {'none on the list' if reach is None else f'{reach:g}'} |"
            )
    return lines


def _search(res: dict) -> list[str]:
    lines = []
    lines += [
        "",
        "Search (fixed gains, before refinement): each cell's best member.",
        "",
        "| T_s [s] | T [s] | members | within tolerance | best MSE | SMC_u | SMC_ω | misfit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in res["cells"]:
        lines.append(
            f"| {c['control_period']:g} | {c['duration']:g} | {c['members']} | {c['fitting']} | "
            + " | ".join(_num(x) for x in c["best_numbers"])
            + f" | {_num(c['best_misfit'])} |"
        )
    return lines
