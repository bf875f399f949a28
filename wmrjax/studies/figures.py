"""Every figure of the paper's study (Figs. 7, 8, 11–19) from its config, by `wmrjax figures`.

Each entry names its configs, the stages of `study.Study` it draws, the plotting function of
`plots` and the paper's claim it illustrates; `write` saves `NAME.png` and a caption `NAME.md`
saying which config and command made it, what it shows, and which network seed each run it
draws is, with where that run ranks among the runs of seeds `study.SEEDS` (`seeds`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .. import io, plots
from ..progress import Bar
from .paper import PAPER_GAINS
from .result import Result
from .study import GAMMA_Y, MODEL_ERRORS, SEEDS, Study, rank, window_error


def _t1(st: Study) -> dict:
    t = st.table1
    return {"fixed gains": t["fixed"]["log"], "NN-adaptive": t["adaptive"]["log"]}


def _linear(st: Study) -> dict:
    return {f"γ_y = {g:g}": r["log"] for g, r in st.linear_gamma.items()}


def _fig07(st: Study):
    d = st.disturbance
    cfg = d["config"]
    return plots.fig07_disturbance(
        {"indirect NN-adaptive": d["indirect"]["log"], "dynamic-level NN": d["dynamic"]["log"]},
        cfg.disturbance.start,
        cfg.disturbance.end,
    )


def _fig08(st: Study):
    return plots.fig08_trajectories(
        {
            p: {
                "indirect NN-adaptive": r["indirect"]["log"],
                "dynamic-level NN": r["dynamic"]["log"],
            }
            for p, r in st.trajectories.items()
        }
    )


def _ranked(st: Study, label: str, shown: float, per_seed, what: str) -> str:
    """Where the run drawn (value `shown`) falls among the seeds' runs; a seed of `SEEDS` is
    ranked by its own vmapped run, which the run drawn equals up to rounding."""
    seed = st.cfg("table1").network.seed
    p = np.asarray(per_seed, float)
    if not len(p):
        return f"{label}: not among the seeds' variants"
    r = rank(p[SEEDS.index(seed)], p) if seed in SEEDS else rank(shown, p)
    return (
        f"{label}: rank {r} of {len(p)} by {what} ({shown:.4g}; over the seeds "
        f"median {np.median(p):.4g}, {p.min():.4g} … {p.max():.4g})"
    )


def _seeds_t1(st: Study) -> list:
    per = [r["metrics"]["mse"] for r in st.table1_seeds]
    return [_ranked(st, "NN-adaptive", st.table1["adaptive"]["metrics"]["mse"], per, "MSE")]


def _controlled(st: Study, k: str) -> dict:
    """The controlled runs over seeds that match the run a figure draws of controller k: the
    indirect one at the paper's gains, the dynamic-level NN at its own gains and with the
    nominal model error of its config ({} where that error is not one of the variants)."""
    if k == "indirect":
        return st.controlled[PAPER_GAINS, MODEL_ERRORS[0]][k]
    err = st.cfg("disturbance").dynamic_nn.model_error
    return st.controlled.get((st.dynamic_gains, err), {}).get(k, {})


DRAWN = (("indirect NN-adaptive", "indirect"), ("dynamic-level NN", "dynamic"))


def _seeds_fig07(st: Study) -> list:
    d = st.disturbance
    return [
        _ranked(
            st,
            name,
            window_error(d[k], d["config"])["rms"],
            [w["rms"] for w in _controlled(st, k).get("disturbance", [])],
            "window RMS e_tr",
        )
        for name, k in DRAWN
    ]


def _seeds_fig08(st: Study) -> list:
    return [
        _ranked(st, f"{p}, {name}", r[k]["metrics"]["mse"], _controlled(st, k).get(p, []), "MSE")
        for p, r in st.trajectories.items()
        for name, k in DRAWN
    ]


def _seeds_linear(st: Study, gammas=GAMMA_Y) -> list:
    per = st.linear_gamma_seeds
    return [
        _ranked(st, f"γ_y = {g:g}", st.linear_gamma[g]["metrics"]["mse"], per[g], "MSE")
        for g in gammas
    ]


# the stages of `Study` a figure reads (`stages`), for its progress bar's total
LINEAR_STAGES = ("linear_gamma", "linear_gamma_seeds")
T1_STAGES = ("table1", "table1_seeds")
FIGURES = {
    "fig07": dict(
        stages=("disturbance", "controlled"),
        seeds=_seeds_fig07,
        make=_fig07,
        configs="configs/disturbance.toml",
        shows="the trajectory error and path of the indirect NN-adaptive controller and of the "
        "dynamic-level NN controller (kinematic gains tuned on a linear reference) under a "
        "disturbance pulse (grey band); one run each, at different "
        "kinematic gains, as in the paper's figure ((1, 120, 3) for the indirect controller). "
        "`wmrjax claims` compares the two at the same gains over network seeds 0–4",
        claim="the dynamic-level NN structure rejects the disturbance much better (Sec. 4)",
    ),
    "fig08": dict(
        stages=("trajectories", "controlled"),
        seeds=_seeds_fig08,
        make=_fig08,
        configs="configs/table1.toml with the sinusoid, a 3 m square and a 1.5 m circle",
        shows="x–y paths of both controllers on the three references; one run each, at "
        "different kinematic gains, as in the paper's figure. `wmrjax claims` "
        "compares the two at the same gains over network seeds 0–4",
        claim="the indirect adaptive controller tracks every shape more precisely than the "
        "dynamic-level NN with gains tuned for a line (Sec. 4)",
    ),
    "fig11": dict(
        stages=LINEAR_STAGES,
        seeds=_seeds_linear,
        make=lambda st: plots.fig11_linear_tuning(_linear(st)),
        configs=f"configs/table1.toml on a linear reference (heading 0, 0.3 m/s), γ_y ∈ {GAMMA_Y}",
        shows="the path of the adaptive controller for several γ_y",
        claim="γ is chosen on a linear reference for fast, smooth response and small inputs",
    ),
    "fig12": dict(
        stages=LINEAR_STAGES,
        seeds=_seeds_linear,
        make=lambda st: plots.fig12_linear_velocities(_linear(st)),
        configs="as fig11",
        shows="the commanded u_c and ω_c of those runs",
        claim="the velocities show the control effort each γ asks for",
    ),
    "fig13": dict(
        stages=LINEAR_STAGES,
        seeds=lambda st: _seeds_linear(st, (20.0,)),
        make=lambda st: plots.fig13_linear_errors({"γ = (1, 20, 1)": st.linear_gamma[20.0]["log"]}),
        configs="as fig11, γ = (1, 20, 1)",
        shows="e_x, e_y, e_θ on the linear reference",
        claim="very good tracking on the linear reference",
    ),
    "fig14": dict(
        stages=T1_STAGES,
        seeds=_seeds_t1,
        make=lambda st: plots.fig14_sinusoid_paths(_t1(st)),
        configs="configs/table1.toml",
        shows="x–y paths of fixed gains (1, 120, 3) and NN-adaptive gains on the sinusoid",
        claim="the NN-adaptive controller tracks the sinusoid better",
    ),
    "fig15": dict(
        stages=T1_STAGES,
        seeds=_seeds_t1,
        make=lambda st: plots.fig15_sinusoid_errors(_t1(st)),
        configs="configs/table1.toml",
        shows="e_x, e_y, e_θ of both on the sinusoid",
        claim="x and y improve; θ has a longer transient (on the robot: odometry)",
    ),
    "fig16": dict(
        stages=T1_STAGES,
        seeds=_seeds_t1,
        make=lambda st: plots.fig16_sinusoid_velocities(_t1(st)),
        configs="configs/table1.toml",
        shows="the commanded u_c and ω_c of both",
        claim="adaptive: less u, more ω (Table 1)",
    ),
    "fig17": dict(
        stages=T1_STAGES,
        seeds=_seeds_t1,
        make=lambda st: plots.fig17_gains(_t1(st)),
        configs="configs/table1.toml",
        shows="K_x, K_y, K_θ over time",
        claim="the gains adapt online",
    ),
    "fig18": dict(
        stages=T1_STAGES,
        seeds=_seeds_t1,
        make=lambda st: plots.fig18_trajectory_error(_t1(st)),
        configs="configs/table1.toml",
        shows="e_tr (Eq. 63) of both",
        claim="a highly reduced trajectory error",
    ),
    "fig19": dict(
        stages=T1_STAGES,
        seeds=_seeds_t1,
        make=lambda st: plots.fig19_psd(_t1(st), 1.0 / st.table1["config"].sim.control_period),
        configs="configs/table1.toml",
        shows="Welch PSD of e_tr of both",
        claim="the fixed-gain error spectrum is flatter (more harmonics over a wide band)",
    ),
}


def _seed_caption(study: Study, ranked: list) -> str:
    seed = study.cfg("table1").network.seed
    return (
        f"Every run drawn is network seed {seed}; among the runs of seeds {SEEDS[0]}–{SEEDS[-1]} "
        "(1 = lowest) it ranks: " + "; ".join(ranked) + "."
    )


def write(names, out: Path, study: Study) -> list[Path]:
    out = Path(out)
    written = []
    for name in names:
        f = FIGURES[name]
        fig = f["make"](study)
        io.write_figure(out / f"{name}.png", fig)
        sets = "".join(f" --set {s}" for s in study.sets)
        io.write_text(
            out / f"{name}.md",
            (
                f"# {name}\n\nMade by `wmrjax figures --only {name}{sets}` from {f['configs']}.\n\n"
                f"Shows {f['shows']}.\n\n{_seed_caption(study, f['seeds'](study))}\n\n"
                f"The paper's claim: {f['claim']}. `wmrjax claims` says "
                "whether this simulation bears it out.\n"
            ),
        )
        written.append(out / f"{name}.png")
    return written


@dataclasses.dataclass(frozen=True, kw_only=True)
class FiguresResult(Result):
    """`wmrjax figures`' result: the figures it wrote into `workdir`, each with its caption
    (NAME.md)."""

    paths: list


def run(study: Study, workdir: Path, only=None, quiet: bool = True) -> FiguresResult:
    """`wmrjax figures`: every figure (or those named) with its caption, into workdir."""
    names = only or list(FIGURES)
    total = study.pieces(*(s for n in names for s in FIGURES[n]["stages"]))
    with Bar("figures", quiet, total=total) as study.bar:
        return FiguresResult(workdir=Path(workdir), paths=write(names, Path(workdir), study))


def report(res: FiguresResult) -> str:
    return "\n".join(f"wrote {p} and its caption" for p in res.paths)
