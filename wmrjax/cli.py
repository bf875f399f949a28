"""Command line: parse, validate, call the library, write results.  Nothing is written before
the config has been validated; bad input exits with status 2 and one line on stderr."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

from . import _setup, io, limits
from .config import ConfigError, config_markdown, load, parse_override, shipped

NOT_OK = 3  # exit status: the results are written and say status = diverged (a run) or
# stopped (tuning met a non-finite loss or gradient and kept the last finite step)

SET_HELP = (
    "override one config key, TOML syntax, e.g. --set sim.duration=10 "
    "--set reference.kind=circle (repeatable)"
)


def _out(text: str):
    """--out's value: a Path, or '' kept as it is, which `_prepare` refuses in one line."""
    return Path(text) if text.strip() else ""


def _add_quiet(p):
    p.add_argument("--quiet", action="store_true", help="no progress bar (it goes to stderr)")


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
        "--out", type=_out, default=None, help="output folder (default: results/<config name>)"
    )
    _add_set(r)
    r.add_argument("--no-figure", action="store_true", help="skip DIR/run.png")
    _add_figure(r)
    r.add_argument(
        "--jacobians",
        action="store_true",
        help="also log the Jacobian of every source (exact, nominal, analytic, nn) per period",
    )

    t = sub.add_parser(
        "table1",
        help="reproduce the paper's Table 1 (the main job)",
        description="Run the shipped table1.toml with fixed and NN-adaptive gains; print "
        "MSE, SMC_u, SMC_ω and their PI beside the paper's values and a study of "
        "the learning rate; write DIR/table1.json and DIR/table1.md.",
    )
    t.add_argument(
        "config",
        nargs="?",
        default=str(shipped.path("table1.toml")),
        help="Table 1 protocol config (default: the shipped table1.toml; see `wmrjax configs`)",
    )
    t.add_argument("--out", type=_out, default=None, help="output folder (default: results/table1)")
    _add_set(t)
    t.add_argument("--no-study", action="store_true", help="skip the learning-rate study")
    _add_quiet(t)

    j = sub.add_parser(
        "jacobians",
        help="compare the Jacobian sources (the exact one an oracle) along a run",
        description="Run a config while evaluating every Jacobian source at "
        "every period; report the relative Frobenius error of nominal, analytic and nn "
        "against exact (an oracle), the cosine between the gain gradients (Eq. 37) each gives "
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
    j.add_argument(
        "--seeds",
        type=int,
        default=5,
        help="network seeds network.seed … +N−1, one vmapped run (default 5)",
    )
    _add_set(j)

    w = sub.add_parser(
        "sweep",
        help="run a sweep of many variants in one compiled, vmapped call",
        description="Run a sweep config (configs/sweep_*.toml): every member in "
        "chunks of one jit(vmap(run)) sharded over the visible devices; each chunk "
        "is saved at once, so rerunning the same command resumes.  Writes "
        "DIR/manifest.json, DIR/chunks/, DIR/results.npz, DIR/results.csv, "
        "DIR/summary.json and DIR/sweep.png.  A sweep with [[variant]] tables runs once "
        "per variant into DIR/<variant>/ and writes DIR/comparison.md, their PI side by side "
        "(--figure PATH: one PATH-<variant> each).",
    )
    w.add_argument("config", help="sweep TOML file")
    _add_set(w, SET_HELP + " of the base config, after [sweep] set; a static key such as "
             "network.inputs=command runs the same sweep under another variant")  # fmt: skip
    w.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/<sweep name>); a folder holding another "
        "sweep is refused",
    )
    _add_quiet(w)
    w.add_argument(
        "--distributed",
        action="store_true",
        help="call jax.distributed.initialize() first (one process per host, as "
        "launched by SLURM, Open MPI or with JAX's coordinator variables): the members "
        "are then sharded over every host's devices; process 0 writes the results",
    )
    w.add_argument(
        "--coordinator", default=None, metavar="ADDR", help="with --distributed, for a cluster "
        "JAX does not detect: the coordinator's host:port (all three of these, or none)"
    )  # fmt: skip
    w.add_argument("--num-processes", type=int, default=None, metavar="N", help="processes in all")
    w.add_argument("--process-id", type=int, default=None, metavar="I", help="this one, 0 … N−1")
    w.add_argument(
        "--timeout", type=int, default=60, metavar="S",
        help="with --distributed: seconds to wait for the coordinator and every peer (default 60)",
    )  # fmt: skip
    _add_figure(w, "the heatmap/profile figure")

    c = sub.add_parser(
        "calibrate",
        help="recover the paper's unknown protocol from its fixed-gain row",
        description="Search the family of protocols a calibration file states "
        "(configs/calibrate.toml) for those that reproduce the paper's fixed-gain "
        "numbers (MSE, SMC_u, SMC_ω) within a tolerance: one sweep per (T_s, T) cell, "
        "then gradient refinement through the rollout, then the adaptive law on each "
        "protocol over network seeds.  Writes DIR/calibration.json, DIR/calibration.md "
        "and the sweeps under DIR/search/ and DIR/predict/ (rerunning resumes them).",
    )
    c.add_argument("config", help="calibration TOML file")
    c.add_argument(
        "--out", type=_out, default=None, help="output folder (default: results/<file name>)"
    )
    _add_quiet(c)
    _add_figure(c, "the PI-against-η figure")

    f = sub.add_parser(
        "figures",
        help="regenerate the paper's figures (7, 8, 11–19)",
        description="Regenerate every figure of the study from its config into "
        "DIR (default figures/), each with a caption NAME.md.",
    )
    f.add_argument("--out", type=_out, default=Path("figures"), help="output folder (figures/)")
    f.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="NAME",
        help="only this figure (repeatable): " + ", ".join(_figure_names()),
    )
    _add_set(f, "override a key in every config of the study, e.g. sim.duration=20")
    _add_quiet(f)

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
    u.add_argument("--out", type=_out, default=None, help="output folder (results/<name>-tune)")
    _add_quiet(u)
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
        default=str(shipped.path("robustness.toml")),
        help="robustness study file (default: the shipped robustness.toml)",
    )
    b.add_argument("--out", type=_out, default=None, help="output folder (results/robustness)")
    b.add_argument("--samples", type=int, default=None, help="override the number of draws")
    _add_quiet(b)
    _add_figure(b, "the MSE-distribution figure")

    c = sub.add_parser(
        "claims",
        help="check each testable claim of the paper",
        description="Run the study and print, for each claim of the paper this "
        "simulation can test, the measured evidence, the command that shows it and "
        "whether it holds; write DIR/claims.json.",
    )
    c.add_argument(
        "--out", type=_out, default=Path("results/claims"), help="output folder (results/claims)"
    )
    _add_set(c, "override a key in every config of the study")
    _add_quiet(c)

    d = sub.add_parser(
        "identify",
        help="fit the velocity-input model (θ1 … θ6) to a log of your robot",
        description="Fit θ1 … θ6 of the velocity-input model to a CSV log with columns "
        "t,u_ref,w_ref,u,w (or a run folder): linear least squares, then the simulated "
        "response; the last fifth held out.  Writes DIR/platform.toml, DIR/identify.json and "
        "DIR/identify.png.",
    )
    d.add_argument("log", type=Path, help="CSV log (t,u_ref,w_ref,u,w[,x,y,theta]) or run folder")
    d.add_argument("--out", type=_out, default=None, help="output folder (results/<log>-identify)")
    d.add_argument("--settings", type=Path, default=None, help="[identify] file "
                   "(default: the shipped identify.toml's values)")  # fmt: skip

    x = sub.add_parser(
        "excite",
        help="write a multisine command sequence to play on a robot and log, for identify",
        description="Write DIR/excitation.csv (t,u_ref,w_ref): multisines within the stated "
        "speed limits ([excite] of the settings file).",
    )
    x.add_argument("--out", type=_out, default=None, help="output folder (results/excite)")
    x.add_argument("--settings", type=Path, default=None, help="[excite] file "
                   "(default: the shipped identify.toml's values)")  # fmt: skip

    e = sub.add_parser(
        "report",
        help="run the studies and write the findings (docs/FINDINGS.md)",
        description="Run Table 1 with its η studies on both shipped platforms and the paper's "
        "claims; write DIR/FINDINGS.md (the five main findings, then one row per claim with "
        "its verdict, conditions, effect, n and command) and DIR/findings.json.",
    )
    e.add_argument("--out", type=_out, default=Path("docs"), help="output folder (docs/)")
    e.add_argument("--quick", action="store_true", help="a short protocol, for the tests")
    e.add_argument(
        "--readme", type=Path, default=None, help="also rewrite the findings block of this file"
    )
    _add_quiet(e)

    a = sub.add_parser(
        "animate",
        help="render a run folder as a GIF (or MP4): the robot to scale, its errors and gains",
        description="Animate a run folder written by `wmrjax run` (no re-simulation): the "
        "robot drawn to scale with its wheels, heading and centre of mass, the reference point "
        "and path and the robot's trace, beside e_tr(t), the commanded and measured u and ω "
        "and, when adaptive, the gains, each with a moving time cursor.",
    )
    a.add_argument("run_dir", type=Path, help="a run folder (wmrjax run … --out DIR)")
    a.add_argument("--out", type=_out, default=None, help="GIF or MP4 (RUN_DIR/animation.gif)")
    a.add_argument("--fps", type=int, default=10, help="frames per second of the movie (10)")
    a.add_argument("--speed", type=float, default=1.0, help="playback × real time (1)")
    a.add_argument(
        "--window", type=float, default=4.0, help="metres of plane shown around the robot "
        "(4; 0: the whole path)"
    )  # fmt: skip

    m = sub.add_parser(
        "compare",
        help="overlay run folders: paths, errors, velocities, gains and a metrics table",
        description="Overlay run folders written by `wmrjax run` on the same reference and "
        "horizon: x–y paths, e_tr(t), velocities and gains; print a metrics table with the PI "
        "of each run against the first, and write it beside the figure (PNG → .md).",
    )
    m.add_argument("run_dirs", type=Path, nargs="+", help="run folders; the first is the baseline")
    m.add_argument(
        "--out", type=_out, default=Path("results/compare.png"), help="figure (results/compare.png)"
    )
    m.add_argument("--labels", nargs="+", default=None, help="one label per folder")

    g = sub.add_parser(
        "configs",
        help="list the shipped configs, or copy them into a folder to edit",
        description="List the configs shipped with wmrjax (the repository's configs/, installed "
        "with the package), each with its first comment line; --copy DIR copies them all there.",
    )
    g.add_argument("--copy", type=Path, default=None, metavar="DIR", help="copy them into DIR")

    sub.add_parser(
        "keys",
        help="print every config key: default, meaning, where it lands (docs/CONFIG.md)",
        description="Print the config key registry as a markdown table: each key's default, "
        "meaning and the Problem field it lands in (traced: a sweep axis and tunable; static: "
        "it changes the program).",
    )
    return p


def _figure_names():
    return ["fig07", "fig08"] + [f"fig{i}" for i in range(11, 20)]


def _load(args):
    cfg = load(args.config, args.set)  # validated before anything is written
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

    return load_sweep(args.config, args.set)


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

    return load(args.config, samples=args.samples)


def _study(args):
    from .studies.study import Study

    for s in args.set:
        parse_override(s)
    st = Study(args.set)
    for name in ("table1", "disturbance"):  # validate the overrides before anything runs
        limits.check(st.cfg(name), recorded=3)
    return st


def _identify(args):
    from .studies.identify import load_identify, read_log

    settings = load_identify(args.settings or shipped.path("identify.toml"))
    return dict(log=read_log(args.log), settings=settings, source=str(args.log))


def _excite(args):
    from .studies.excite import load_excite

    return load_excite(args.settings or shipped.path("identify.toml"))


def _report(args):
    from .studies.report import check_readme

    check_readme(args.readme)
    return {}


def _only(args):
    bad = [n for n in args.only or () if n not in _figure_names()]
    if bad:
        names = ", ".join(_figure_names())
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


# command -> (study module, spec from args, default folder from args, options from args)
COMMANDS = {
    "run": (
        "run",
        _load,
        _stem,
        lambda a: dict(figure=not a.no_figure, extra_figure=a.figure, record_jacobians=a.jacobians),
    ),
    "table1": (
        "table1",
        _load,
        lambda a: "table1",
        lambda a: dict(study=not a.no_study, quiet=a.quiet),
    ),
    "jacobians": (
        "jacobians",
        _load,
        lambda a: _stem(a) + "-jacobians",
        lambda a: dict(seeds=a.seeds),
    ),
    "sweep": ("sweep", _sweep, _stem, lambda a: dict(quiet=a.quiet, figure=a.figure)),
    "figures": ("figures", _study, None, lambda a: dict(only=_only(a), quiet=a.quiet)),
    "claims": ("claims", _study, None, lambda a: dict(quiet=a.quiet)),
    "identify": (
        "identify",
        _identify,
        lambda a: (a.log.stem or "log") + "-identify",
        lambda a: {},
    ),
    "excite": ("excite", _excite, lambda a: "excite", lambda a: {}),
    "report": (
        "report",
        _report,
        None,
        lambda a: dict(quick=a.quick, quiet=a.quiet, readme=a.readme),
    ),
    "tune": ("tune", _load, lambda a: _stem(a) + "-tune", lambda a: dict(quiet=a.quiet)),
    "calibrate": ("calibrate", _calibrate, _stem, lambda a: dict(quiet=a.quiet, figure=a.figure)),
    "robustness": (
        "robustness",
        _robustness,
        lambda a: "robustness",
        lambda a: dict(quiet=a.quiet, figure=a.figure),
    ),
}


def _prepare_file(args):
    """animate and compare: run folders in, one file out: (module, spec, out, options), every
    check done before any drawing."""
    if args.out == "":
        raise ConfigError("--out '': expected a file name")
    if args.command == "animate":
        from .studies.animate import check, check_frames

        out = args.out if args.out is not None else args.run_dir / "animation.gif"
        check(out, args.fps, args.speed, args.window)
        run = io.read_run(args.run_dir)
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
    module, spec_of, folder, options = COMMANDS[args.command]
    if args.out == "":
        raise ConfigError("--out '': expected a folder name")
    opts = options(args)
    out = args.out if args.out is not None else Path("results") / folder(args)
    if args.command == "run":
        io.check_run_folder(out)
    else:
        io.check_folder(out)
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
    if args.command == "keys":
        print(config_markdown(), end="")
        return 0
    if args.command == "configs":
        return _configs(args)
    try:
        prepare = _prepare_file if args.command in ("animate", "compare") else _prepare
        module, spec, out, opts = prepare(args)
        study = importlib.import_module(f".studies.{module}", __package__)
        res = study.run(spec, out, **opts)
        print(study.report(res))
    except ConfigError as e:
        print(f"wmrjax: error: {e}", file=sys.stderr)
        return 2
    return NOT_OK if res.get("status") in ("diverged", "stopped") else 0


def entry() -> int:
    """The `wmrjax` script: `setup(cpu_tuning=True)` (WMRJAX_CPU_TUNING=0: without the tuning),
    then `main`."""
    tuned = os.environ.get("WMRJAX_CPU_TUNING", "1").strip().lower() not in ("0", "off", "false")
    try:
        _setup.setup(cpu_tuning=tuned)
    except ValueError as e:
        print(f"wmrjax: error: {e}", file=sys.stderr)
        return 2
    return main()


if __name__ == "__main__":
    sys.exit(entry())
