"""The paper's claims that this simulation can test, each with its measured evidence and a
verdict (`wmrjax claims`).  A claim that does not hold is reported as such, never tuned away.

Every verdict is taken over the network seeds of `study.SEEDS` and the protocol variants of
`study`: for the comparisons between controllers (Figs. 7, 8), at the same kinematic gains for
both (the paper's and the dynamic-level NN's linear-grid set), so one thing changes at a time,
with the dynamic-level NN's nominal model light and heavy (`MODEL_ERRORS`); for the Table 1
claims, on both platforms (`PLATFORMS`); Figs. 8, 19 and the SMC claim also at η × `ACTS`,
where adaptation moves the gains.  The indirect controller runs with the config's Jacobian
source and with each of `study.SOURCES` (the network under both readings of Sec. 3.2, the
nominal model).  **holds** (in every seed and variant), **does not hold** (in none) or
**depends** (holds in k of n, per variant); where it holds under one of the network's two
readings and not under the other, **depends on the network's reading** (`verdicts.claim`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import io, metrics
from ..jacobians import label
from ..progress import Bar
from . import verdicts as V
from .paper import PAPER_GAINS, PAPER_TABLE1
from .study import (
    ACTS,
    CONTROLLERS,
    INDIRECT,
    MODEL_ERRORS,
    PATHS,
    SEEDS,
    Study,
    source_of,
)  # fmt: skip


def _flatness(x: np.ndarray, fs: float) -> float:
    """Spectral flatness (geometric over arithmetic mean of the PSD, DC left out): 1 = white."""
    _, P = metrics.welch(x, fs)
    P = P[1:]
    return float(np.exp(np.mean(np.log(P))) / np.mean(P))


READINGS = tuple(label("nn", r) for r in ("increment", "command"))  # as conditions name them


def verdict(ok: dict) -> dict:
    """`verdicts.claim` with the network's readings as the conditions name them."""
    return V.claim(ok, READINGS)


def _spread(x, unit: str = "") -> str:
    """median (min … max) [unit] over the seeds that stayed finite, and how many did not."""
    x = np.asarray(x, float)
    ok = x[np.isfinite(x)]
    if not ok.size:
        return "diverged (every seed)"
    bad = f"; {x.size - ok.size} of {x.size} diverged" if ok.size < x.size else ""
    return f"{np.median(ok):.4g} ({ok.min():.4g} … {ok.max():.4g}{bad}){unit}"


def _g(gains) -> str:
    return "(" + ", ".join(f"{x:g}" for x in gains) + ")"


def _c(gains, err) -> str:
    """A condition of the controlled comparisons, as printed."""
    return f"gains {_g(gains)}, model {err:+.0%}"


def check(study: Study) -> list[dict]:
    """Every claim's verdict and evidence, in the order FINDINGS lists them."""
    ctx = _context(study)
    both = _table1_conditions(study)
    return [_fig07(study, ctx), _fig08(study, ctx), *_table1_claims(study, ctx, both),
            _fig19(study, ctx, both)]  # fmt: skip


def _context(study: Study) -> dict:
    """What every claim's evidence names: the seeds, the config's own source, the controllers'
    printed names and the variants compared."""
    seeds = f"median (min … max) over network seeds {SEEDS[0]}–{SEEDS[-1]}"
    own = source_of(study.cfg("table1"))
    name = {n: f"indirect, {own}" if n == "indirect" else n for n in CONTROLLERS}  # as printed
    variants = (
        f"at the same kinematic gains for both, the paper's {_g(PAPER_GAINS)} and the "
        f"dynamic-level NN's {_g(study.dynamic_gains)}, with its nominal model "
        + " and ".join(f"{e:+.0%}" for e in MODEL_ERRORS)
        + " in mass and inertia, the indirect controller's Jacobian from "
        + ", ".join(name[i].removeprefix("indirect, ") for i in INDIRECT)
        + " (a model-based source has no seed)"
    )
    return dict(seeds=seeds, own=own, name=name, variants=variants)


def _fig07(study: Study, ctx: dict) -> dict:
    c, seeds, own, name, variants = (
        study.controlled,
        *map(ctx.get, ("seeds", "own", "name", "variants")),
    )
    rms = {
        _c(*k): {n: [w["rms"] for w in r[n]["disturbance"]] for n in CONTROLLERS}
        for k, r in c.items()
    }
    ok = {
        f"{k}, {name[i]}": np.less(r["dynamic"], r[i]).tolist()
        for k, r in rms.items()
        for i in INDIRECT
    }
    G, E = study.dynamic_gains, MODEL_ERRORS[0]
    split = ""
    if G != PAPER_GAINS:  # the uncontrolled comparison, split into its parts
        ind_p = np.median(rms[_c(PAPER_GAINS, E)]["indirect"])
        ind_g, dyn_g = (np.median(rms[_c(G, E)][n]) for n in ("indirect", "dynamic"))
        gap = ind_p - dyn_g
        split = (
            f"; of the gap between the indirect controller ({own}) at {_g(PAPER_GAINS)} and "
            f"the dynamic-level NN at {_g(G)} (model {E:+.0%}) ({gap:.4g} m), the gains make "
            f"{ind_p - ind_g:.4g} m and the structure {ind_g - dyn_g:.4g} m"
        )
    ev = "; ".join(
        f"{k}: "
        + ", ".join(f"{name[i]} {_spread(r[i])}" for i in INDIRECT)
        + f", dynamic-level NN {_spread(r['dynamic'])}, computed torque alone "
        f"{_spread(r['computed torque'])}"
        for k, r in rms.items()
    )
    return dict(
        id="fig07",
        claim="The dynamic-level NN controller rejects a disturbance better than the "
        "indirect adaptive controller (Fig. 7), at the same kinematic gains.",
        evidence=f"RMS e_tr [m] from the pulse's start to 2 s after its end, {variants}, "
        f"{seeds}: {ev}{split}",
        values=dict(rms=rms),
        **verdict(ok),
        command=study.command("claims"),
    )


def _fig08(study: Study, ctx: dict) -> dict:
    c, seeds, own, name, variants = (
        study.controlled,
        *map(ctx.get, ("seeds", "own", "name", "variants")),
    )
    mse = {_c(*k): {n: {p: r[n][p] for p in PATHS} for n in CONTROLLERS} for k, r in c.items()}
    fast = study.paths_acting  # the indirect controller where adaptation acts, η × ACTS
    acts = f"indirect, η × {ACTS:g}"
    for gains, err in c:
        mse[_c(gains, err)][acts] = fast[gains]
    shown = {**name, acts: f"indirect, {own}, η × {ACTS:g}"}
    ok = {
        f"{p}, {k}, {shown[i]}": np.less(m[i][p], m["dynamic"][p]).tolist()
        for i in (*INDIRECT, acts)
        for k, m in mse.items()
        for p in PATHS
    }
    ev = "; ".join(
        f"{p} at {k}: "
        + ", ".join(f"{shown[i]} {_spread(m[i][p])}" for i in (*INDIRECT, acts))
        + f", dynamic-level NN {_spread(m['dynamic'][p])}"
        for k, m in mse.items()
        for p in PATHS
    )
    return dict(
        id="fig08",
        claim="The indirect adaptive controller tracks the sinusoid, the square and "
        "the circle more precisely than the dynamic-level NN (Fig. 8), at the same "
        "kinematic gains.",
        evidence=f"MSE [m²], {variants}, {seeds}: {ev}",
        values=dict(mse=mse),
        **verdict(ok),
        command=study.command("claims"),
    )


def _table1_conditions(study: Study) -> dict:
    """{condition: the fixed run and each seed's adaptive run}: every source at the paper's η,
    and at η × ACTS where adaptation acts, on each platform."""
    return {
        f"{plat}, {src}, η × {s:g}": dict(fixed=t["fixed"], **r)
        for s, runs in ((1.0, study.table1_platforms), (ACTS, study.table1_acting))
        for plat, t in runs.items()
        for src, r in t["sources"].items()
    }


def _each(f, over) -> str:
    return "; ".join(f"{cond}: {f(cond)}" for cond in over)


def _on(study: Study, seeds: str) -> str:
    plats = list(study.table1_platforms)
    return (
        f"on {' and '.join(plats)}, with the Jacobian from "
        + ", ".join(next(iter(study.table1_platforms.values()))["sources"])
        + f", {seeds} (a model-based source has no seed)"
    )


def _table1_claims(study: Study, ctx: dict, both: dict) -> list[dict]:
    """The three Table 1 claims: the MSE cut, its size, and SMC_u down with SMC_ω up."""
    out = []
    pis, pi, mf = {}, {}, {}
    for cond, t in both.items():
        mf[cond] = t["fixed"]["metrics"]
        pis[cond] = [
            {k: metrics.PI(mf[cond][k], r["metrics"][k]) for k in ("mse", "smc_u", "smc_w")}
            for r in t["seeds"]
        ]
        pi[cond] = {k: [p[k] for p in pis[cond]] for k in ("mse", "smc_u", "smc_w")}
    on = _on(study, ctx["seeds"])
    at1 = [k for k in both if k.endswith(", η × 1")]  # the paper's η: the Table 1 claims' own
    pi1 = {k.removesuffix(", η × 1"): pi[k] for k in at1}
    tuned = study.table1_tuned

    def against_tuned(k):  # the same seeds against the platform's tuned fixed gains
        t = tuned[k.split(", ", 1)[0]]
        m = t["fixed"]["metrics"]["mse"]
        v = [metrics.PI(m, r["metrics"]["mse"]) for r in both[k]["seeds"]]
        K = ", ".join(f"{x:.4g}" for x in t["gains"])
        return f"against the tuned gains (in-sample) K = ({K}), MSE {m:.4g} m²: PI " + (
            _spread(v, " %")
        )

    out.append(
        dict(
            id="table1-mse",
            claim="Adaptive gains cut the MSE against fixed gains tuned for the "
            "sinusoid (Table 1).",
            evidence=f"{on}: "
            + _each(
                lambda k: (
                    f"MSE fixed {mf[k]['mse']:.4g} m², adaptive "
                    f"{_spread([r['metrics']['mse'] for r in both[k]['seeds']], ' m²')}, PI "
                    f"against the paper's gains {_spread(pi[k]['mse'], ' %')}; {against_tuned(k)}"
                ),
                at1,
            ),
            values=pi1,
            **verdict({k: [x > 0 for x in v["mse"]] for k, v in pi1.items()}),
            command=study.command("table1"),
        )
    )
    paper_pi = PAPER_TABLE1["mse"][2]
    near = {k: [paper_pi / 2 <= x <= 2 * paper_pi for x in v["mse"]] for k, v in pi1.items()}
    out.append(
        dict(
            id="table1-mse-size",
            claim=f"... by about as much as the paper's {paper_pi} % (within a "
            "factor of two) with the paper's learning rates.",
            evidence=f"PI {on}: "
            + _each(lambda k: _spread(pi[k]["mse"], " %"), at1)
            + f", against the paper's {paper_pi} %",
            values=pi1,
            **verdict(near),
            command=study.command("table1"),
        )
    )
    on_both = f"{on}, at the paper's η and at η × {ACTS:g} (where adaptation moves the gains)"
    out.append(
        dict(
            id="table1-smc",
            claim="Adaptive gains lower SMC_u and raise SMC_ω (Table 1: PI 8.64 % and −6.28 %).",
            evidence=f"{on_both}: "
            + _each(
                lambda k: (
                    f"PI SMC_u {_spread(pi[k]['smc_u'], ' %')}, "
                    f"PI SMC_ω {_spread(pi[k]['smc_w'], ' %')}"
                ),
                both,
            ),
            values=pi,
            **verdict({k: [x["smc_u"] > 0 and x["smc_w"] < 0 for x in pis[k]] for k in both}),
            command=study.command("table1"),
        )
    )

    return out


def _fig19(study: Study, ctx: dict, both: dict) -> dict:
    on_both = (
        f"{_on(study, ctx['seeds'])}, at the paper's η and at η × {ACTS:g} (where adaptation "
        "moves the gains)"
    )
    ff, fa = {}, {}
    for cond, t in both.items():
        fs = 1.0 / t["config"].sim.control_period
        ff[cond] = _flatness(metrics.e_tr(t["fixed"]["log"]), fs)
        fa[cond] = [_flatness(metrics.e_tr(r["log"]), fs) for r in t["seeds"]]
    return dict(
        id="fig19",
        claim="The fixed-gain trajectory error has the flatter spectrum (Fig. 19).",
        evidence=f"spectral flatness of the e_tr PSD {on_both}: "
        + _each(lambda k: f"fixed {ff[k]:.3g}, adaptive {_spread(fa[k])}", both),
        values=dict(fixed=ff, adaptive=fa),
        **verdict({k: [ff[k] > a for a in fa[k]] for k in both}),
        command=study.command("figures --only fig19"),
    )


def _table(results: list[dict]) -> str:
    lines = []
    for r in results:
        word = r["verdict"].upper()
        per = ", ".join(f"{c}: {v}" for c, v in r["per_condition"].items())
        if r["verdict"] == "depends":
            word = f"DEPENDS: holds in {r['k']} of {r['n']} ({per})"
        elif "by_reading" in r:
            each = ", ".join(f"{k}: {v}" for k, v in r["by_reading"].items())
            word = (
                f"DEPENDS ON THE NETWORK'S READING ({each}): holds in {r['k']} of {r['n']} ({per})"
            )
        lines += [
            f"[{word}] {r['id']}: {r['claim']}",
            f"    measured: {r['evidence']}",
            f"    command: {r['command']}",
        ]
    count = {w: sum(r["verdict"].startswith(w) for r in results) for w in ("holds", "depends")}
    lines.append(
        f"{count['holds']} of {len(results)} claims hold in every seed and variant tested, "
        f"{count['depends']} depend on them, {len(results) - sum(count.values())} hold in none."
    )
    return "\n".join(lines)


# the stages of `Study` that `check` reads
STAGES = (
    "controlled", "dynamic_gains", "table1_platforms", "table1_tuned", "table1_acting",
    "paths_acting",
)  # fmt: skip


def run(study: Study, workdir: Path, quiet: bool = True) -> dict:
    """`wmrjax claims`: every testable claim with its evidence and verdict; DIR/claims.json."""
    with Bar("claims", quiet, total=study.pieces(*STAGES)) as study.bar:
        res = check(study)
    io.write_json(
        Path(workdir) / "claims.json",
        dict(claims=res, sets=list(study.sets), provenance=io.provenance()),
    )
    return dict(claims=res, workdir=Path(workdir))


def report(res: dict) -> str:
    return _table(res["claims"]) + f"\nwrote {res['workdir']}/claims.json"
