"""`wmrjax transfer`: does online adaptation beat the best fixed gains when things change?

The gains are tuned on the config's protocol (`baseline.tuned_gains`: the best of a grid, then
`wmrjax tune`), then moved, unchanged, to each condition of `conditions`: the other references,
the robot's mass and inertia scaled, a mid-run change (`[change]`), and torque limits.  Under
each, the transferred gains run held fixed and as the starting point of the adaptive law
(Eq. 37–40) with η × scale for each Jacobian source (the network over its seeds; nominal; exact,
an oracle).  Each cell is PI (Eq. 67) against the transferred fixed gains, with a word from
`verdicts`; every adaptive run's final gains are also run held fixed from t = 0, to say when
adaptation only found a better fixed gain.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from .. import io, plots
from ..config import Config, load, shipped
from ..jacobians import label
from ..metrics import PI
from ..progress import Bar
from . import table1 as T
from . import verdicts as V
from .baseline import held_fixed, tuned_gains
from .result import Result
from .run import limits
from .study import SEEDS

SCALES = (1.0, 10.0, 100.0, 1000.0, 10000.0)
QUICK = dict(duration=26.0, warmup=1000, scales=(1.0, 100.0), seeds=(0, 1),
             conditions=("as tuned", "circle", "payload × 1.5 at T/2", "torque limit 3 N m",
                         "as tuned, on the plant"))  # fmt: skip
TORQUES = (1.0, 3.0, 10.0)  # [N m] per wheel: the stand-in's limit is unknown, so swept


class Condition(NamedTuple):
    name: str
    family: str
    apply: Callable[[Config], Config]


def _sub(cfg: Config, section: str, **kw) -> Config:
    return dataclasses.replace(cfg, **{section: dataclasses.replace(getattr(cfg, section), **kw)})


def _mass(cfg: Config, s: float) -> Config:
    if cfg.platform.kind == "velocity_input":
        th = cfg.platform.theta
        return _sub(cfg, "platform", theta=(th[0] * s, th[1] * s, *th[2:]))
    return _sub(cfg, "robot", mass=cfg.robot.mass * s, inertia=cfg.robot.inertia * s)


def _torque(cfg: Config, tau: float) -> Config:
    """A per-wheel torque limit τ: on pd the loop's clip; on velocity_input its wheel_accel
    (2 τ/(m R), 2 τ L/((I_c + m a²) R)), from the config's robot."""
    if cfg.platform.kind != "velocity_input":
        return _sub(cfg, "robot", torque_limit=tau)
    r = cfg.robot
    inertia = r.inertia + r.mass * r.com_offset**2
    accel = (
        2 * tau / (r.mass * r.wheel_radius),
        2 * tau * r.half_axle / (inertia * r.wheel_radius),
    )
    return _sub(cfg, "platform", wheel_accel=accel)


def _change(**kw) -> Callable[[Config], Config]:
    def apply(cfg: Config) -> Config:
        return _sub(cfg, "change", at=cfg.sim.duration / 2, **kw)

    return apply


def _reference(name: str) -> Callable[[Config], Config]:
    def apply(cfg: Config) -> Config:
        return dataclasses.replace(cfg, reference=load(shipped.path(f"{name}.toml")).reference)

    return apply


def conditions(cfg: Config, plant: str | None = None) -> list[Condition]:
    """The conditions the tuned gains are moved to, for the config's platform kind; on an
    outside `plant`, the references and its own [plant] mass and torque limit."""
    pd = cfg.platform.kind != "velocity_input"
    out = [Condition("as tuned", "in sample", lambda c: c)]
    out += [Condition(r, "reference", _reference(r)) for r in ("circle", "figure8")]
    if plant:  # tuned on the model: even the tuning's own protocol is out of sample here
        out[0] = Condition("as tuned, on the plant", "the model → the plant", lambda c: c)
        return out + [
            *(Condition(f"plant mass × {s:g}", "robot",
                        lambda c, s=s: _sub(c, "plant", mass=c.plant.mass * s))
              for s in (0.7, 1.5)),
            *(Condition(f"torque limit {t:g} N m", "torque limit",
                        lambda c, t=t: _sub(c, "plant", torque_limit=t)) for t in TORQUES),
        ]  # fmt: skip
    out += [Condition(f"mass and inertia × {s:g}", "robot", lambda c, s=s: _mass(c, s))
            for s in (0.7, 1.5)]  # fmt: skip
    out += [
        Condition("payload × 1.5 at T/2", "mid-run change", _change(mass_scale=1.5)),
        Condition("drag (10 N s/m, 0.5 N m s) at T/2", "mid-run change",
                  _change(drag=(10.0, 0.5))),
        Condition("right wheel's limit 1 → 0.01 N m at T/2", "mid-run change",
                  lambda c: _change(wheel_torque_scale=(0.01, 1.0))(_torque(c, 1.0))),
    ]  # fmt: skip
    if pd:
        out.append(Condition("loop gains × 0.5 at T/2", "mid-run change", _change(loop_scale=0.5)))
    out += [Condition(f"torque limit {t:g} N m", "torque limit", lambda c, t=t: _torque(c, t))
            for t in TORQUES]  # fmt: skip
    return out


def _runs(cfg: Config) -> list:
    """(source, reading, config) of the network under the config's reading, nominal and exact."""
    return [r for r in T.study_sources(cfg) if r[1] in (None, cfg.network.inputs)]


def evaluate(cfg: Config, K: tuple, scales, seeds, bar: Bar, plant=None) -> dict:
    """One condition: the gains K held fixed, and adaptive from K for every source and η (on
    an outside `plant`: the oracle left out, and the final gains not rerun held fixed)."""
    fixed_cfg = _sub(T.fixed_variant(cfg), "controller", gains=tuple(K))
    fixed = T.runner(plant)(fixed_cfg)
    bar.step()
    mse_f = fixed["metrics"]["mse"]
    start = _sub(cfg, "controller", gains=tuple(K))
    rows = T.eta_study(start, scales, seeds, bar=bar, runs=_runs(start), plant=plant)
    if plant is None:
        held_fixed(fixed_cfg, rows)
    out = []
    for r in rows:
        per = []
        for p in r["per_seed"]:
            pi = PI(mse_f, p["mse"]) if p["finite"] and fixed["status"] == "ok" else None
            per.append(dict(seed=p["seed"], mse=p["mse"], PI=pi, final_gains=p["final_gains"],
                            finite=p["finite"], moved=V.moved(K, p["final_gains"])
                            if p["finite"] else True,
                            fixed_final_mse=p.get("fixed_final_mse"),
                            **V.chaos(mse_f, p)))  # fmt: skip
        pis, wild = [p["PI"] for p in per], [p["chaotic"] for p in per]
        word = V.verdict(pis, [p["moved"] for p in per], wild)
        ok = [p for p in per if p["finite"]]
        calm = [p for p in per if not p["chaotic"]]
        eq = word == V.HELPS and plant is None and V.equivalent(
            [p["mse"] for p in calm], [p["fixed_final_mse"] for p in calm])  # fmt: skip
        out.append(dict(source=r["source"], reading=r["reading"], eta_scale=r["eta_scale"],
                        per_seed=per, verdict=word, effect=V.effect(pis, wild), equivalent=eq,
                        final_gains=ok[0]["final_gains"] if ok else None))  # fmt: skip
    if plant is not None:
        _held_on_plant(out, fixed_cfg, plant)
    jax.clear_caches()  # each condition compiles its own programs: a long study would
    # otherwise keep them all and run out of the process's memory maps
    return dict(fixed=dict(mse=mse_f, status=fixed["status"], limits=limits(fixed_cfg,
                fixed["log"])), rows=out)  # fmt: skip


def _held_on_plant(rows: list, fixed_cfg: Config, plant: str) -> None:
    """On an outside plant, where a source's best η helps: its seeds' final gains rerun held
    fixed on the plant, and whether they do as well (`verdicts.equivalent`)."""
    for r in best(rows).values():
        if r["verdict"] != V.HELPS:
            continue
        calm = [p for p in r["per_seed"] if not p["chaotic"]]
        for p in calm:
            c = _sub(fixed_cfg, "controller", gains=tuple(p["final_gains"]))
            p["fixed_final_mse"] = T.runner(plant)(c)["metrics"]["mse"]
        r["equivalent"] = V.equivalent([p["mse"] for p in calm],
                                       [p["fixed_final_mse"] for p in calm])  # fmt: skip


def best(rows: list) -> dict:
    """{source label: its row at the η of the largest median PI (every seed finite) among
    the η where the gains move; the best inactive row where they move at none}."""
    out = {}
    for r in rows:
        lab = label(r["source"], r["reading"])
        key = (r["verdict"] != V.INACTIVE, V.rank(_pis(r)))
        if lab not in out or key > out[lab][0]:
            out[lab] = (key, r)
    return {lab: r for lab, (_, r) in out.items()}


def _pis(row: dict) -> list:
    """The row's per-seed PIs, its chaotic seeds left out (`verdicts.chaos`)."""
    return [p["PI"] for p in row["per_seed"] if not p.get("chaotic")]


def answer(res: dict) -> str:
    """The one line: the conditions where adaptation (a source that needs no oracle) beats the
    tuned fixed gains, with the sources and η that do, and those where it only found a better
    fixed gain."""
    wins, fixed_like = {}, {}
    for c in res["conditions"]:
        for lab, r in best(c["rows"]).items():
            if r["source"] == "exact" or r["verdict"] != V.HELPS:
                continue
            to = fixed_like if r["equivalent"] else wins
            one = ", one run" if len(r["per_seed"]) == 1 else ""  # a model-based source
            to.setdefault(c["name"], []).append(f"{lab} at η × {r['eta_scale']:g}{one}")

    def said(d):
        return "; ".join(f"{name} ({' and '.join(v)})" for name, v in d.items())

    fixed_like = {k: v for k, v in fixed_like.items() if k not in wins}  # a win is a win
    n = len(res["conditions"])
    head = (f"Adaptation beats the tuned fixed gains in {len(wins)} of {n} conditions (each "
            "source at its best η there, chosen after the fact)"
            + (f": {said(wins)}" if wins else "") + ".")  # fmt: skip
    if fixed_like:
        head += f" Where else it helps, its final gains held fixed do as well: {said(fixed_like)}."
    return head


def transfer(
    cfg: Config,
    scales=SCALES,
    seeds=SEEDS,
    names=None,
    bar: Bar | None = None,
    gains=None,
    plant: str | None = None,
) -> dict:
    """The study over `conditions` (those named in `names`, default all) with η × `scales`
    and network `seeds`; the gains moved are `baseline.tuned_gains` (on the config's platform,
    the model, where the runs are on an outside `plant`), or `gains` where given."""
    bar = bar or Bar()
    tg = tuned_gains(cfg, bar) if gains is None else dict(gains=list(gains), given=True)
    conds = [c for c in conditions(cfg, plant) if names is None or c.name in names]
    res = dict(config=cfg.source, platform=cfg.platform.kind, tuned_gains=tg,
               scales=list(scales), seeds=list(seeds), torque_limit=cfg.robot.torque_limit,
               plant=plant or "simulated", conditions=[])  # fmt: skip
    for c in conds:
        res["conditions"].append(dict(name=c.name, family=c.family, **evaluate(
            c.apply(cfg), tg["gains"], scales, seeds, bar, plant)))  # fmt: skip
    res["answer"] = answer(res)
    return res


def pieces(cfg: Config, n_conditions: int, scales=SCALES, seeds=SEEDS, plant=None) -> int:
    """The progress bar's pieces: the tuning's, and per condition its fixed run and each
    source (each member, on an outside plant)."""
    tune = T.pieces(cfg, study=False) - 3
    runs = T.plant_runs(_runs(cfg)) if plant else _runs(cfg)
    per = T.members(runs, scales, seeds) if plant else len(runs)
    return tune + n_conditions * (1 + per)


def torque_note(res: dict) -> str:
    if res.get("plant", "simulated") != "simulated":
        return (f"every run on the plant {res['plant']}, the gains tuned on the config's "
                "platform (the model); the plant's own torque limit unless a condition sets it; "
                "no oracle, and only the best η's final gains rerun held fixed")  # fmt: skip
    if res["platform"] == "velocity_input":
        return "the identified model's wheels unlimited unless a condition sets them"
    if res["torque_limit"] is None or np.isinf(res["torque_limit"]):  # inf: JSON's null
        return (
            "the stand-in's wheel torque unlimited (no motor is given) unless a condition sets it"
        )
    return f"wheel torque limited to {res['torque_limit']:g} N m"


def markdown(res: dict) -> str:
    K = ", ".join(f"{k:.4g}" for k in res["tuned_gains"]["gains"])
    how = "as given" if res["tuned_gains"].get("given") else "tuned on this protocol"
    lines = [
        f"Transfer study ({res['config']}): the gains K = ({K}), {how}, moved "
        f"unchanged to each condition; {torque_note(res)}. PI (Eq. 67) of the adaptive law "
        "started from K against K held fixed, median (min … max) over network seeds "
        f"{res['seeds'][0]}–{res['seeds'][-1]} (model-based sources: one run); each source at "
        "its best η × " + ", ".join(f"{s:g}" for s in res["scales"]) + " for that condition "
        "among those where its gains move (a choice made after the fact, in adaptation's "
        "favour). Exact is an oracle.",
        "",
        res["answer"],
        "",
        *summary_table(res),
    ]
    for c in res["conditions"]:
        f = c["fixed"]
        lines += ["", f"### {c['name']} ({c['family']})", "",
                  f"K held fixed: MSE {f['mse']:.4g} m² ({f['status']}); peak |ω_c| "
                  f"{f['limits']['peak_w_c']:.3g} rad/s" + (
                      f", peak wheel torque {f['limits']['peak_torque']:.3g} N m"
                      if f["limits"]["peak_torque"] is not None else "") + ".", "",
                  "| source | η scale | PI(MSE) | verdict | final gains (first seed) |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for r in c["rows"]:
            g = "—" if r["final_gains"] is None else ", ".join(f"{x:.3g}" for x in r["final_gains"])
            lines.append(f"| {label(r['source'], r['reading'])} | {r['eta_scale']:g} | "
                         f"{r['effect']} | {_word(r)} | ({g}) |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _word(r: dict) -> str:
    return r["verdict"] + (", its final gains held fixed do as well" if r["equivalent"] else "")


def summary_table(res: dict) -> list[str]:
    labs = list(best(res["conditions"][0]["rows"]))
    lines = ["| condition | " + " | ".join(labs) + " |", "|---|" + "---|" * len(labs)]
    for c in res["conditions"]:
        cells = []
        for r in best(c["rows"]).values():
            cells.append(f"{_word(r)}: {r['effect']} at η × {r['eta_scale']:g}")
        lines.append(f"| {c['name']} | " + " | ".join(cells) + " |")
    return lines


def heatmap(res: dict):
    """The transfer study as a heat map: PI(MSE) against the transferred fixed gains (median
    over seeds, clipped to ±100 %) for each condition (rows) and source at its best η."""
    conds = res["conditions"]
    labs = list(best(conds[0]["rows"]))
    Z = np.full((len(conds), len(labs)), np.nan)
    for i, c in enumerate(conds):
        for j, r in enumerate(best(c["rows"]).values()):
            v = _pis(r)  # chaotic seeds left out
            ok = [x for x in v if x is not None]
            if ok and len(ok) == len(v):
                Z[i, j] = float(np.median(ok))
    fig, ax = plots.subplots(1, 1, figsize=(2.2 + 1.6 * len(labs), 0.9 + 0.38 * len(conds)))
    im = ax.imshow(np.clip(Z, -100, 100), cmap="RdBu", vmin=-100, vmax=100, aspect="auto")
    for (i, j), z in np.ndenumerate(Z):
        ax.text(
            j, i, "diverged" if np.isnan(z) else f"{z:.1f}", ha="center", va="center", fontsize=7
        )
    ax.set_xticks(range(len(labs)), labs, fontsize=7)
    ax.set_yticks(range(len(conds)), [c["name"] for c in conds], fontsize=7)
    ax.set_title("PI(MSE) [%] against the tuned fixed gains, each source at its best η", fontsize=8)
    fig.colorbar(im, ax=ax, label="PI [%] (clipped to ±100)")
    fig.tight_layout()
    return fig


@dataclasses.dataclass(frozen=True, kw_only=True)
class TransferResult(Result):
    """`wmrjax transfer`'s result, DIR/transfer.json: `transfer`'s record and its page."""

    FILE = "transfer.json"
    config: str
    platform: str
    tuned_gains: dict  # `baseline.tuned_gains`, or the gains given
    scales: list
    seeds: list
    torque_limit: float | None
    plant: str
    conditions: list  # per condition: name, family, `evaluate`'s fixed run and rows
    answer: str
    quick: bool
    markdown: str


def run(cfg: Config, workdir: Path, quick: bool = False, quiet: bool = True, plant=None):
    """`wmrjax transfer`: DIR/transfer.json, transfer.md and transfer.png (the heat map); on
    an outside plant with `plant`."""
    if quick:
        cfg = _sub(_sub(cfg, "sim", duration=QUICK["duration"]), "network", warmup=QUICK["warmup"])
    p = dict(scales=QUICK["scales"], seeds=QUICK["seeds"], names=QUICK["conditions"]) if quick \
        else dict(scales=SCALES, seeds=SEEDS, names=None)  # fmt: skip
    n = len(p["names"]) if p["names"] else len(conditions(cfg, plant))
    with Bar("transfer", quiet, total=pieces(cfg, n, p["scales"], p["seeds"], plant)) as bar:
        res = dict(transfer(cfg, bar=bar, plant=plant, **p), quick=quick)
    out = TransferResult(workdir=Path(workdir), markdown=markdown(res), **res)
    out.write()
    io.write_text(out.workdir / "transfer.md", out.markdown)
    io.write_figure(out.workdir / "transfer.png", heatmap(res))
    return out


def report(res: TransferResult) -> str:
    return (res.answer + "\n\n" + "\n".join(summary_table(res.record()))
            + f"\nwrote {res.workdir}/transfer.json, transfer.md, transfer.png")  # fmt: skip
