"""`wmrjax report`: the findings, generated: DIR/FINDINGS.md and DIR/findings.json.

It runs Table 1 with its η studies on both shipped platforms (`table1.table1`), the transfer
study (`transfer`), the η study again with the centre of mass tracked where it is not the axle
(`tracked_point`), and the paper's claims (`claims.check`).  It writes the answer to "does
adaptation beat the tuned fixed gains when things change?", the five main findings, the others,
then one short section per claim: the paper's words, what was tested, the verdict and its
command, and a table of its condition families (verdict, runs it holds in, effect); the values
per run stay in findings.json.  `--quick` runs a short protocol with two η scales and two
seeds, for the tests.  The markdown is a function of the JSON (`markdown`), so the committed
page can be checked against its data.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import jax
import numpy as np

from .. import io, plots
from ..config import ConfigError, load, shipped
from ..jacobians import label
from ..metrics import PI
from ..progress import Bar
from . import calibrate as CAL
from . import claims as C
from . import table1 as T
from . import table1_md as T1MD
from . import transfer as TR
from . import verdicts as V
from .bound import LABELS as BOUND_LABELS
from .paper import PAPER_TABLE1
from .result import Result
from .run import simulate
from .study import SEEDS, Study

PLATFORMS = {"PD stand-in": "table1.toml", "Pioneer 3-DX": "table1_pioneer3dx.toml"}
# the shipped calibration whose bound FINDINGS gives; --quick runs it at the sizes of QUICK
CALIBRATION = "calibrate.toml"
QUICK_CALIBRATION = dict(
    control_periods=[0.05], durations=[20.0], samples=64, chunk=64, refine_cells=1, keep=2,
    refine_steps=10, etas=[0.9], seeds=[0, 1], bound_steps=5, bound_starts=1,
    sets=["sim.velocity_noise=[0.01, 0.01]", "network.warmup=500"],
)  # fmt: skip
QUICK = dict(sets=("sim.duration=26.0", "network.warmup=1000"), scales=(1.0, 100.0), seeds=(0, 1),
             conditions=TR.QUICK["conditions"], calibration=QUICK_CALIBRATION)  # fmt: skip
FULL = dict(sets=(), scales=T.ETA_SCALES, seeds=SEEDS, conditions=None, calibration=None)
# the outside plant the transfer study also runs on where its extra is installed (`plant.load`)
PLANT = ("MuJoCo Pioneer-like robot", "Pioneer 3-DX", "mujoco")  # (label, its model's, name)
FIGURES = {plat: f"transfer_{f.removesuffix('.toml')}.png" for plat, f in PLATFORMS.items()}
FIGURES[PLANT[0]] = f"transfer_{PLANT[2]}.png"
ETA_FIGURES = {plat: f"pi_eta_{f.removesuffix('.toml')}.png" for plat, f in PLATFORMS.items()}
GAIN_FIGURES = {plat: f"gains_{f.removesuffix('.toml')}.png" for plat, f in PLATFORMS.items()}
PARTS = {"mse": "whole run", "mse_transient": "t < T_tr", "mse_steady": "t ≥ T_tr"}


def _pis(row: dict, k: str, against: str = "PI") -> list:
    """PI(k) of every seed of an η-study row that is not chaotic (`verdicts.chaos`; None for a
    seed that diverged); `against`: "PI_tuned" for PI against the tuned fixed gains."""
    return [p[against][k] if p["finite"] else None for p in row["per_seed"]
            if not p.get("chaotic")]  # fmt: skip


def _eff(row: dict, k: str, against: str = "PI") -> str:
    """`verdicts.effect` of a row's seeds, saying how many chaotic ones were left out."""
    per = row["per_seed"]
    pis = [p[against][k] if p["finite"] else None for p in per]
    return V.effect(pis, [bool(p.get("chaotic")) for p in per])


def _tuned(row: dict) -> str:
    return f"; against the tuned gains (in-sample): {_eff(row, 'mse', 'PI_tuned')}"


_median = V.rank  # the median PI where every seed stayed finite, else −inf


def _held(row: dict) -> str:
    """'; equivalent to fixed gains K = (…)' where the row's final gains (the first seed's),
    held fixed from t = 0, do as well as adaptation (`verdicts.equivalent`)."""
    per = [p for p in row["per_seed"] if p["finite"]]
    if not per or len(per) < len(row["per_seed"]) or per[0].get("fixed_final_mse") is None:
        return ""
    if not V.equivalent([p["mse"] for p in per], [p["fixed_final_mse"] for p in per]):
        return "; its final gains held fixed do worse: adaptation, not a better gain, helps"
    K = ", ".join(f"{x:.3g}" for x in per[0]["final_gains"])
    return f"; equivalent to fixed gains K = ({K}): its final gains held fixed do as well"


def _on(t1: dict, plat: str) -> str:
    """The platform as a verdict's conditions name it, with its wheel torque limit."""
    return f"{plat} ({t1['torque']})"


def _rows(t1: dict, study: str, source: str, reading=None) -> list:
    return [r for r in t1[study] if r["source"] == source and r.get("reading") == reading]


def findings(tables: dict, cmd: dict, n_seeds: int) -> list[dict]:
    """The five main findings, each a dict(finding, verdict, conditions, effect, n, command),
    computed from the Table 1 results of each platform."""
    out, seeds = [], f"{n_seeds} network seeds"
    paper = PAPER_TABLE1["mse"][2]
    for plat, t1 in tables.items():
        inc = t1["reading"]
        r1 = [r for r in _rows(t1, "eta_study", "nn", inc) if r["eta_scale"] == 1.0][0]
        eff = "; ".join(f"{w}: {_eff(r1, k)}" for k, w in PARTS.items()) + _tuned(r1)
        med = _median(_pis(r1, "mse"))
        out.append(dict(
            finding=f"Table 1 at the paper's η on the {plat}: PI(MSE) against the paper's "
            f"{paper} %",
            verdict=V.REPRODUCES if V.reproduces(med, paper) else V.NOT_REPRODUCED,
            conditions=f"{_on(t1, plat)}, η = 0.9, {label('nn', inc)}, whole run and parts",
            effect=eff, n=seeds, command=cmd[plat],
        ))  # fmt: skip
    for plat, t1 in tables.items():
        rows, best = _rows(t1, "eta_study", "nn", t1["reading"]), _best_eta(t1)
        out.append(dict(
            finding=f"Where adaptation acts, on the {plat}: the η scale of the largest median "
            "PI(MSE), and the part of the run it comes from",
            verdict=f"largest at η × {best['eta_scale']:g}" + _held(best),
            conditions=f"{_on(t1, plat)}, {label('nn', t1['reading'])}, η × "
            + ", ".join(f"{r['eta_scale']:g}" for r in rows),
            effect="; ".join(f"{w}: {_eff(best, k)}" for k, w in PARTS.items())
            + _tuned(best), n=seeds, command=cmd[plat],
        ))  # fmt: skip
    plat = next(iter(tables))
    t1 = tables[plat]
    at1 = {r["reading"]: r for r in t1["eta_study"] if r.get("reading") and r["eta_scale"] == 1.0}
    out.append(dict(
        finding="The network's reading (Sec. 3.2): PI(MSE) at the paper's η under each",
        verdict=V.readings_agree([_pis(r, "mse") for r in at1.values()]),
        conditions=f"{_on(t1, plat)}, η = 0.9, whole run",
        effect="; ".join(f"{T.READINGS[k]}: {_eff(r, 'mse')}" for k, r in at1.items()),
        n=seeds, command=cmd[plat],
    ))  # fmt: skip
    return out


def _from_tuned(t1: dict) -> tuple:
    """The network's rows started from the tuned gains, the one of the largest median PI among
    those where the gains move, and `active(row)`: per seed, whether its gains moved."""
    rows, K0 = _rows(t1, "from_tuned", "nn", t1["reading"]), t1["tuned_gains"]["gains"]

    def active(r):
        return [V.moved(K0, p["final_gains"]) if p["finite"] else True for p in r["per_seed"]]

    return rows, max(rows, key=lambda r: (any(active(r)), _median(_pis(r, "mse")))), active


def _best_eta(t1: dict) -> dict:
    """The network's η-study row of the largest median PI(MSE) (the finding "where adaptation
    acts")."""
    return max(_rows(t1, "eta_study", "nn", t1["reading"]), key=lambda r: _median(_pis(r, "mse")))


def gain_runs(cfg, t1: dict) -> dict:
    """{label: log} of the network's seed-0 run at each η a main finding names: the paper's,
    the best, and from the tuned gains at the best there (`_from_tuned`), for K(t)."""

    def at(c, s, K=None):
        c = dataclasses.replace(
            c,
            adaptation=dataclasses.replace(
                c.adaptation, eta=tuple(e * s for e in c.adaptation.eta)
            ),
        )
        if K is not None:
            c = dataclasses.replace(c, controller=dataclasses.replace(c.controller, gains=K))
        return simulate(c)["log"]

    b, (_, bt, _) = _best_eta(t1)["eta_scale"], _from_tuned(t1)
    K = tuple(t1["tuned_gains"]["gains"])
    s = bt["eta_scale"]
    return {"from the paper's gains, η × 1": at(cfg, 1.0),
            f"from the paper's gains, η × {b:g}": at(cfg, b),
            f"from the tuned gains, η × {s:g}": at(cfg, s, K)}  # fmt: skip


def _strongest(tables: dict, cmd: dict, n_seeds: int) -> list[dict]:
    """Adaptation from the tuned fixed gains against those gains, and the nominal source
    against the oracle, on each platform."""
    out = []
    for plat, t1 in tables.items():
        rows, best, active = _from_tuned(t1)
        out.append(dict(
            finding=f"Against the strongest baseline on the {plat}: adaptation started from "
            "the tuned fixed gains, against them held fixed",
            verdict=V.verdict([p["PI"]["mse"] if p["finite"] else None for p in best["per_seed"]],
                              active(best), [bool(p.get("chaotic")) for p in best["per_seed"]]),
            conditions=f"{_on(t1, plat)}, {label('nn', t1['reading'])}, the best of η × "
            + ", ".join(f"{r['eta_scale']:g}" for r in rows) + f" where the gains move (× "
            f"{best['eta_scale']:g})",
            effect="; ".join(f"{w}: {_eff(best, k)}" for k, w in PARTS.items()),
            n=f"{n_seeds} network seeds", command=cmd[plat],
        ))  # fmt: skip
    for plat, t1 in tables.items():
        nom = {r["eta_scale"]: r for r in _rows(t1, "eta_study", "nominal")}
        ex = {r["eta_scale"]: r for r in _rows(t1, "eta_study", "exact")}
        cells = [
            f"η × {s:g}: nominal {_eff(nom[s], 'mse')}, exact {_eff(ex[s], 'mse')}" for s in nom
        ]
        bn, be = (max(d.values(), key=lambda r: _median(_pis(r, "mse"))) for d in (nom, ex))
        pn, pe = _median(_pis(bn, "mse")), _median(_pis(be, "mse"))
        at = f"nominal {pn:.1f} % at η × {bn['eta_scale']:g}, exact {pe:.1f} % at η × " + (
            f"{be['eta_scale']:g}"
        )
        out.append(dict(
            finding=f"A realistic Jacobian on the {plat}: the nominal model "
            f"({t1['nominal_error']:+.0%} in mass and inertia) against the exact one (an "
            "oracle), each at the η of its best PI (a larger J acts as a larger η)",
            verdict=f"{at}: {pn - pe:+.1f} points" if np.isfinite(pn) and np.isfinite(pe)
            else "a source diverges at every η",
            conditions=f"{_on(t1, plat)}, whole run; under torque limits: the transfer study",
            effect="; ".join(cells), n="one run each (no seed)", command=cmd[plat],
        ))  # fmt: skip
    return out


def _words(rows: list[dict]) -> dict:
    """{(source label, η scale): verdict word} of η-study rows with their PIs (`table1`)."""
    return {
        (T1MD.source_label(r), r["eta_scale"]): V.verdict(
            [p["PI"]["mse"] if p["finite"] else None for p in r["per_seed"]], None,
            [bool(p.get("chaotic")) for p in r["per_seed"]])
        for r in rows
    }  # fmt: skip


def tracked_point(cfg, t1: dict, plat: str, scales, seeds, bar, cmd: str) -> dict:
    """Whether tracking the centre of mass C (the paper's Eq. 13) in place of the axle
    midpoint A moves a verdict word of the η study (`[controller] tracked_point`): the same
    study with C tracked, each cell's word against the axle's."""
    c = dataclasses.replace(
        cfg, controller=dataclasses.replace(cfg.controller, tracked_point="centre_of_mass")
    )
    bar.expect(1)
    fixed = simulate(T.fixed_variant(c))["metrics"]["mse"]
    bar.step()
    rows = T.eta_study(c, scales, seeds, bar=bar)
    for r in rows:
        for q in (r, *r["per_seed"]):
            q["PI"] = dict(mse=PI(fixed, q["mse"]) if q["finite"] else None)
            q.update(V.chaos(fixed, q))
    axle, com = _words(t1["eta_study"]), _words(rows)
    moved = [f"{src}, η × {s:g}: {axle[src, s]} → {com[src, s]}"
             for src, s in axle if com.get((src, s)) != axle[src, s]]  # fmt: skip
    shown = "; ".join(moved[:3]) + (f"; and {len(moved) - 3} more (findings.json)"
                                    if len(moved) > 3 else "")  # fmt: skip
    a = cfg.robot.com_offset
    return dict(
        finding=f"The tracked point on the {plat}: the centre of mass C, {a:g} m ahead of the "
        "axle (Eq. 1, 13), in place of the axle midpoint A",
        verdict=f"moves {len(moved)} of {len(axle)} verdict words" if moved
        else f"moves no verdict word ({len(axle)} of {len(axle)} the same)",
        conditions=f"{_on(t1, plat)}, every source, η × " + ", ".join(f"{x:g}" for x in scales)
        + ", PI(MSE) against the fixed gains tracking the same point, whole run",
        effect=shown or "every cell the same word", n=f"{len(seeds)} network seeds",
        command=f"{cmd} --set controller.tracked_point=centre_of_mass",
        cells={f"{src}, η × {s:g}": [axle[src, s], com.get((src, s))] for src, s in axle},
    )  # fmt: skip


def calibration_bound(cal, bar) -> dict:
    """The largest PI(MSE) at the paper's η found among the protocols of the shipped calibration
    family that reproduce the paper's fixed-gain row (`calibrate`), per Jacobian source."""
    with tempfile.TemporaryDirectory() as tmp:  # its resumable sweeps are not findings
        res = CAL.calibrate(cal, Path(tmp), bar)
    b, paper = res["bound"], PAPER_TABLE1["mse"][2]
    best = {src: v["best"] for src, v in (b.get("sources") or {}).items() if v.get("best")}
    name = BOUND_LABELS
    reach = [name[s] for s, v in best.items() if V.reaches(v["PI"], paper)]
    cs = cal.section
    return dict(
        finding=f"The bound: the largest PI(MSE) at the paper's η found among the protocols "
        f"that reproduce the paper's fixed-gain row (within {cs.tolerance * 100:g} %), against its "
        f"{paper} %",
        verdict=(f"{V.REACHES} under " + ", ".join(reach)) if reach else
        (f"{V.SHORT} under every source" if best else "no protocol fits"),
        conditions=f"PD stand-in family (T_s {list(cs.control_periods)} s, T "
        f"{list(cs.durations)} s, {len(cal.axes)} unknowns), {b.get('steps')} ascent steps "
        f"from the refined protocols and from random starts ({b.get('starts')} per cell), "
        f"control delay {' and '.join(map(str, b.get('delays', [])))}; chaotic protocols apart",
        effect="; ".join(f"{name[s]}: {v['PI']:.1f} % (seeds {v['PI_min']:.1f} … "
                         f"{v['PI_max']:.1f}), T_s = {v['control_period']:g} s, T = "
                         f"{v['duration']:g} s" for s, v in best.items()) or "none",
        n=f"{len(cs.seeds)} network seeds at each best protocol",
        command=f"wmrjax calibrate configs/{CALIBRATION}",
        sources=b.get("sources"),
    )  # fmt: skip


def _claims(results: list[dict]) -> list[dict]:
    """Each claim as FINDINGS shows it (`claims.line`), with its families and per-run values."""
    keys = ("paper", "tested", "families", "values", "command")
    return [dict(finding=r["claim"], verdict=C.line(r), **{k: r[k] for k in keys}) for r in results]


QUICK_NOTE = "_A --quick run (a short protocol, two η scales, two seeds): for the tests only._\n\n"
START = "<!-- findings: written by `wmrjax report --out docs --readme README.md` -->"
END = "<!-- /findings -->"


def check_readme(path: Path | None) -> None:
    """Refuse, before anything runs, a --readme without the findings block to replace."""
    if path is None:
        return
    if Path(path).exists() and not Path(path).is_file():  # a FIFO would block the read
        raise ConfigError(f"--readme {path}: not a regular file (expected a README to update)")
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeError) as e:
        raise ConfigError(f"--readme {path}: cannot read it ({e.__class__.__name__})") from None
    if text.count(START) != 1 or text.count(END) != 1 or text.index(START) > text.index(END):
        raise ConfigError(f"--readme {path}: expected one block {START} … {END}")


def with_findings(text: str, data: dict) -> str:
    """The README text with its findings block holding `main_table(data)`."""
    head, rest = text.split(START, 1)
    return head + START + "\n" + main_table(data) + END + rest.split(END, 1)[1]


@dataclasses.dataclass(frozen=True)
class ReportSpec:
    """What `wmrjax report` runs: the full studies or the --quick ones, and the README whose
    findings block it rewrites (None: none)."""

    quick: bool = False
    readme: Path | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class ReportResult(Result):
    """`wmrjax report`'s result, DIR/findings.json, of which DIR/FINDINGS.md is `markdown`."""

    FILE = "findings.json"
    PROVENANCE = False  # docs/findings.json is committed
    transfer: dict  # platform -> `transfer.transfer`'s record
    main: list  # the five main findings: finding, verdict, conditions, effect, n, command
    more: list  # the other findings, alike
    claims: list  # per claim: its verdict, families and values
    quick: bool
    transient: float


def run(spec: ReportSpec, workdir: Path, quiet: bool = True) -> ReportResult:
    """Run the studies and write DIR/FINDINGS.md, DIR/findings.json and, given `spec.readme`,
    the findings block of that file."""
    quick, readme = spec.quick, spec.readme
    p = QUICK if quick else FULL
    cfgs = {plat: load(shipped.path(f), list(p["sets"])) for plat, f in PLATFORMS.items()}
    sets = "".join(f" --set {s}" for s in p["sets"])
    cmd = {plat: f"wmrjax table1 configs/{PLATFORMS[plat]}{sets}" for plat in cfgs}
    n_cond = {plat: len(p["conditions"] or TR.conditions(c)) for plat, c in cfgs.items()}
    total = sum(T.pieces(c) + TR.pieces(c, n_cond[plat]) for plat, c in cfgs.items())
    cal = CAL.load(shipped.path(CALIBRATION), p["calibration"])
    plant = _plant_available()
    if plant:
        c = cfgs[PLANT[1]]
        names = [x.name for x in TR.conditions(c, PLANT[2])]
        n = len([x for x in names if p["conditions"] is None or x in p["conditions"]])
        total += TR.pieces(c, n, p["scales"], p["seeds"], PLANT[2])
    total += sum(1 + len(T.study_sources(c)) for c in cfgs.values() if c.robot.com_offset != 0)
    total += CAL.pieces(cal)
    with Bar("report", quiet, total=total) as bar:
        tables = {}
        for plat, cfg in cfgs.items():
            t1 = T.table1(cfg, bar=bar, scales=p["scales"], seeds=p["seeds"])
            t1.pop("logs")
            tables[plat] = dict(t1, reading=cfg.network.inputs)
            jax.clear_caches()  # as `transfer.evaluate` does: bounded memory maps
        transfer = {
            plat: TR.transfer(cfg, p["scales"], p["seeds"], p["conditions"], bar=bar,
                              gains=tables[plat]["tuned_gains"]["gains"])
            for plat, cfg in cfgs.items()
        }  # fmt: skip
        if plant:
            transfer[PLANT[0]] = TR.transfer(
                cfgs[PLANT[1]], p["scales"], p["seeds"], p["conditions"], bar=bar,
                gains=tables[PLANT[1]]["tuned_gains"]["gains"], plant=PLANT[2])  # fmt: skip
        bound = calibration_bound(cal, bar)
        tracked = [tracked_point(cfg, tables[plat], plat, p["scales"], p["seeds"], bar, cmd[plat])
                   for plat, cfg in cfgs.items() if cfg.robot.com_offset != 0]  # fmt: skip
    study = Study(p["sets"])
    with Bar("claims", quiet, total=study.pieces(*C.STAGES)) as study.bar:
        claimed = C.check(study)
    n = len(p["seeds"])
    f, g = findings(tables, cmd, n), _strongest(tables, cmd, n)
    # the five main findings on the stand-in (the Table 1 platform), the rest on the Pioneer
    main = [f[0], f[2], f[4], g[0], g[2]]
    for plat, res in transfer.items():
        model = plat if plat in PLATFORMS else PLANT[1]  # the plant's: its model's tuning
        res["tuned_gains"] = tables[model]["tuned_gains"]
        res["command"] = f"wmrjax transfer configs/{PLATFORMS[model]}" + (f" --plant {PLANT[2]}" if
            plat == PLANT[0] else "") + (" --quick" if quick else "")  # fmt: skip
    data = dict(
        transfer=transfer,
        main=main,
        more=[r for r in f + g if r not in main] + tracked + [bound],
        claims=_claims(claimed),
        quick=quick,
        transient=next(iter(cfgs.values())).metrics.transient,
    )
    out = ReportResult(workdir=Path(workdir), **data)
    out.write()
    io.write_text(Path(workdir) / "FINDINGS.md", markdown(data))
    for plat, res in transfer.items():
        io.write_figure(Path(workdir) / FIGURES[plat], TR.heatmap(res))
    for plat, t1 in tables.items():
        io.write_figure(Path(workdir) / ETA_FIGURES[plat], T1MD.pi_eta(t1, plat))
        title = f"{plat}, {label('nn', t1['reading'])}, seed 0"
        fig = plots.gains_over_time(gain_runs(cfgs[plat], t1), title)
        io.write_figure(Path(workdir) / GAIN_FIGURES[plat], fig)
    if readme is not None:
        io.write_text(Path(readme), with_findings(Path(readme).read_text(encoding="utf-8"), data))
    return out


def _table(rows: list[dict]) -> list[str]:
    lines = ["| finding | verdict | conditions | effect, median (range) | n | command |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        cells = [r[k].replace("|", "\\|") for k in ("finding", "verdict", "conditions", "effect")]
        lines.append("| " + " | ".join([*cells, r["n"], f"`{r['command']}`"]) + " |")
    return lines


def _claim(i: int, r: dict) -> list[str]:
    """One claim: the paper's words and what was tested, the verdict and its command, and one
    row per condition family (verdict, runs it holds in, effect); the values behind each count
    stay in findings.json (claims[i].values)."""
    lines = [f"### {r['finding']}", "", f"**{r['verdict']}**; `{r['command']}`.", "",
             f"The paper: {r['paper']} Tested: {r['tested']}.", "",
             "| condition family | verdict | holds in (runs) | effect |",
             "|---|---|---|---|"]  # fmt: skip
    for f in r["families"]:
        runs = f"{f['k']} of {f['n']}" + (f" ({f['chaotic']} chaotic, left out)" if f["chaotic"]
                                          else "")  # fmt: skip
        cells = [f["condition"], f["word"], runs, f["effect"]]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return [*lines, "", f"The values, per run: findings.json, claims[{i}].values.", ""]


def main_table(data: dict) -> str:
    """The five main findings as the README shows them: finding, verdict, effect; a --quick
    run's block says so first, as FINDINGS.md does."""
    lines = [QUICK_NOTE.strip(), ""] if data["quick"] else []
    for plat, res in data.get("transfer", {}).items():
        lines += [f"- **When things change, on the {plat}:** {res['answer']}"]
    lines += [""] if data.get("transfer") else []
    lines += ["| finding | verdict | effect, median (range) over seeds |", "|---|---|---|"]
    for r in data["main"]:
        cells = [r[k].replace("|", "\\|") for k in ("finding", "verdict", "effect")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def markdown(data: dict) -> str:
    head = "# Findings\n\n" + (
        QUICK_NOTE if data["quick"] else ""
    )  # fmt: skip
    lines = [
        head + "Generated by `wmrjax report`. Each verdict states its conditions: the "
        "platform, the learning rate η (the paper's 0.9 × scale), the Jacobian source (exact is "
        "an oracle), the network's reading (docs/MODEL.md §The network) and the part of the "
        f"run (whole, the transient t < T_tr = {data['transient']:g} s, or the steady rest). "
        "Effects are PI (Eq. 67) against the fixed-gain run (the paper's gains) and, where "
        "said, against the fixed gains tuned on the same run (in-sample), as median (min … max) "
        "over the network seeds. The simulated platforms stand in for the paper's robot, whose "
        "parameters, sample time and trajectory are not given: they can reproduce the "
        "direction and size of its results, not the digits.",
        "",
        *_transfer(data),
        "## Main findings",
        "",
        main_table(data).rstrip("\n"),
        "",
        "Their conditions, n and commands:",
        "",
        *_table(data["main"]),
        "",
        *(f"![PI against η on the {plat}]({f})" for plat, f in ETA_FIGURES.items()),
        "",
        "K(t) at the η the findings name (the network, seed 0):",
        "",
        *(f"![K(t) on the {plat}]({f})" for plat, f in GAIN_FIGURES.items()),
        "",
        "## More findings",
        "",
        *_table(data["more"]),
        "",
        "## The paper's claims",
        "",
        *(line for i, r in enumerate(data["claims"]) for line in _claim(i, r)),
    ]
    return "\n".join(lines).rstrip("\n") + "\n"


def _plant_available() -> bool:
    """Whether the outside plant of `PLANT` can be had (its optional extra installed)."""
    from ..plant import load as load_plant

    try:
        load_plant(PLANT[2])
    except ConfigError:
        return False
    return True


def _transfer(data: dict) -> list[str]:
    """The headline: the transfer study's answer, table and heat map on each platform."""
    lines = ["## Does adaptation beat the best fixed gains when things change?", ""]
    for plat, res in data.get("transfer", {}).items():
        K = ", ".join(f"{k:.4g}" for k in res["tuned_gains"]["gains"])
        lines += [
            f"### {plat}", "",
            f"The fixed gains K = ({K}) are tuned on the Table 1 protocol (on the model, for an "
            "outside plant), then moved unchanged "
            f"to each condition ({TR.torque_note(res)}). Each cell: the adaptive law started "
            "from K against K held fixed, PI(MSE) median (range) over the network's seeds, for "
            "each source at its best η among those where its gains move. "
            f"`{res['command']}`; the values per η and seed: findings.json, transfer.", "",
            f"**{res['answer']}**", "",
            *TR.summary_table(res), "",
            f"![PI against the tuned fixed gains on the {plat}]({FIGURES[plat]})", "",
        ]  # fmt: skip
    return lines


def report(res: ReportResult) -> str:
    return main_table(res.record()) + f"wrote {res.workdir}/FINDINGS.md, findings.json"
