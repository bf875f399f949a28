"""Command line: parse, validate, call the library, write results.  Nothing is written before
the config has been validated; bad input exits with status 2 and one line on stderr."""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

from . import _setup, io, limits
from . import cli_arguments as A
from .config import ConfigError, config_markdown, load, parse_override, shipped

INTERRUPTED = 130  # exit status after Ctrl-C, as a shell reports SIGINT
NOT_OK = 3  # exit status: the results are written and say status = diverged (a run) or
# stopped (tuning met a non-finite loss or gradient and kept the last finite step)


def _load(args):
    cfg = load(args.config, args.set, args.platform)  # validated before anything is written
    if getattr(args, "plant", None):
        _check_plant(args, cfg)
    if args.command == "table1" and not cfg.adaptation.enabled:
        raise ConfigError(
            f"{cfg.source}: [adaptation] enabled: expected true for table1, which compares the "
            "config's adaptive run with its fixed-gain twin, got false"
        )
    if args.command == "tune":
        tc = cfg.tune
        n = max(1, len(tc.train_references)) * max(1, len(tc.initial_poses))
        limits.check(cfg, members=n, log=False, repeats=3 * tc.steps + 1)
        from .studies.tune import groups

        for _, refs, poses in groups(tc):  # each evaluated set is one logged, vmapped run
            limits.check(cfg, members=max(1, len(refs)) * max(1, len(poses)), repeats=2)
    else:
        if getattr(args, "seeds", 1) < 1:
            raise ConfigError(f"--seeds {args.seeds}: expected a positive integer")
        record = args.command == "jacobians" or getattr(args, "jacobians", False)
        limits.check(cfg, members=getattr(args, "seeds", 1), recorded=3 if record else 0)
    return cfg


def _check_plant(args, cfg) -> None:
    """An outside plant: importable, and a controller that needs no true model (`controller`)."""
    from .controller import Controller
    from .plant import load as load_plant

    if getattr(args, "jacobians", False):
        raise ConfigError("--jacobians: the exact Jacobian needs the true model (not with --plant)")
    load_plant(args.plant)
    Controller(cfg)


def _sweep(args):
    explicit = (args.coordinator, args.num_processes, args.process_id)
    if any(x is not None for x in explicit):
        if not args.distributed or any(x is None for x in explicit):
            raise ConfigError(
                "--coordinator, --num-processes, --process-id: expected all three, with "
                "--distributed (or none of them, for a cluster JAX detects itself)"
            )
        if args.num_processes < 1:
            raise ConfigError(f"--num-processes {args.num_processes}: expected a positive integer")
        if not 0 <= args.process_id < args.num_processes:
            raise ConfigError(
                f"--process-id {args.process_id}: expected 0 … {args.num_processes - 1} "
                f"for --num-processes {args.num_processes}"
            )
    if args.distributed:
        from .studies.sweep.engine import join

        join(args.coordinator, args.num_processes, args.process_id, args.timeout)
    from .studies.sweep import load_sweep

    sw = load_sweep(args.config, args.set, args.platform)
    if args.figure is not None and not (sw.heatmap or sw.profile):
        raise ConfigError(
            f"--figure {args.figure}: {args.config} draws no figure (expected a [sweep] heatmap "
            "or profile)"
        )
    return sw


def _calibrate(args):
    from .studies.calibrate import load

    cal = load(args.config)
    if args.figure is not None and len(cal.section.etas) < 2:
        raise ConfigError(
            f"--figure {args.figure}: the calibration figure plots the PI against η "
            f"(expected two or more values in {args.config} [calibrate] etas)"
        )
    return cal


def _robustness(args):
    from .studies.robustness import load

    return load(args.config, samples=args.samples, platform=args.platform)


def _study(args):
    from .studies.study import Study

    for s in args.set:
        parse_override(s)
    st = Study(args.set)
    for name in ("table1", "disturbance"):  # validate the overrides before anything runs
        limits.check(st.cfg(name), recorded=3)
    return st


def _identify(args):
    from .studies.identify import IdentifySpec, check_sizes, load_identify, read_log

    settings = load_identify(args.settings or shipped.path("identify.toml"))
    log = read_log(args.log)
    check_sizes(args.log, log, settings)
    if args.validate is None:
        return IdentifySpec(log, settings, str(args.log))
    other = read_log(args.validate)
    if abs(other["Ts"] - log["Ts"]) > 0.01 * log["Ts"]:
        raise ConfigError(
            f"{args.validate}: T_s = {other['Ts']:g} s (expected the fitted log's "
            f"{log['Ts']:g} s, within 1 %: a delay is counted in periods)"
        )
    return IdentifySpec(log, settings, str(args.log), other, str(args.validate))


def _excite(args):
    from .studies.excite import load_excite

    return load_excite(args.settings or shipped.path("identify.toml"))


def _predict(args):
    from .studies.identify_settings import load_settings
    from .studies.predict import PredictSpec
    from .studies.table1 import source_variant

    ex, idf = load_settings(args.settings or shipped.path("identify.toml"))
    cfg = load(args.config, args.set)
    _check_plant(args, cfg)
    for src in ("nn", "nominal", "analytic"):  # every source the study runs
        _check_plant(args, source_variant(cfg, src))
    limits.check(cfg, members=1, recorded=0)
    gains = []
    for text in args.gains:
        try:
            K = tuple(float(x) for x in text.split(","))
        except ValueError:
            K = ()
        if len(K) != len(cfg.controller.gains) or not all(0 < k < math.inf for k in K):
            raise ConfigError(f"--gains {text}: expected {len(cfg.controller.gains)} positive "
                              "numbers separated by commas, e.g. 1,30,3")  # fmt: skip
        gains.append(K)
    model = None if args.platform is None else load(args.config, args.set, args.platform)
    source = None if model is None else str(args.platform)
    return PredictSpec(cfg, args.plant, ex, idf, tuple(gains), model, source)


def _report(args):
    from .studies.report import ReportSpec, check_readme

    check_readme(args.readme)
    return ReportSpec(args.quick, args.readme)


def _only(args):
    bad = [n for n in args.only or () if n not in A.figure_names()]
    if bad:
        names = ", ".join(A.figure_names())
        raise ConfigError(f"--only {bad[0]}: unknown figure (expected one of: {names})")
    return args.only


def _stem(args) -> str:
    stem = Path(args.config).stem
    if stem in ("", ".", "..") or stem.startswith("."):
        raise ConfigError(
            f"{args.config}: its name gives no folder under results/ (got {stem!r}); "
            "name one with --out"
        )
    return stem


class Command(NamedTuple):
    """One command of the CLI: its help, its arguments, and how it runs.  `module` is its study
    (`wmrjax.studies.<module>`, with `run(spec, out, **options)` and `report(result)`); `spec`
    checks and reads its input from the arguments, `folder` names its default output folder
    (None: its --out has a default), `options` gives run's keyword arguments.  `writes`: a
    folder (checked before anything runs), a file (animate, compare) or nothing (`local`, a
    function of the arguments that returns the exit status)."""

    help: str
    description: str
    args: Callable
    module: str | None = None
    spec: Callable | None = None
    folder: Callable | None = None
    options: Callable = lambda a: {}
    writes: str = "folder"
    local: Callable | None = None
    files: tuple = ()  # the files it writes into its folder: no other command's folder has them


# every command, in the order `wmrjax -h` lists them
COMMANDS = {
    "run": Command(
        "run one config and write metrics, log and figure",
        "Run one experiment config; print its metrics and write "
        "DIR/metrics.json, DIR/log.npz, DIR/config.json and DIR/run.png.",
        A.run, "run", _load, _stem,
        lambda a: dict(figure=not a.no_figure, extra_figure=a.figure, record_jacobians=a.jacobians,
                       plant=a.plant),
        files=(*io.RUN_FILES, io.RUN_FIGURE),
    ),
    "table1": Command(
        "reproduce the paper's Table 1 (the main job)",
        "Run the shipped table1.toml with fixed and NN-adaptive gains; print "
        "MSE, SMC_u, SMC_ω and their PI beside the paper's values and a study of "
        "the learning rate; write DIR/table1.json and DIR/table1.md.",
        A.table1, "table1", _load, lambda a: "table1",
        lambda a: dict(study=not a.no_study, quiet=a.quiet, plant=a.plant),
        files=("table1.json", "table1.md"),
    ),
    "transfer": Command(
        "does adaptation beat the tuned fixed gains when things change?",
        "Tune the gains on the config's protocol, move them unchanged to other references, "
        "robot parameters, mid-run changes and torque limits, and run them there held fixed "
        "and as the start of adaptation (each Jacobian source, η × 1 … 10⁴, the network's "
        "seeds); write DIR/transfer.json, transfer.md and transfer.png.",
        A.transfer, "transfer", _load, lambda a: _stem(a) + "-transfer",
        lambda a: dict(quick=a.quick, quiet=a.quiet, plant=a.plant),
        files=("transfer.json", "transfer.md", "transfer.png"),
    ),
    "jacobians": Command(
        "compare the Jacobian sources (the exact one an oracle) along a run",
        "Run a config while evaluating every Jacobian source at "
        "every period; report the relative Frobenius error of each other source "
        "against exact (an oracle), the cosine between the gain gradients (Eq. 37) each gives "
        "and the share of periods with the same update sign per gain; write "
        "DIR/jacobians.json and DIR/jacobians.png.",
        A.jacobians, "jacobians", _load, lambda a: _stem(a) + "-jacobians",
        lambda a: dict(seeds=a.seeds),
        files=("jacobians.json", "jacobians.png"),
    ),
    "sweep": Command(
        "run a sweep of many variants in one compiled, vmapped call",
        "Run a sweep config (configs/sweep_*.toml): every member in "
        "chunks of one jit(vmap(run)) sharded over the visible devices; each chunk "
        "is saved at once, so rerunning the same command resumes.  Writes "
        "DIR/manifest.json, DIR/chunks/, DIR/results.npz, DIR/results.csv, "
        "DIR/summary.json and, with a [sweep] heatmap or profile, DIR/sweep.png.  A sweep "
        "with [[variant]] tables runs once "
        "per variant into DIR/<variant>/ and writes DIR/comparison.md, their PI side by side "
        "(--figure PATH: one PATH-<variant> each).",
        A.sweep, "sweep", _sweep, _stem, lambda a: dict(quiet=a.quiet, figure=a.figure),
        files=("manifest.json", "results.npz", "results.csv", "summary.json", "comparison.md"),
    ),
    "calibrate": Command(
        "recover the paper's unknown protocol from its fixed-gain row",
        "Search the family of protocols a calibration file states "
        "(configs/calibrate.toml) for those that reproduce the paper's fixed-gain "
        "numbers (MSE, SMC_u, SMC_ω) within a tolerance: one sweep per (T_s, T) cell, "
        "then gradient refinement through the rollout, then the adaptive law on each "
        "protocol over network seeds.  Writes DIR/calibration.json, DIR/calibration.md "
        "and the sweeps under DIR/search/ and DIR/predict/ (rerunning resumes them).",
        A.calibrate, "calibrate", _calibrate, _stem,
        lambda a: dict(quiet=a.quiet, figure=a.figure),
        files=("calibration.json", "calibration.md"),
    ),
    "figures": Command(
        "regenerate the paper's figures (7, 8, 11–19)",
        "Regenerate every figure of the study from its config into "
        "DIR (default figures/), each with a caption NAME.md.",
        A.figures, "figures", _study, None, lambda a: dict(only=_only(a), quiet=a.quiet),
    ),
    "tune": Command(
        "tune traced parameters by gradient through the whole loop",
        "Gradient descent (Adam) through the entire closed-loop scan "
        "on MSE plus optional weighted SMC_u, SMC_ω and smoothness, over the "
        "[tune] params of CONFIG, on its training references and initial poses; "
        "reports the held-out references too.  Writes DIR/tune.json, "
        "DIR/loss.png and a run with the tuned values in DIR/run/.",
        A.tune, "tune", _load, lambda a: _stem(a) + "-tune", lambda a: dict(quiet=a.quiet),
        files=("tune.json", "loss.png"),
    ),
    "robustness": Command(
        "every controller under robot and sensing uncertainty",
        "The robustness study of configs/robustness.toml: the paper's "
        "fixed gains, differentiably tuned fixed gains, adaptive (exact and NN "
        "Jacobians) and the dynamic-level NN controller, each on the same random "
        "draws of robot parameters, velocity noise, control delay and torque "
        "limit.  Writes DIR/robustness.md, robustness.json, robustness.csv and "
        "robustness.png.",
        A.robustness, "robustness", _robustness, lambda a: "robustness",
        lambda a: dict(quiet=a.quiet, figure=a.figure),
        files=("robustness.md", "robustness.json", "robustness.csv"),
    ),
    "claims": Command(
        "check each testable claim of the paper",
        "Run the study and print, for each claim of the paper this "
        "simulation can test, the measured evidence, the command that shows it and "
        "whether it holds; write DIR/claims.json.",
        A.claims, "claims", _study, None, lambda a: dict(quiet=a.quiet),
        files=("claims.json",),
    ),
    "identify": Command(
        "fit the velocity-input model (θ1 … θ6) to a log of your robot",
        "Fit θ1 … θ6 of the velocity-input model to a CSV log with columns "
        "t,u_ref,w_ref,u,w (or a run folder): linear least squares, then the simulated "
        "response; the last fifth held out.  Writes DIR/platform.toml, DIR/identify.json and "
        "DIR/identify.png.",
        A.identify, "identify", _identify, lambda a: (a.log.stem or "log") + "-identify",
        files=("platform.toml", "identify.json", "identify.png"),
    ),
    "excite": Command(
        "write a command sequence to play on a robot and log, for identify",
        "Write DIR/excitation.csv (t,u_ref,w_ref): multisines within the stated speed limits "
        "and large-signal blocks (steps, reversals, chirps) up to the command limits ([excite] "
        "of the settings file); --validation adds DIR/validation.csv, of another kind.",
        A.excite, "excite", _excite, lambda a: "excite", lambda a: dict(validation=a.validation),
        files=("excitation.csv", "validation.csv"),
    ),
    "predict": Command(
        "does the identified model predict the closed loop on a plant? (default: MuJoCo)",
        "Play wmrjax excite's sequence on the plant, identify its velocity-input model from "
        "the log, then run the protocol on the model and on the plant for fixed gains (the "
        "config's and the best for the model) and the adaptive law at η × 1 … 1000 for each "
        "source an outside plant allows; write DIR/predict.md, predict.json and identified.toml.",
        A.predict, "predict", _predict, lambda a: "predict", lambda a: dict(quiet=a.quiet),
        files=("predict.json", "predict.md", "identified.toml"),
    ),
    "report": Command(
        "run the studies and write the findings (docs/FINDINGS.md)",
        "Run Table 1 with its η studies on both shipped platforms and the paper's "
        "claims; write DIR/FINDINGS.md (the five main findings, then one row per claim with "
        "its verdict, conditions, effect, n and command) and DIR/findings.json.",
        A.report, "report", _report, None,
        lambda a: dict(quiet=a.quiet),
        files=("FINDINGS.md", "findings.json", "transfer_table1.png",
               "transfer_table1_pioneer3dx.png", "pi_eta_table1.png",
               "pi_eta_table1_pioneer3dx.png", "transfer_mujoco.png", "gains_table1.png",
               "gains_table1_pioneer3dx.png"),  # fmt: skip
    ),
    "animate": Command(
        "render a run folder as a GIF (or MP4): the robot to scale, its errors and gains",
        "Animate a run folder written by `wmrjax run` (no re-simulation): the "
        "robot drawn to scale with its wheels, heading and centre of mass, the reference point "
        "and path and the robot's trace, beside e_tr(t), the commanded and measured u and ω "
        "and, when adaptive, the gains, each with a moving time cursor.",
        A.animate, writes="file",
    ),
    "compare": Command(
        "overlay run folders: paths, errors, velocities, gains and a metrics table",
        "Overlay run folders written by `wmrjax run` on the same reference and "
        "horizon: x–y paths, e_tr(t), velocities and gains; print a metrics table with the PI "
        "of each run against the first, and write it beside the figure (PNG → .md).",
        A.compare, writes="file",
    ),
    "configs": Command(
        "list the shipped configs, or copy them into a folder to edit",
        "List the configs shipped with wmrjax (the repository's configs/, installed "
        "with the package), each with its first comment line; --copy DIR copies them all there.",
        A.configs, writes="nothing", local=lambda a: _configs(a),
    ),
    "keys": Command(
        "print every config key: default, meaning, where it lands (docs/CONFIG.md)",
        "Print the config key registry as a markdown table: each key's default, "
        "meaning and the Problem field it lands in (traced: a sweep axis and tunable; static: "
        "it changes the program).",
        A.none, writes="nothing", local=lambda a: _keys(a),
    ),
}  # fmt: skip


def _parser() -> argparse.ArgumentParser:
    """The parser of every command in `COMMANDS`, each with the common flags (`--quiet`)."""
    p = argparse.ArgumentParser(
        prog="wmrjax",
        description="Trajectory tracking of a nonholonomic wheeled mobile robot: backstepping with "
        "NN-based online gain adaptation (Mohareri, Dhaouadi & Rad 2012), in JAX.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, cmd in COMMANDS.items():
        c = sub.add_parser(name, help=cmd.help, description=cmd.description)
        cmd.args(c)
        A.add_quiet(c)
    return p


def _owners() -> dict:
    """{file name: the command that writes it into its folder}, from `COMMANDS`."""
    return {f: name for name, cmd in COMMANDS.items() for f in cmd.files}


def _keys(args) -> int:
    print(config_markdown(), end="")
    return 0


def _prepare_file(args):
    """animate and compare: run folders in, one file out: (module, spec, out, options), every
    check done before any drawing."""
    if args.out == "":
        raise ConfigError("--out '': expected a file name")
    if args.command == "animate":
        from .studies.animate import check, check_frames
        from .studies.run import RunResult

        out = args.out if args.out is not None else args.run_dir / "animation.gif"
        check(out, args.fps, args.speed, args.window)
        run = RunResult.read(args.run_dir)
        check_frames(run, args.fps, args.speed)
        opts = dict(fps=args.fps, speed=args.speed, window=args.window)
        return "animate", run, out, opts
    from .studies.compare import load

    io.check_figure(args.out, "--out", ("png", "pdf", "svg"))
    io.check_figure(Path(args.out).with_suffix(".md"), "--out (its table)", ("md",))
    return "compare", load(args.run_dirs, args.labels), args.out, {}


def _prepare(args):
    """Every other command: (module, spec, out folder, options), every check done before any
    computation or file."""
    cmd = COMMANDS[args.command]
    module, spec_of, folder, options = cmd.module, cmd.spec, cmd.folder, cmd.options
    if args.out == "":
        raise ConfigError("--out '': expected a folder name")
    opts = options(args)
    out = args.out if args.out is not None else Path("results") / folder(args)
    if args.command == "run":
        io.check_run_folder(out)
    else:
        io.check_folder(out)
    io.check_owner(out, args.command, _owners())
    if getattr(args, "figure", None) is not None:
        io.check_figure(args.figure)
    return module, spec_of(args), out, opts


def _configs(args) -> int:
    """`wmrjax configs [--copy DIR]`."""
    if args.copy is None:
        for name in shipped.names():
            first = shipped.path(name).read_text(encoding="utf-8").splitlines()[:1]
            about = first[0].lstrip("# ").strip() if first and first[0].startswith("#") else ""
            print(f"{name:<46} {about}")
        print(f"in {shipped.folder()}/; wmrjax configs --copy DIR copies them to edit")
        return 0
    try:
        if args.copy == "":
            raise ConfigError("--copy '': expected a folder name")
        io.check_folder(args.copy, "--copy")
        copied = shipped.copy(args.copy)
    except ConfigError as e:
        print(f"wmrjax: error: {e}", file=sys.stderr)
        return 2
    print(f"copied {len(copied)} configs into {args.copy}/: e.g. wmrjax table1 "
          f"{args.copy / 'table1.toml'}")  # fmt: skip
    return 0


def main(argv=None) -> int:
    """Run one command; the exit status.  A process that has not called `wmrjax.setup()` gets
    its default (float64 and the compilation cache); the `wmrjax` script sets up first, with
    the CPU tuning (`entry`)."""
    args = _parser().parse_args(argv)
    if not _setup.state:
        try:
            _setup.setup()
        except ValueError as e:
            print(f"wmrjax: error: {e}", file=sys.stderr)
            return 2
    cmd = COMMANDS[args.command]
    if cmd.local is not None:
        return cmd.local(args)
    try:
        prepare = _prepare_file if cmd.writes == "file" else _prepare
        module, spec, out, opts = prepare(args)
        study = importlib.import_module(f".studies.{module}", __package__)
        res = study.run(spec, out, **opts)
        print(study.report(res))
    except ConfigError as e:
        print(f"wmrjax: error: {e}", file=sys.stderr)
        return 2
    return NOT_OK if res.failed else 0


def entry() -> int:
    """The `wmrjax` script: `setup(cpu_tuning=True)` (WMRJAX_CPU_TUNING=0: without the tuning),
    then `main`."""
    tuned = os.environ.get("WMRJAX_CPU_TUNING", "1").strip().lower() not in ("0", "off", "false")
    try:
        _setup.setup(cpu_tuning=tuned)
    except ValueError as e:
        print(f"wmrjax: error: {e}", file=sys.stderr)
        return 2
    try:
        return main()
    except KeyboardInterrupt:  # every file is written whole (a temporary, then a rename)
        print("wmrjax: interrupted; every file written so far is whole", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(entry())
