"""The paper's claims that this simulation can test, each with its measured evidence and a
verdict (`wmrjax claims`).  A claim that does not hold is reported as such, never tuned away.

Every verdict is taken over the network seeds of `study.SEEDS` and the protocol variants of
`study`: for the comparisons between controllers (Figs. 7, 8), at the same kinematic gains for
both (the paper's and the dynamic-level NN's linear-grid set), so one thing changes at a time,
with the dynamic-level NN's nominal model light and heavy (`MODEL_ERRORS`); for the Table 1
claims, on both platforms (`PLATFORMS`); Figs. 8, 19 and the SMC claim also at η × `ACTS`,
where adaptation moves the gains.  **holds** (in every seed and variant), **does not hold**
(in none) or **depends** (holds in k of n, per variant)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import io, metrics
from ..progress import Bar
from .study import ACTS, CONTROLLERS, MODEL_ERRORS, PAPER_GAINS, PATHS, SEEDS, Study
from .table1 import PAPER_TABLE1


def _flatness(x: np.ndarray, fs: float) -> float:
    """Spectral flatness (geometric over arithmetic mean of the PSD, DC left out): 1 = white."""
    _, P = metrics.welch(x, fs)
    P = P[1:]
    return float(np.exp(np.mean(np.log(P))) / np.mean(P))


def verdict(ok: dict) -> dict:
    """{condition: [bool per seed]} -> holds (in every seed and condition), does not hold (in
    none) or depends (holds in k of n), with the count per condition."""
    flat = [bool(x) for v in ok.values() for x in v]
    k, n = sum(flat), len(flat)
    word = "holds" if k == n else "does not hold" if k == 0 else "depends"
    per = {c: f"{sum(bool(x) for x in v)} of {len(v)}" for c, v in ok.items()}
    return dict(verdict=word, k=k, n=n, per_condition=per, holds=word == "holds")


def _spread(x) -> str:
    x = np.asarray(x, float)
    return f"{np.median(x):.4g} ({x.min():.4g} … {x.max():.4g})"


def _g(gains) -> str:
    return "(" + ", ".join(f"{x:g}" for x in gains) + ")"


def _c(gains, err) -> str:
    """A condition of the controlled comparisons, as printed."""
    return f"gains {_g(gains)}, model {err:+.0%}"


def check(study: Study) -> list[dict]:
    out = []
    c = study.controlled
    seeds = f"median (min … max) over network seeds {SEEDS[0]}–{SEEDS[-1]}"
    variants = (
        f"at the same kinematic gains for both, the paper's {_g(PAPER_GAINS)} and the "
        f"dynamic-level NN's {_g(study.dynamic_gains)}, with its nominal model "
        + " and ".join(f"{e:+.0%}" for e in MODEL_ERRORS)
        + " in mass and inertia"
    )

    rms = {
        _c(*k): {n: [w["rms"] for w in r[n]["disturbance"]] for n in CONTROLLERS}
        for k, r in c.items()
    }
    ok = {k: np.less(r["dynamic"], r["indirect"]).tolist() for k, r in rms.items()}
    G, E = study.dynamic_gains, MODEL_ERRORS[0]
    split = ""
    if G != PAPER_GAINS:  # the uncontrolled comparison, split into its parts
        ind_p = np.median(rms[_c(PAPER_GAINS, E)]["indirect"])
        ind_g, dyn_g = (np.median(rms[_c(G, E)][n]) for n in ("indirect", "dynamic"))
        gap = ind_p - dyn_g
        split = (
            f"; of the gap between the indirect controller at {_g(PAPER_GAINS)} and the "
            f"dynamic-level NN at {_g(G)} (model {E:+.0%}) ({gap:.4g} m), the gains make "
            f"{ind_p - ind_g:.4g} m and the structure {ind_g - dyn_g:.4g} m"
        )
    ev = "; ".join(
        f"{k}: indirect {_spread(r['indirect'])}, dynamic-level NN "
        f"{_spread(r['dynamic'])}, computed torque alone {_spread(r['computed torque'])}"
        for k, r in rms.items()
    )
    out.append(
        dict(
            id="fig07",
            claim="The dynamic-level NN controller rejects a disturbance better than the "
            "indirect adaptive controller (Fig. 7), at the same kinematic gains.",
            evidence=f"RMS e_tr [m] from the pulse's start to 2 s after its end, {variants}, "
            f"{seeds}: {ev}{split}",
            values=dict(rms=rms),
            **verdict(ok),
            command=study.command("claims"),
        )
    )

    mse = {_c(*k): {n: {p: r[n][p] for p in PATHS} for n in CONTROLLERS} for k, r in c.items()}
    fast = study.paths_acting  # the indirect controller where adaptation acts, η × ACTS
    for gains, err in c:
        mse[_c(gains, err)][f"indirect, η × {ACTS:g}"] = fast[gains]
    ok = {
        f"{p}, {k}, η × {s:g}": np.less(m[name][p], m["dynamic"][p]).tolist()
        for s, name in ((1.0, "indirect"), (ACTS, f"indirect, η × {ACTS:g}"))
        for k, m in mse.items()
        for p in PATHS
    }
    ev = "; ".join(
        f"{p} at {k}: indirect {_spread(m['indirect'][p])} (η × {ACTS:g}: "
        f"{_spread(m[f'indirect, η × {ACTS:g}'][p])}), dynamic-level NN "
        f"{_spread(m['dynamic'][p])}"
        for k, m in mse.items()
        for p in PATHS
    )
    out.append(
        dict(
            id="fig08",
            claim="The indirect adaptive controller tracks the sinusoid, the square and "
            "the circle more precisely than the dynamic-level NN (Fig. 8), at the same "
            "kinematic gains.",
            evidence=f"MSE [m²], {variants}, {seeds}: {ev}",
            values=dict(mse=mse),
            **verdict(ok),
            command=study.command("claims"),
        )
    )

    runs = study.table1_platforms
    both = {  # the paper's η, and η × ACTS where adaptation acts
        **{f"{plat}, η × 1": t for plat, t in runs.items()},
        **{f"{plat}, η × {ACTS:g}": t for plat, t in study.table1_acting.items()},
    }
    pis, pi, mf = {}, {}, {}
    for plat, t in both.items():
        mf[plat] = t["fixed"]["metrics"]
        pis[plat] = [
            {k: metrics.PI(mf[plat][k], r["metrics"][k]) for k in ("mse", "smc_u", "smc_w")}
            for r in t["seeds"]
        ]
        pi[plat] = {k: [p[k] for p in pis[plat]] for k in ("mse", "smc_u", "smc_w")}
    on = f"on {' and '.join(runs)}, {seeds}"
    pi1 = {p: pi[f"{p}, η × 1"] for p in runs}  # the paper's η: the Table 1 claims' own
    mf1 = {p: mf[f"{p}, η × 1"] for p in runs}

    def each(f, over=runs):
        return "; ".join(f"{plat}: {f(plat)}" for plat in over)

    out.append(
        dict(
            id="table1-mse",
            claim="Adaptive gains cut the MSE against fixed gains tuned for the "
            "sinusoid (Table 1).",
            evidence=f"{on}: "
            + each(
                lambda p: (
                    f"MSE fixed {mf1[p]['mse']:.4g} m², adaptive "
                    f"{_spread([r['metrics']['mse'] for r in runs[p]['seeds']])} m², PI "
                    f"{_spread(pi1[p]['mse'])} %"
                )
            ),
            values=pi1,
            **verdict({p: [x > 0 for x in pi1[p]["mse"]] for p in runs}),
            command=study.command("table1"),
        )
    )
    paper_pi = PAPER_TABLE1["mse"][2]
    near = {p: [paper_pi / 2 <= x <= 2 * paper_pi for x in v["mse"]] for p, v in pi1.items()}
    out.append(
        dict(
            id="table1-mse-size",
            claim=f"... by about as much as the paper's {paper_pi} % (within a "
            "factor of two) with the paper's learning rates.",
            evidence=f"PI {on}: "
            + each(lambda p: f"{_spread(pi1[p]['mse'])} %")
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
            + each(
                lambda p: (
                    f"PI SMC_u {_spread(pi[p]['smc_u'])} %, PI SMC_ω {_spread(pi[p]['smc_w'])} %"
                ),
                both,
            ),
            values=pi,
            **verdict({p: [x["smc_u"] > 0 and x["smc_w"] < 0 for x in pis[p]] for p in both}),
            command=study.command("table1"),
        )
    )

    ff, fa = {}, {}
    for plat, t in both.items():
        fs = 1.0 / t["config"].sim.control_period
        ff[plat] = _flatness(metrics.e_tr(t["fixed"]["log"]), fs)
        fa[plat] = [_flatness(metrics.e_tr(r["log"]), fs) for r in t["seeds"]]
    out.append(
        dict(
            id="fig19",
            claim="The fixed-gain trajectory error has the flatter spectrum (Fig. 19).",
            evidence=f"spectral flatness of the e_tr PSD {on_both}: "
            + each(lambda p: f"fixed {ff[p]:.3g}, adaptive {_spread(fa[p])}", both),
            values=dict(fixed=ff, adaptive=fa),
            **verdict({p: [ff[p] > a for a in fa[p]] for p in both}),
            command=study.command("figures --only fig19"),
        )
    )
    return out


def _table(results: list[dict]) -> str:
    lines = []
    for r in results:
        word = r["verdict"].upper()
        if r["verdict"] == "depends":
            per = ", ".join(f"{c}: {v}" for c, v in r["per_condition"].items())
            word = f"DEPENDS: holds in {r['k']} of {r['n']} ({per})"
        lines += [
            f"[{word}] {r['id']}: {r['claim']}",
            f"    measured: {r['evidence']}",
            f"    command: {r['command']}",
        ]
    count = {w: sum(r["verdict"] == w for r in results) for w in ("holds", "depends")}
    lines.append(
        f"{count['holds']} of {len(results)} claims hold in every seed and variant tested, "
        f"{count['depends']} depend on them, {len(results) - sum(count.values())} hold in none."
    )
    return "\n".join(lines)


# the stages of `Study` that `check` reads
STAGES = ("controlled", "dynamic_gains", "table1_platforms", "table1_acting", "paths_acting")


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
