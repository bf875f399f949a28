"""Command line: parse, validate, call the library, write results.  Nothing is written before
the config has been validated; bad input exits with status 2 and one line on stderr."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .config import ConfigError

SET_HELP = (
    "override one config key, TOML syntax, e.g. --set sim.duration=10 "
    "--set reference.kind=circle (repeatable)"
)


def _add_set(p, help=SET_HELP):
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=help)


def _add_figure(p, what="the figure"):
    p.add_argument("--figure", type=Path, default=None, help=f"also write {what} to this PNG")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="wmrjax",
        description="Trajectory tracking of a nonholonomic wheeled mobile robot: backstepping with "
        "NN-based online gain adaptation (Mohareri, Dhaouadi & Rad 2012), in JAX.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "run",
        help="run one config and write metrics, log and figure",
        description="Run one experiment config; print its metrics and write "
        "DIR/metrics.json, DIR/log.npz, DIR/config.json and DIR/run.png.",
    )
    r.add_argument("config", help="TOML config file (see configs/)")
    r.add_argument(
        "--out", type=Path, default=None, help="output folder (default: results/<config name>)"
    )
    _add_set(r)
    r.add_argument("--no-figure", action="store_true", help="skip DIR/run.png")
    _add_figure(r)
    r.add_argument(
        "--jacobians",
        action="store_true",
        help="also log the Jacobian of every source (exact, analytic, nn) per period",
    )

    t = sub.add_parser(
        "table1",
        help="reproduce the paper's Table 1 (the main job)",
        description="Run configs/table1.toml with fixed and NN-adaptive gains; print "
        "MSE, SMC_u, SMC_ω and their PI beside the paper's values and a study of "
        "the learning rate; write DIR/table1.json and DIR/table1.md.",
    )
    t.add_argument(
        "config",
        nargs="?",
        default="configs/table1.toml",
        help="Table 1 protocol config (default: configs/table1.toml)",
    )
    t.add_argument("--out", type=Path, default=None, help="output folder (default: results/table1)")
    _add_set(t)
    t.add_argument("--no-study", action="store_true", help="skip the learning-rate study")

    j = sub.add_parser(
        "jacobians",
        help="compare the exact, analytic and NN Jacobians along a run",
        description="Run a config while evaluating all three Jacobian sources at "
        "every period; report the relative Frobenius error of analytic and nn "
        "against exact, the cosine between the gain gradients (Eq. 37) each gives "
        "and the share of periods with the same update sign per gain; write "
        "DIR/jacobians.json and DIR/jacobians.png.",
    )
    j.add_argument("config", help="TOML config file")
    j.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/<config name>-jacobians)",
    )
    _add_set(j)

    w = sub.add_parser(
        "sweep",
        help="run a sweep of many variants in one compiled, vmapped call",
        description="Run a sweep config (configs/sweep_*.toml): every member in "
        "chunks of one jit(vmap(run)) sharded over the visible devices; each chunk "
        "is saved at once, so rerunning the same command resumes.  Writes "
        "DIR/manifest.json, DIR/chunks/, DIR/results.npz, DIR/results.csv, "
        "DIR/summary.json and DIR/sweep.png.",
    )
    w.add_argument("config", help="sweep TOML file")
    w.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/<sweep name>); a folder holding another "
        "sweep is refused",
    )
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.add_argument(
        "--distributed",
        action="store_true",
        help="call jax.distributed.initialize() first (one process per host, as "
        "launched by SLURM, Open MPI or with JAX's coordinator variables): the members "
        "are then sharded over every host's devices; process 0 writes the results",
    )
    _add_figure(w, "the heatmap/profile figure")

    f = sub.add_parser(
        "figures",
        help="regenerate the paper's figures (7, 8, 11–19)",
        description="Regenerate every figure of the study from its config into "
        "DIR (default figures/), each with a caption NAME.md.",
    )
    f.add_argument("--out", type=Path, default=Path("figures"), help="output folder (figures/)")
    f.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="NAME",
        help="only this figure (repeatable): " + ", ".join(_figure_names()),
    )
    _add_set(f, "override a key in every config of the study, e.g. sim.duration=20")

    u = sub.add_parser(
        "tune",
        help="tune traced parameters by gradient through the whole loop",
        description="Gradient descent (Adam) through the entire closed-loop scan "
        "on MSE plus optional weighted SMC_u, SMC_ω and smoothness, over the "
        "[tune] params of CONFIG, on its training references and initial poses; "
        "reports the held-out references too.  Writes DIR/tune.json, "
        "DIR/loss.png and a run with the tuned values in DIR/run/.",
    )
    u.add_argument("config", help="TOML config with a [tune] section (e.g. configs/tune.toml)")
    u.add_argument("--out", type=Path, default=None, help="output folder (results/<name>-tune)")
    _add_set(u)

    b = sub.add_parser(
        "robustness",
        help="every controller under robot and sensing uncertainty",
        description="The robustness study of configs/robustness.toml: the paper's "
        "fixed gains, differentiably tuned fixed gains, adaptive (exact and NN "
        "Jacobians) and the dynamic-level NN controller, each on the same random "
        "draws of robot parameters, velocity noise, control delay and torque "
        "limit.  Writes DIR/robustness.md, robustness.json, robustness.csv and "
        "robustness.png.",
    )
    b.add_argument(
        "config",
        nargs="?",
        default="configs/robustness.toml",
        help="robustness study file (default: configs/robustness.toml)",
    )
    b.add_argument("--out", type=Path, default=None, help="output folder (results/robustness)")
    b.add_argument("--samples", type=int, default=None, help="override the number of draws")
    b.add_argument("--quiet", action="store_true", help="no progress bars")
    _add_figure(b, "the MSE-distribution figure")

    c = sub.add_parser(
        "claims",
        help="check each testable claim of the paper",
        description="Run the study and print, for each claim of the paper this "
        "simulation can test, the measured evidence, the command that shows it and "
        "whether it holds; write DIR/claims.json.",
    )
    c.add_argument(
        "--out", type=Path, default=Path("results/claims"), help="output folder (results/claims)"
    )
    _add_set(c, "override a key in every config of the study")

    sub.add_parser(
        "keys",
        help="print every config key: default, meaning, where it lands (the README's table)",
        description="Print the config key registry as a markdown table: each key's default, "
        "meaning and the Problem field it lands in (traced: a sweep axis and tunable; static: "
        "it changes the program).",
    )
    return p


def _figure_names():
    return ["fig07", "fig08"] + [f"fig{i}" for i in range(11, 20)]


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from ._setup import setup

    setup()
    try:
        return {
            "run": cmd_run,
            "table1": cmd_table1,
            "jacobians": cmd_jacobians,
            "sweep": cmd_sweep,
            "figures": cmd_figures,
            "claims": cmd_claims,
            "tune": cmd_tune,
            "robustness": cmd_robustness,
            "keys": cmd_keys,
        }[args.command](args)
    except ConfigError as e:
        print(f"wmrjax: error: {e}", file=sys.stderr)
        return 2


def _out_dir(args, default_name: str) -> Path:
    return args.out if args.out is not None else Path("results") / default_name


def cmd_run(args) -> int:
    from .config import load

    cfg = load(args.config, args.set)  # validate before anything is written
    from . import experiment

    out = _out_dir(args, Path(args.config).stem)
    result = experiment.run_and_write(
        cfg, out, figure=not args.no_figure, record_jacobians=args.jacobians
    )
    if args.figure:
        from . import io, plots

        io.write_figure(args.figure, plots.run_figure(result["log"], Path(cfg.source).name))
    print(experiment.metrics_table(result["metrics"], cfg))
    print(f"wrote {out}/")
    return 0


def cmd_table1(args) -> int:
    from .config import load

    cfg = load(args.config, args.set)
    from . import io, paper

    out = _out_dir(args, "table1")
    res = paper.table1(cfg, study=not args.no_study)
    md = paper.markdown(res)
    logs = res.pop("logs")
    io.write_json(out / "table1.json", dict(res, provenance=io.provenance()))
    io.write_text(out / "table1.md", md)
    io.write_npz(
        out / "logs.npz", {f"{run}_{k}": v for run, log in logs.items() for k, v in log.items()}
    )
    print(md)
    print(f"wrote {out}/table1.json, table1.md, logs.npz")
    return 0


def cmd_jacobians(args) -> int:
    from .config import load

    cfg = load(args.config, args.set)
    from . import experiment, io, jacobians, plots

    out = _out_dir(args, Path(args.config).stem + "-jacobians")
    log = experiment.simulate(cfg, record_jacobians=True)["log"]
    stats = jacobians.compare(log, cfg.adaptation.gamma)
    io.write_json(
        out / "jacobians.json", dict(config=cfg.source, stats=stats, provenance=io.provenance())
    )
    io.write_figure(out / "jacobians.png", plots.jacobian_figure(log))
    print(f"{cfg.source}: Jacobian sources against exact over {cfg.N} periods")
    print(
        f"  {'':<10} {'rel. Frobenius error':>22} {'gradient cosine':>16} "
        f"{'same sign K_x, K_y, K_θ':>26}"
    )
    for name, s in stats.items():
        sh = ", ".join(f"{v:.0%}" for v in s["same_sign_share"].values())
        print(
            f"  {name:<10} {s['rel_frobenius_median']:>13.3g} (median) "
            f"{s['gradient_cosine_median']:>9.3f} (med.) {sh:>26}"
        )
    print(f"wrote {out}/jacobians.json, jacobians.png")
    return 0


def cmd_sweep(args) -> int:
    if args.distributed:
        import jax

        jax.distributed.initialize()
    from . import sweep

    sw = sweep.load_sweep(args.config)
    from . import io, plots

    out = _out_dir(args, Path(args.config).stem)
    table = sweep.run_sweep(sw, out, quiet=args.quiet)
    if sw.heatmap or sw.profile:
        for path in [out / "sweep.png"] + ([args.figure] if args.figure else []):
            io.write_figure(
                path, plots.sweep_figure(table, sw.heatmap, sw.profile, Path(sw.source).name)
            )
    n = len(table["member"])
    ok = table["status"] == "ok"
    best = int(np.argmin(np.where(ok, table["mse"], np.inf))) if ok.any() else None
    print(
        f"{sw.source}: {n} members, {int(ok.sum())} ok, {n - int(ok.sum())} diverged, "
        f"{table['seconds']:.1f} s"
    )
    if best is not None:
        vals = ", ".join(
            f"{k}={table[k][best]}"
            for k in table
            if k not in ("member", "status", "seconds", *sweep.METRICS)
            and not k.startswith("final_")
        )
        print(f"  best MSE {table['mse'][best]:.6g} m² at {vals}")
    print(f"wrote {out}/")
    return 0


def _study(args):
    from .config import parse_override
    from .study import Study

    for s in args.set:
        parse_override(s)
    st = Study(args.set)
    st.cfg("table1")  # validate the overrides before anything runs
    st.cfg("disturbance")
    return st


def cmd_figures(args) -> int:
    from .config import ConfigError as CE

    names = args.only or _figure_names()
    bad = [n for n in names if n not in _figure_names()]
    if bad:
        raise CE(f"--only {bad[0]}: unknown figure (expected one of: {', '.join(_figure_names())})")
    st = _study(args)
    from . import figures

    for path in figures.write(names, args.out, st):
        print(f"wrote {path} and its caption")
    return 0


def cmd_claims(args) -> int:
    st = _study(args)
    from . import claims, io

    res = claims.check(st)
    print(claims.report(res))
    io.write_json(
        args.out / "claims.json", dict(claims=res, sets=list(args.set), provenance=io.provenance())
    )
    print(f"wrote {args.out}/claims.json")
    return 0


def cmd_tune(args) -> int:
    from .config import load

    cfg = load(args.config, args.set)
    from . import experiment, io, plots, tune

    tune.initial_theta(cfg, cfg.tune.params)  # refuse non-positive starting values early
    out = _out_dir(args, Path(args.config).stem + "-tune")
    print(f"{cfg.source}: tuning {', '.join(cfg.tune.params)} for {cfg.tune.steps} steps")
    res = tune.tune(cfg, log_every=max(1, cfg.tune.steps // 10))
    io.write_json(out / "tune.json", dict(res, config=cfg.source, provenance=io.provenance()))
    io.write_figure(out / "loss.png", plots.loss_curve(res["history"]))
    experiment.run_and_write(tune.tuned_config(cfg, res["tuned"]), out / "run")
    h = res["history"]
    print(
        f"  training loss {h[0]['loss']:.6g} -> {h[-1]['loss']:.6g} "
        f"({res['train_members']} members)"
    )
    for k in res["params"]:
        print(f"  {k}: {res['initial'][k]} -> {[round(v, 6) for v in res['tuned'][k]]}")
    if "held_out" in res:
        ho = res["held_out"]
        print(
            f"  held-out {', '.join(ho['references'])}: MSE {ho['initial']['mse']:.6g} -> "
            f"{ho['tuned']['mse']:.6g}"
        )
    print(f"wrote {out}/tune.json, loss.png, run/")
    return 0


def cmd_robustness(args) -> int:
    from . import robustness

    study = robustness.load(args.config, samples=args.samples)
    from . import io

    out = _out_dir(args, "robustness")
    res = robustness.run_study(study, out, quiet=args.quiet, figure=args.figure)
    print(res["markdown"])
    io.write_text(out / "robustness.md", res["markdown"])
    print(f"wrote {out}/robustness.md, robustness.json, robustness.csv, robustness.png")
    return 0


def cmd_keys(args) -> int:
    from .config import keys_markdown

    print(keys_markdown(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
