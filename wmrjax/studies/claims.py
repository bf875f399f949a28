"""The paper's claims that this simulation can test, each as the paper states it, with its
measured evidence and a verdict (`wmrjax claims`).  A claim that does not hold is reported as
such, never tuned away.

Each claim is judged per condition family (a platform or a gain set × a Jacobian source × an
η scale), every run counted once, by the rules of `verdicts` (`family`, `family_of_pis`,
`claim`): holds, does not hold or mixed per family; holds, does not hold, depends on X or mixed
over them.  Every run is checked for chaos (its twin `run.nudged` by 1e-12): a chaotic run is
reported apart and decides nothing.  The controller comparisons (Figs. 7, 8) run every
controller of `study.CONTROLLERS` at the same kinematic gains (the paper's and the dynamic-level
NN's linear-grid set), with the dynamic-level NN's nominal model light and heavy
(`MODEL_ERRORS`); Fig. 8 also in the paper's own setup, the dynamic-level NN at the gains it
was tuned to on the line.  The Table 1 claims and Fig. 19 run on both platforms (`PLATFORMS`).
Every claim is checked at the paper's η and at η × `ACTS`, where adaptation moves the gains.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .. import metrics
from ..progress import Bar
from . import verdicts as V
from .paper import PAPER_GAINS, PAPER_TABLE1
from .result import Result
from .study import ACTS, INDIRECT, MODEL_ERRORS, PATHS, SEEDS, Study, source_of

MUCH = 2.0  # "much better" (Fig. 7): the dynamic-level NN's window RMS at most 1/MUCH the other's
FLATTER = 1.1  # "flatter" (Fig. 19): the fixed run's spectral flatness above FLATTER × adaptive's
ETAS = (1.0, ACTS)  # the η scales every claim is checked at
MODELS = " and ".join(f"{e:+.0%}" for e in MODEL_ERRORS)  # the dynamic-level NN's model errors


def _flatness(x: np.ndarray, fs: float) -> float:
    """Spectral flatness (geometric over arithmetic mean of the PSD, DC left out): 1 = white."""
    _, P = metrics.welch(x, fs)
    P = P[1:]
    return float(np.exp(np.mean(np.log(P))) / np.mean(P))


def _spread(x, unit: str = "") -> str:
    """median (min … max) [unit] over the values that stayed finite, and how many did not."""
    x = np.asarray(x, float)
    ok = x[np.isfinite(x)]
    if not ok.size:
        return "diverged (every run)"
    bad = f"; {x.size - ok.size} of {x.size} diverged" if ok.size < x.size else ""
    if x.size == 1:
        return f"{ok[0]:.4g}{unit}"
    return f"{np.median(ok):.4g} ({ok.min():.4g} … {ok.max():.4g}{bad}){unit}"


def _g(gains) -> str:
    return "(" + ", ".join(f"{x:g}" for x in gains) + ")"


def _eta(s: float) -> str:
    return f"η × {s:g}"


def _src(name: str, own: str) -> str:
    """The Jacobian source of a controller of `CONTROLLERS` ("indirect" has the config's own)."""
    return name.removeprefix("indirect, ") if name != "indirect" else own


def _pairs(a: list, b: list) -> list[tuple]:
    """Seed-wise pairs of two controllers' runs; a model-based run (one) pairs with every seed."""
    n = max(len(a), len(b))
    return [(a[i % len(a)], b[i % len(b)]) for i in range(n)]


def check(study: Study) -> list[dict]:
    """Every claim's verdict and evidence, in the order FINDINGS lists them."""
    own = source_of(study.cfg("table1"))
    both = _table1_families(study)
    return [_fig07(study, own), _fig08(study, own), *_table1_claims(study, both),
            _fig19(study, both)]  # fmt: skip


def _result(id_, claim, paper, tested, rows, axes, command) -> dict:
    """A claim's record: `verdicts.claim` over `rows` ({key: (family, effect, runs)})."""
    fams = {key: dict(f, effect=effect) for key, (f, effect, _) in rows.items()}
    return dict(
        id=id_, claim=claim, paper=paper, tested=tested, **V.claim(fams, axes),
        values={", ".join(key): runs for key, (_, _, runs) in rows.items()}, command=command,
    )  # fmt: skip


def _fig07(study: Study, own: str) -> dict:
    """Fig. 7: the dynamic-level NN's window RMS at most 1/`MUCH` of the indirect controller's,
    per (gains, source, η); the runs: each model error × each seed, paired seed-wise."""
    c, act = study.controlled, study.disturbance_acting
    rows = {}
    for gains in (PAPER_GAINS, study.dynamic_gains):
        for s in ETAS:
            for name in INDIRECT:
                ind = act[gains][name] if s != 1.0 else c[gains, MODEL_ERRORS[0]][name]
                runs = []
                for err in MODEL_ERRORS:
                    dyn = c[gains, err]["dynamic"]
                    for (i, ti), (d, td) in _pairs(
                        list(zip(ind["disturbance"], ind["twin"]["disturbance"])),
                        list(zip(dyn["disturbance"], dyn["twin"]["disturbance"])),
                    ):
                        chaotic = V.shifted(i["rms"], ti["rms"]) or V.shifted(d["rms"], td["rms"])
                        runs.append(dict(model_error=err, dynamic=d["rms"], indirect=i["rms"],
                                         chaotic=chaotic))  # fmt: skip
                ok = [r["dynamic"] <= r["indirect"] / MUCH for r in runs]
                fam = V.family(ok, [r["chaotic"] for r in runs])
                K = np.asarray(ind["final_gains"], float)
                fin = K[np.all(np.isfinite(K), axis=1)]
                K = np.median(fin, axis=0) if len(fin) else K[0]
                effect = (
                    f"RMS e_tr dynamic NN {_spread([r['dynamic'] for r in runs], ' m')}, "
                    f"indirect {_spread([w['rms'] for w in ind['disturbance']], ' m')}; "
                    f"indirect K(T) {_g(np.round(K, 3))}"
                )
                rows[f"gains {_g(gains)}", _src(name, own), _eta(s)] = (fam, effect, runs)
    return _result(
        "fig07",
        "The dynamic-level NN controller rejects a disturbance much better than the indirect "
        "adaptive controller (Fig. 7).",
        "Fig. 7: under the same disturbance the dynamic-level NN controller's error is much "
        "smaller than the indirect adaptive controller's.",
        f"per run, RMS e_tr from the pulse's start to 2 s after its end, the dynamic-level NN's "
        f'at most 1/{MUCH:g} of the indirect controller\'s ("much better"), both at the same '
        f"kinematic gains, the dynamic-level NN's model {MODELS} "
        f"in mass and inertia, network seeds {SEEDS[0]}–{SEEDS[-1]}, the indirect controller "
        f"at the paper's η and at η × {ACTS:g}, where its gains move",
        rows,
        ("gains", "Jacobian source", "η"),
        study.command("claims"),
    )


def _fig08(study: Study, own: str) -> dict:
    """Fig. 8: the indirect controller's MSE below the dynamic-level NN's on every path, per
    (setup, source, η); the runs: each path × each model error × each seed, paired seed-wise."""
    c, fast, G = study.controlled, study.paths_acting, study.dynamic_gains
    setups = {  # label: (the indirect controller's gains, the dynamic-level NN's)
        f"paper's setup: indirect at {_g(PAPER_GAINS)}, dynamic NN at {_g(G)} tuned on the line":
            (PAPER_GAINS, G),
        f"equal gains {_g(PAPER_GAINS)}": (PAPER_GAINS, PAPER_GAINS),
        f"equal gains {_g(G)}": (G, G),
    }  # fmt: skip
    arms = [(n, 1.0) for n in INDIRECT] + [("indirect", ACTS)]
    rows = {}
    for label, (gi, gd) in setups.items():
        for name, s in arms:
            ind = fast[gi] if s != 1.0 else c[gi, MODEL_ERRORS[0]][name]
            runs = []
            for p in PATHS:
                for err in MODEL_ERRORS:
                    dyn = c[gd, err]["dynamic"]
                    for (i, ti), (d, td) in _pairs(
                        list(zip(ind[p], ind["twin"][p])), list(zip(dyn[p], dyn["twin"][p]))
                    ):
                        runs.append(dict(path=p, model_error=err, indirect=i, dynamic=d,
                                         chaotic=V.shifted(i, ti) or V.shifted(d, td)))  # fmt: skip
            fam = V.family([r["indirect"] < r["dynamic"] for r in runs],
                           [r["chaotic"] for r in runs])  # fmt: skip
            effect = "MSE [m²], median indirect / dynamic NN: " + "; ".join(
                f"{p} {np.median([r['indirect'] for r in runs if r['path'] == p]):.3g} / "
                f"{np.median([r['dynamic'] for r in runs if r['path'] == p]):.3g}"
                for p in PATHS
            )
            rows[label, _src(name, own), _eta(s)] = (fam, effect, runs)
    return _result(
        "fig08",
        "The indirect adaptive controller tracks the sinusoid, the square and the circle more "
        "precisely than the dynamic-level NN (Fig. 8).",
        "Fig. 8: the indirect adaptive controller tracks each path more precisely; the "
        "dynamic-level NN's gains, tuned on a line, do not fit the curved paths.",
        "per run, the indirect controller's MSE below the dynamic-level NN's, on each path, "
        f"with the dynamic-level NN's model {MODELS}, network seeds {SEEDS[0]}–{SEEDS[-1]}: "
        "in the paper's setup (its mechanism) and, as "
        "the control, at equal gains",
        rows,
        ("setup", "Jacobian source", "η"),
        study.command("claims"),
    )


def _table1_families(study: Study) -> dict:
    """{(platform, source, η): dict(fixed=run, seeds=[adaptive run per seed, with its twin],
    config)} at the paper's η and at η × ACTS, on each platform."""
    return {
        (plat, src, _eta(s)): dict(fixed=t["fixed"], **r)
        for s, runs in ((1.0, study.table1_platforms), (ACTS, study.table1_acting))
        for plat, t in runs.items()
        for src, r in t["sources"].items()
    }


def _chaotic(fixed: dict, run: dict) -> bool:
    """`verdicts.chaos` of an adaptive run against its fixed run, by its nudged twin."""
    p = dict(mse=run["metrics"]["mse"], mse_nudged=run["twin"]["metrics"]["mse"],
             finite=run["status"] == "ok")  # fmt: skip
    return V.chaos(fixed["metrics"]["mse"], p)["chaotic"]


def _per_seed(t: dict) -> list[dict]:
    """Each seed's PIs (Eq. 67) against the fixed run, whether its gains moved and its chaos."""
    mf, K0 = t["fixed"]["metrics"], t["config"].controller.gains
    return [
        dict(**{k: metrics.PI(mf[k], r["metrics"][k]) for k in ("mse", "smc_u", "smc_w")},
             moved=V.moved(K0, r["metrics"]["final_gains"]), chaotic=_chaotic(t["fixed"], r))
        for r in t["seeds"]
    ]  # fmt: skip


def _table1_claims(study: Study, both: dict) -> list[dict]:
    """The three Table 1 claims: the MSE cut, its size, and SMC_u down with SMC_ω up."""
    axes = ("platform", "Jacobian source", "η")
    tuned, per = study.table1_tuned, {k: _per_seed(t) for k, t in both.items()}

    def col(k, name):
        return [p[name] for p in per[k]]

    def vs_tuned(k):  # the same seeds against the platform's tuned fixed gains
        m = tuned[k[0]]["fixed"]["metrics"]["mse"]
        return [metrics.PI(m, r["metrics"]["mse"]) for r in both[k]["seeds"]]

    cut = {
        k: (V.family_of_pis(col(k, "mse"), col(k, "moved"), col(k, "chaotic")),
            f"PI(MSE) {V.effect(col(k, 'mse'), col(k, 'chaotic'))}; against the tuned gains "
            f"(in-sample) {V.effect(vs_tuned(k), col(k, 'chaotic'))}", per[k])
        for k in both
    }  # fmt: skip
    paper_pi = PAPER_TABLE1["mse"][2]
    size = {
        k: (V.family([V.reproduces(x, paper_pi) for x in col(k, "mse")], col(k, "chaotic")),
            f"PI(MSE) {V.effect(col(k, 'mse'), col(k, 'chaotic'))}", per[k])
        for k in both
    }  # fmt: skip
    smc = {
        k: (_smc_family(per[k]), f"PI SMC_u {V.effect(col(k, 'smc_u'), col(k, 'chaotic'))}; "
            f"PI SMC_ω {V.effect(col(k, 'smc_w'), col(k, 'chaotic'))}", per[k])
        for k in both
    }  # fmt: skip
    plats = " and ".join(study.table1_platforms)
    on = (f"on {plats}, fixed gains {_g(PAPER_GAINS)}, network seeds {SEEDS[0]}–{SEEDS[-1]} (a "
          f"model-based source has no seed), at the paper's η and at η × {ACTS:g}")  # fmt: skip
    cmd = study.command("table1")
    return [
        _result("table1-mse", "Adaptive gains cut the MSE against fixed gains tuned for the "
                "sinusoid (Table 1).", "Table 1: PI(MSE) 59.18 % against fixed gains.",
                f"per family, {V.HELPS} (every seed's PI(MSE) > 0, the median ≥ {V.POINTS:g} "
                f"point), {on}", cut, axes, cmd),
        _result("table1-mse-size", f"... by about as much as the paper's {paper_pi} % (within a "
                "factor of two).", f"Table 1: PI(MSE) {paper_pi} %.",
                f"per run, PI(MSE) within a factor of two of {paper_pi} %, {on}", size, axes, cmd),
        _result("table1-smc", "Adaptive gains lower SMC_u and raise SMC_ω (Table 1: PI 8.64 % "
                "and −6.28 %).", "Table 1: PI(SMC_u) 8.64 %, PI(SMC_ω) −6.28 %.",
                f"per family, PI(SMC_u) {V.HELPS} and PI(SMC_ω) {V.WORSENS} by the same "
                f"threshold (holds: both, mixed: one), {on}", smc, axes, cmd),
    ]  # fmt: skip


def _smc_family(per: list[dict]) -> dict:
    """SMC_u lowered (`family_of_pis` holds) and SMC_ω raised (its negated PIs hold): holds
    where both do, does not hold where neither does, else mixed; k counts the seeds with both."""
    ch = [p["chaotic"] for p in per]
    u = V.family_of_pis([p["smc_u"] for p in per], None, ch)
    w = V.family_of_pis([-p["smc_w"] for p in per], None, ch)
    out = V.family([p["smc_u"] > 0 and p["smc_w"] < 0 for p in per], ch)
    if out["word"] != V.CHAOTIC:
        n_hold = (u["word"] == V.HOLDS) + (w["word"] == V.HOLDS)
        out["word"] = {2: V.HOLDS, 1: V.MIXED, 0: V.FAILS}[n_hold]
    return out


def _fig19(study: Study, both: dict) -> dict:
    """Fig. 19: the fixed run's e_tr spectrum flatter than each seed's adaptive one, over the
    steady part (t ≥ T_tr), by `FLATTER`."""
    rows = {}
    for k, t in both.items():
        cfg = t["config"]
        fs, T_tr = 1.0 / cfg.sim.control_period, cfg.metrics.transient

        def flat(run):
            return _flatness(metrics.e_tr(run["log"])[np.asarray(run["log"]["t"]) >= T_tr], fs)

        ff = flat(t["fixed"])
        runs = [dict(fixed=ff, adaptive=flat(r), chaotic=_chaotic(t["fixed"], r))
                for r in t["seeds"]]  # fmt: skip
        fam = V.family([ff > FLATTER * r["adaptive"] for r in runs], [r["chaotic"] for r in runs])
        effect = f"flatness fixed {ff:.3g}, adaptive {_spread([r['adaptive'] for r in runs])}"
        rows[k] = (fam, effect, runs)
    return _result(
        "fig19", "The fixed-gain trajectory error has the flatter spectrum (Fig. 19).",
        "Fig. 19: the fixed-gain controller's error spectrum is flatter (closer to white noise).",
        f"per run, the spectral flatness (1 = white) of the e_tr PSD over the steady part "
        f"(t ≥ T_tr), the fixed run's above {FLATTER:g} × the adaptive run's (\"flatter\"), on "
        f"{' and '.join(study.table1_platforms)}, at the paper's η and at η × {ACTS:g}",
        rows, ("platform", "Jacobian source", "η"), study.command("figures --only fig19"),
    )  # fmt: skip


def line(r: dict) -> str:
    """A claim's verdict in words: the word, the families it holds in, and what it depends on."""
    word = r["verdict"]
    dep = "; ".join(f"{x}: holds at {d['holds']}, not at {d['fails']}"
                    for x, d in r["depends"].items())  # fmt: skip
    mixed = sum(f["word"] == V.MIXED for f in r["families"])
    chaotic = sum(f["word"] == V.CHAOTIC for f in r["families"])
    tail = f", mixed in {mixed}" if mixed else ""
    tail += f"; {chaotic} chaotic, left out" if chaotic else ""
    return f"{word} (holds in {r['k']} of {r['n']} condition families{tail})" + (
        f" ({dep})" if dep else ""
    )


def _table(results: list[dict]) -> str:
    lines = []
    for r in results:
        lines += [f"[{r['verdict']}] {r['id']}: {r['claim']}", f"    {line(r)}",
                  f"    paper: {r['paper']}", f"    tested: {r['tested']}"]  # fmt: skip
        lines += [f"    - {f['condition']}: {f['word']}, {f['k']} of {f['n']}"
                  + (f" ({f['chaotic']} chaotic, left out)" if f["chaotic"] else "")
                  + f"; {f['effect']}" for f in r["families"]]  # fmt: skip
        lines.append(f"    command: {r['command']}")
    count = {w: sum(r["verdict"] == w for r in results) for w in (V.HOLDS, V.FAILS)}
    lines.append(
        f"{count[V.HOLDS]} of {len(results)} claims hold in every condition family, "
        f"{count[V.FAILS]} in none, {len(results) - sum(count.values())} depend or are mixed."
    )
    return "\n".join(lines)


# the stages of `Study` that `check` reads
STAGES = (
    "controlled", "dynamic_gains", "table1_platforms", "table1_tuned", "table1_acting",
    "paths_acting", "disturbance_acting",
)  # fmt: skip


@dataclasses.dataclass(frozen=True, kw_only=True)
class ClaimsResult(Result):
    """`wmrjax claims`' result, DIR/claims.json: `check`'s claims and the --set changes."""

    FILE = "claims.json"
    claims: list  # `check`: per claim its evidence, families and verdict
    sets: list


def run(study: Study, workdir: Path, quiet: bool = True) -> ClaimsResult:
    """`wmrjax claims`: every testable claim with its evidence and verdict; DIR/claims.json."""
    with Bar("claims", quiet, total=study.pieces(*STAGES)) as study.bar:
        out = ClaimsResult(workdir=Path(workdir), claims=check(study), sets=list(study.sets))
    out.write()
    return out


def report(res: ClaimsResult) -> str:
    return _table(res.claims) + f"\nwrote {res.workdir}/claims.json"
