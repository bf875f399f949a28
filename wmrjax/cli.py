"""Command line: parse, validate, call the library, write results.  Nothing is written before
the config has been validated; bad input exits with status 2 and one line on stderr."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .config import ConfigError

SET_HELP = ("override one config key, TOML syntax, e.g. --set sim.duration=10 "
            "--set reference.kind=circle (repeatable)")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="wmrjax",
        description="Trajectory tracking of a nonholonomic wheeled mobile robot: backstepping with "
        "NN-based online gain adaptation (Mohareri, Dhaouadi & Rad 2012), in JAX.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="run one config and write metrics, log and figure",
                       description="Run one experiment config; print its metrics and write "
                       "DIR/metrics.json, DIR/log.npz, DIR/config.json and DIR/run.png.")
    r.add_argument("config", help="TOML config file (see configs/)")
    r.add_argument("--out", type=Path, default=None,
                   help="output folder (default: results/<config name>)")
    r.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help=SET_HELP)
    r.add_argument("--no-figure", action="store_true", help="skip DIR/run.png")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"run": cmd_run}[args.command](args)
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
    result = experiment.run_and_write(cfg, out, figure=not args.no_figure)
    print(experiment.metrics_table(result["metrics"], cfg))
    print(f"wrote {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
