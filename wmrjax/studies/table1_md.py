"""table1.md: the paper's Table 1 beside the simulation's, the table against the tuned fixed
gains, any divergence, the caveat and the η studies, from a `table1.table1` result; and its
figure of PI against η (`pi_eta`)."""

from __future__ import annotations

import numpy as np

from .. import plots
from ..direct_model import READINGS as J_READINGS
from ..jacobians import label
from ..metrics import PI
from .paper import PAPER_TABLE1
from .verdicts import readings_agree

INDEX_NAMES = {
    "mse": "MSE [m²]",
    "mse_transient": "MSE, t < T_tr",
    "mse_steady": "MSE, t ≥ T_tr",
    "smc_u": "SMC_u",
    "smc_w": "SMC_ω",
}  # the paper reports the whole run's; its transient and steady parts split it at T_tr
CAVEAT = (
    "The paper's values come from the ERA-MOBI robot, whose parameters, sample time and "
    "trajectory formula are not given: this simulation can reproduce the direction and size "
    "of the results, not the digits."
)
# [network] inputs: what the network maps the command to (docs/MODEL.md §The network)
READINGS = {**J_READINGS, "command": f"{J_READINGS['command']}, the paper's literal Sec. 3.2"}


def source_label(row: dict) -> str:
    """A study row's source as tables print it (`jacobians.label`)."""
    return label(row["source"], row.get("reading"))


def _num(x, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def markdown(res: dict) -> str:
    """table1.md: the paper's table beside the simulation's, the tuned-gains table, any
    divergence, the caveat, and the η studies."""
    lines = [*_paper_table(res), *_tuned_table(res), *_diverged(res), "", f"_{CAVEAT}_"]
    return "\n".join(lines + _studies(res)) + "\n"


def _on(res: dict) -> str:
    return "" if _word(res) == "sim" else f", every run on the plant {res['plant']}"


def _model_based(res: dict) -> str:
    off = f"off by [adaptation] nominal_error ({res['nominal_error']:+.0%})"
    if res.get("plant", "simulated") == "simulated":
        return f"nominal differentiates a model whose mass and inertia (θ1, θ2) are {off}, " + (
            "exact the true robot (an oracle)"
        )
    return f"nominal differentiates the config's platform with its mass and inertia {off}; " + (
        "exact, an oracle that needs the true model, is left out on an outside plant"
    )


def _word(res: dict) -> str:
    return "sim" if res.get("plant", "simulated") == "simulated" else "plant"


def _cell(at: dict, run: str, x) -> str:  # a run's index, or that it diverged
    return "diverged" if at.get(run) is not None else _num(x, ".6g")


def _paper_table(res: dict) -> list[str]:
    src, at = res["jacobian"], res["diverged_at"]
    lines = [
        f"Table 1 reproduction ({res['config']}{_on(res)}; {res['torque']}; the adaptive law's "
        "Jacobian: "
        f"{label(src, res['reading'])}, "
        f"η = {res['eta']}; transient part t < T_tr = {res['transient']:g} s, steady part "
        "the rest)",
        "",
        "| index | paper fixed | paper NN-adaptive | paper PI | {0} fixed | {0} adaptive "
        "| {0} PI |".format(_word(res)),
        "|---|---|---|---|---|---|---|",
    ]
    for k, r in res["rows"].items():
        undefined = any(v is not None for v in at.values()) or r["PI"] is None
        pi = "—" if undefined else f"{r['PI']:.2f} %"
        paper_pi = "—" if r["paper_PI"] is None else f"{r['paper_PI']:.2f} %"
        lines.append(
            f"| {INDEX_NAMES[k]} | {_num(r['paper_fixed'], 'g')} | "
            f"{_num(r['paper_adaptive'], 'g')} | {paper_pi} | {_cell(at, 'fixed', r['fixed'])} | "
            f"{_cell(at, 'adaptive', r['adaptive'])} | {pi} |"
        )
    g = ", ".join(f"{x:.4g}" for x in res["adaptive_final_gains"])
    return lines + [
        "",
        f"Fixed gains {tuple(res['fixed_gains'])}; adaptive gains at the end: ({g}).",
    ]


def _tuned_table(res: dict) -> list[str]:
    tg, at = res["tuned_gains"], res["diverged_at"]
    K = ", ".join(f"{x:.4g}" for x in tg["gains"])
    lines = [
        "",
        f"Against the best fixed gains for this run, K = ({K}): the best MSE of a "
        f"{tg['grid_size']}-point grid, ("
        + ", ".join(f"{x:g}" for x in tg["grid_best"])
        + ")"
        + (f", on the grid's edge in {', '.join(tg['on_edge'])}" if tg["on_edge"] else "")
        + f", then {tg['steps']} steps of `wmrjax tune` "
        + (
            "(tuned on the run it is judged on: the strongest fixed baseline)"
            if res.get("plant", "simulated") == "simulated"
            else f"(tuned on the config's platform, the model, then run on the plant "
            f"{res['plant']}: the best a user attains offline, no oracle)"
        ),
        "",
        "| index | {0} fixed, paper K | {0} fixed, tuned K | {0} adaptive | PI vs paper K "
        "| PI vs tuned K |".format(_word(res)),
        "|---|---|---|---|---|---|",
    ]

    def pi(r, key, runs):
        undefined = any(at.get(x) is not None for x in runs) or r[key] is None
        return "—" if undefined else f"{r[key]:.2f} %"

    for k, r in res["rows"].items():
        lines.append(
            f"| {INDEX_NAMES[k]} | {_cell(at, 'fixed', r['fixed'])} | "
            f"{_cell(at, 'tuned', r['tuned_fixed'])} | {_cell(at, 'adaptive', r['adaptive'])} | "
            f"{pi(r, 'PI', ('fixed', 'adaptive'))} | {pi(r, 'PI_tuned', ('tuned', 'adaptive'))} |"
        )
    return lines


def _diverged(res: dict) -> list[str]:
    at = res["diverged_at"]
    lines = [""] if any(t is not None for t in at.values()) else []
    for run, t in at.items():
        if t is not None:
            lines.append(
                f"**The {dict(fixed='fixed-gain', adaptive='adaptive', tuned='tuned')[run]} run "
                "diverged at "
                f"t = {t:g} s** (its state went non-finite): "
                "its indices and every PI against it are undefined."
            )
    return lines


def _studies(res: dict) -> list[str]:
    lines = []
    if "eta_study" in res:
        lines += [
            "",
            "Learning-rate study: the adaptive run with η × scale (PI against the fixed-gain "
            "run above, and in the last PI column against the tuned fixed gains). The network "
            "learns either pose increments or, as the paper's Sec. 3.2 "
            "reads literally, the absolute pose from the command ([network] inputs); it runs "
            f"network seeds {res['seeds'][0]}–{res['seeds'][-1]}: each cell is the median "
            "(min … max) over the seeds that stayed finite, with how many diverged, and the "
            "final gains are the first seed's; "
            f"the model-based sources have no seed here: {_model_based(res)}.",
            "",
            *_eta_table(res["eta_study"]),
        ]
        lines += ["", _readings_verdict(res["eta_study"])]
    if "from_tuned" in res:
        lines += [
            "",
            "Adaptation started from the tuned gains above, with η × scale, against those gains "
            "held fixed (the one change: adaptation on):",
            "",
            *_eta_table(res["from_tuned"], tuned=False),
        ]
    return lines


def _eta_table(rows: list, tuned: bool = True) -> list[str]:
    """The η study's rows; with `tuned`, a column of PI(MSE) against the tuned fixed gains
    beside those against the fixed-gain run."""
    extra = " PI MSE vs tuned K (in-sample) |" if tuned else ""
    lines = [
        "| source | η scale | MSE | PI MSE | PI MSE t < T_tr | PI MSE t ≥ T_tr | PI SMC_u "
        f"| PI SMC_ω |{extra} final gains |",
        "|---|---|---|---|---|---|---|---|---|" + ("---|" if tuned else ""),
    ]
    for r in rows:
        per = r.get("per_seed", [r])
        ok = [q for q in per if q["finite"]]
        if not ok:
            every = " (every seed)" if len(per) > 1 else ""
            bars = "|" * (8 if tuned else 7)
            lines.append(f"| {source_label(r)} | {r['eta_scale']:g} | diverged{every} {bars}")
            continue
        g = ", ".join(f"{x:.3g}" for x in r["final_gains"]) if r["finite"] else "diverged"
        mse = np.median([q["mse"] for q in ok])
        keys = ("mse", "mse_transient", "mse_steady", "smc_u", "smc_w")
        cells = " | ".join(_over_seeds(per, k) for k in keys)
        if tuned:
            cells += " | " + _over_seeds(per, "mse", "PI_tuned")
        lines.append(f"| {source_label(r)} | {r['eta_scale']:g} | {mse:.4g} | {cells} | ({g}) |")
    return lines


def _readings_verdict(rows: list) -> str:
    """At the paper's η (scale 1): the network's PI(MSE) under each reading (median over the
    seeds) and `verdicts.readings_agree`'s verdict."""
    at = {r["reading"]: r for r in rows if r.get("reading") and r["eta_scale"] == 1.0}
    if len(at) < 2:
        return ""
    pis = {k: [p["PI"]["mse"] if p["finite"] else None for p in r["per_seed"]]
           for k, r in at.items()}  # fmt: skip
    said = "; ".join(
        f"{READINGS[k]}: " + ("a seed diverged" if None in v else f"{float(np.median(v)):.1f} %")
        for k, v in pis.items()
    )
    verdict = readings_agree(list(pis.values()))
    return f"At the paper's η, PI(MSE) with the network (median over seeds) is {said}: {verdict}."


def _over_seeds(per: list, k: str, against: str = "PI") -> str:
    """PI(k) (`against`: "PI_tuned" for the tuned fixed gains) as 'median % (lo … hi; d of n
    diverged; c chaotic)' over the seeds that stayed finite, or the one seed's 'x %'."""
    v = np.asarray([p[against][k] for p in per if p["finite"]], float)
    if np.isnan(v).any():  # a part without samples
        return "—"
    c = sum(bool(p.get("chaotic")) for p in per)  # `verdicts.chaos`: kept here, flagged
    d, wild = len(per) - len(v), f"; {c} chaotic" if c else ""
    tail = (f"; {d} of {len(per)} diverged" if d else "") + wild
    return (
        f"{v[0]:.1f} %{wild}"
        if len(per) == 1
        else (f"{np.median(v):.1f} % ({v.min():.1f} … {v.max():.1f}{tail})")
    )


def pi_eta(t1: dict, title: str = ""):
    """PI (Eq. 67, against the paper's fixed gains) against η for each Jacobian source of a
    Table 1 result's η study: the median over the network's seeds with their range as a band,
    for the whole run, the transient and the steady part, with the paper's PI and the tuned
    fixed gains' own PI as reference lines; an η where a seed diverged is left out."""
    parts = {"mse": "whole run", "mse_transient": "t < T_tr", "mse_steady": "t ≥ T_tr"}
    fig, ax = plots.subplots(1, 3, figsize=(15, 4.2))
    for a, (k, name) in zip(ax, parts.items()):
        labs = dict.fromkeys(source_label(r) for r in t1["eta_study"])
        for i, lab in enumerate(labs):
            rows = [r for r in t1["eta_study"] if source_label(r) == lab]
            eta, med, lo, hi = [], [], [], []
            for r in rows:
                v = [q["PI"][k] for q in r["per_seed"] if q["finite"]]
                if len(v) == len(r["per_seed"]) and None not in v:
                    eta.append(r["eta_scale"] * 0.9)
                    med.append(np.median(v)), lo.append(min(v)), hi.append(max(v))
            a.plot(eta, med, "o-", color=f"C{i}", lw=1.2, ms=3, label=lab)
            a.fill_between(eta, lo, hi, color=f"C{i}", alpha=0.2, lw=0)
        row = t1["rows"][k]
        if row["tuned_fixed"] is not None and row["fixed"]:
            a.axhline(PI(row["fixed"], row["tuned_fixed"]), color="k", ls="--", lw=1,
                      label="the tuned fixed gains")  # fmt: skip
        a.axhline(PAPER_TABLE1["mse"][2], color="0.5", ls=":", lw=1, label="the paper's 59.18 %")
        a.set(xscale="log", xlabel="η", ylabel="PI(MSE) [%]", title=f"{title}: {name}",
              ylim=(-100, 105))  # fmt: skip
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
