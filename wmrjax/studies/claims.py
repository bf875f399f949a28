"""The paper's claims that this simulation can test, each with its measured evidence and a
verdict (`wmrjax claims`).  A claim that does not hold is reported as such, never tuned away."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import metrics
from .study import Study, window_error
from .table1 import PAPER_TABLE1


def _flatness(x: np.ndarray, fs: float) -> float:
    """Spectral flatness (geometric over arithmetic mean of the PSD, DC left out): 1 = white."""
    _, P = metrics.welch(x, fs)
    P = P[1:]
    return float(np.exp(np.mean(np.log(P))) / np.mean(P))


def check(study: Study) -> list[dict]:
    out = []
    d = study.disturbance
    wi, wd = (window_error(d[k], d["config"]) for k in ("indirect", "dynamic"))
    out.append(
        dict(
            id="fig07",
            claim="The dynamic-level NN controller rejects a disturbance better than the "
            "indirect adaptive controller (Fig. 7).",
            evidence=f"RMS e_tr from the pulse's start to 2 s after its end: dynamic-level NN "
            f"{wd['rms']:.4g} m, indirect {wi['rms']:.4g} m "
            f"(max {wd['max']:.4g} vs {wi['max']:.4g} m)",
            values=dict(dynamic=wd, indirect=wi),
            holds=wd["rms"] < wi["rms"],
            command=study.command("figures --only fig07"),
        )
    )

    rows, holds = {}, True
    for path, r in study.trajectories.items():
        mi, md = r["indirect"]["metrics"]["mse"], r["dynamic"]["metrics"]["mse"]
        rows[path] = dict(indirect=mi, dynamic=md)
        holds &= mi < md
    ev = "; ".join(
        f"{p}: indirect {v['indirect']:.4g}, dynamic {v['dynamic']:.4g}" for p, v in rows.items()
    )
    out.append(
        dict(
            id="fig08",
            claim="The indirect adaptive controller tracks the sinusoid, the square and "
            "the circle more precisely than the dynamic-level NN with gains tuned for a line "
            "(Fig. 8).",
            evidence=f"MSE [m²] ({ev}); dynamic-level gains from the linear grid: "
            f"{study.dynamic_gains}",
            values=rows,
            holds=bool(holds),
            command=study.command("figures --only fig08"),
        )
    )

    t = study.table1
    mf, ma = t["fixed"]["metrics"], t["adaptive"]["metrics"]
    pi = {k: metrics.PI(mf[k], ma[k]) for k in ("mse", "smc_u", "smc_w")}
    out.append(
        dict(
            id="table1-mse",
            claim="Adaptive gains cut the MSE against fixed gains tuned for the "
            "sinusoid (Table 1).",
            evidence=f"MSE fixed {mf['mse']:.4g}, adaptive {ma['mse']:.4g} m²: "
            f"PI {pi['mse']:.2f} %",
            values=pi,
            holds=pi["mse"] > 0,
            command=study.command("table1"),
        )
    )
    paper_pi = PAPER_TABLE1["mse"][2]
    out.append(
        dict(
            id="table1-mse-size",
            claim=f"... by about as much as the paper's {paper_pi} % (within a "
            "factor of two) with the paper's learning rates.",
            evidence=f"PI {pi['mse']:.2f} % against the paper's {paper_pi} %",
            values=pi,
            holds=paper_pi / 2 <= pi["mse"] <= paper_pi * 2,
            command=study.command("table1"),
        )
    )
    out.append(
        dict(
            id="table1-smc",
            claim="Adaptive gains lower SMC_u and raise SMC_ω (Table 1: PI 8.64 % and −6.28 %).",
            evidence=f"PI SMC_u {pi['smc_u']:.2f} %, PI SMC_ω {pi['smc_w']:.2f} %",
            values=pi,
            holds=pi["smc_u"] > 0 and pi["smc_w"] < 0,
            command=study.command("table1"),
        )
    )

    fs = 1.0 / t["config"].sim.control_period
    ff, fa = (_flatness(metrics.e_tr(t[k]["log"]), fs) for k in ("fixed", "adaptive"))
    out.append(
        dict(
            id="fig19",
            claim="The fixed-gain trajectory error has the flatter spectrum (Fig. 19).",
            evidence=f"spectral flatness of the e_tr PSD: fixed {ff:.3g}, adaptive {fa:.3g}",
            values=dict(fixed=ff, adaptive=fa),
            holds=ff > fa,
            command=study.command("figures --only fig19"),
        )
    )
    return out


def _table(results: list[dict]) -> str:
    lines = []
    for r in results:
        verdict = "HOLDS" if r["holds"] else "DOES NOT HOLD"
        lines += [
            f"[{verdict}] {r['id']}: {r['claim']}",
            f"    measured: {r['evidence']}",
            f"    command: {r['command']}",
        ]
    n = sum(r["holds"] for r in results)
    lines.append(f"{n} of {len(results)} claims hold in this simulation.")
    return "\n".join(lines)


def run(study: Study, workdir: Path) -> dict:
    """`wmrjax claims`: every testable claim with its evidence and verdict; DIR/claims.json."""
    from .. import io

    res = check(study)
    io.write_json(
        Path(workdir) / "claims.json",
        dict(claims=res, sets=list(study.sets), provenance=io.provenance()),
    )
    return dict(claims=res, workdir=Path(workdir))


def report(res: dict) -> str:
    return _table(res["claims"]) + f"\nwrote {res['workdir']}/claims.json"
