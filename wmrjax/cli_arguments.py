"""The command line's arguments: one function per command that adds its own to a parser
(`cli.COMMANDS` names it), and the flags several commands share."""

from __future__ import annotations

from pathlib import Path

from .config import SOURCES, shipped

SET_HELP = (
    "override one config key, TOML syntax, e.g. --set sim.duration=10 "
    "--set reference.kind=circle (repeatable)"
)


def out(text: str):
    """--out's value: a Path, or '' kept as it is, which `_prepare` refuses in one line."""
    return Path(text) if text.strip() else ""


def add_quiet(p):
    p.add_argument("--quiet", action="store_true", help="no progress bar (it goes to stderr)")


def add_set(p, help=SET_HELP):
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=help)


def add_plant(p):
    p.add_argument(
        "--plant", default=None, metavar="NAME",
        help="run the controller on an outside plant instead of the simulated platform: "
        "simulated, mujoco (pip install 'wmrjax[mujoco]') or module:Class (docs/PLANTS.md)",
    )  # fmt: skip


def add_platform(p):
    p.add_argument(
        "--platform", type=Path, default=None, metavar="FILE",
        help="a platform file (the platform.toml wmrjax identify writes, limits included) whose "
        "[platform] keys replace the config's, before --set",
    )  # fmt: skip


def add_figure(p, what="the figure"):
    p.add_argument("--figure", type=Path, default=None, help=f"also write {what} to this PNG")


def run(p):
    p.add_argument("config", help="TOML config file (see configs/)")
    p.add_argument(
        "--out", type=out, default=None, help="output folder (default: results/<config name>)"
    )
    add_set(p)
    p.add_argument("--no-figure", action="store_true", help="skip DIR/run.png")
    add_figure(p)
    p.add_argument(
        "--jacobians",
        action="store_true",
        help="also log the Jacobian of every source (" + ", ".join(SOURCES) + ") per period",
    )
    add_platform(p)
    add_plant(p)


def table1(p):
    p.add_argument(
        "config",
        nargs="?",
        default=str(shipped.path("table1.toml")),
        help="Table 1 protocol config (default: the shipped table1.toml; see `wmrjax configs`)",
    )
    p.add_argument("--out", type=out, default=None, help="output folder (default: results/table1)")
    add_set(p)
    p.add_argument("--no-study", action="store_true", help="skip the learning-rate study")
    add_platform(p)
    add_plant(p)


def transfer(p):
    p.add_argument(
        "config", nargs="?", default=str(shipped.path("table1.toml")),
        help="the protocol the gains are tuned on (default: the shipped table1.toml)",
    )  # fmt: skip
    p.add_argument("--out", type=out, default=None, help="output folder (default: "
                   "results/<config>-transfer)")  # fmt: skip
    add_set(p)
    p.add_argument("--quick", action="store_true", help="a short protocol, four conditions, "
                   "two η scales and two seeds, for the tests")  # fmt: skip
    add_platform(p)
    add_plant(p)


def jacobians(p):
    p.add_argument("config", help="TOML config file")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/<config name>-jacobians)",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=5,
        help="network seeds network.seed … +N−1, one vmapped run (default 5)",
    )
    add_set(p)
    add_platform(p)


def sweep(p):
    p.add_argument("config", help="sweep TOML file")
    add_set(p, SET_HELP + " of the base config, after [sweep] set; a static key such as "
             "network.inputs=command runs the same sweep under another variant")  # fmt: skip
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/<sweep name>); a folder holding another "
        "sweep is refused",
    )
    p.add_argument(
        "--distributed",
        action="store_true",
        help="call jax.distributed.initialize() first (one process per host, as "
        "launched by SLURM, Open MPI or with JAX's coordinator variables): the members "
        "are then sharded over every host's devices; process 0 writes the results",
    )
    p.add_argument(
        "--coordinator", default=None, metavar="ADDR", help="with --distributed, for a cluster "
        "JAX does not detect: the coordinator's host:port (all three of these, or none)"
    )  # fmt: skip
    p.add_argument("--num-processes", type=int, default=None, metavar="N", help="processes in all")
    p.add_argument("--process-id", type=int, default=None, metavar="I", help="this one, 0 … N−1")
    p.add_argument(
        "--timeout", type=int, default=60, metavar="S",
        help="with --distributed: seconds to wait for the coordinator and every peer (default 60)",
    )  # fmt: skip
    add_figure(p, "the heatmap/profile figure (a sweep with [sweep] heatmap or profile)")
    add_platform(p)


def calibrate(p):
    p.add_argument("config", help="calibration TOML file")
    p.add_argument(
        "--out", type=out, default=None, help="output folder (default: results/<file name>)"
    )
    add_figure(p, "the PI-against-η figure")


def figures(p):
    p.add_argument("--out", type=out, default=Path("figures"), help="output folder (figures/)")
    p.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="NAME",
        help="only this figure (repeatable): " + ", ".join(figure_names()),
    )
    add_set(p, "override a key in every config of the study, e.g. sim.duration=20")


def tune(p):
    p.add_argument("config", help="TOML config with a [tune] section (e.g. configs/tune.toml)")
    p.add_argument("--out", type=out, default=None, help="output folder (results/<name>-tune)")
    add_set(p)
    add_platform(p)


def robustness(p):
    p.add_argument(
        "config",
        nargs="?",
        default=str(shipped.path("robustness.toml")),
        help="robustness study file (default: the shipped robustness.toml)",
    )
    p.add_argument("--out", type=out, default=None, help="output folder (results/robustness)")
    p.add_argument("--samples", type=int, default=None, help="override the number of draws")
    add_platform(p)
    add_figure(p, "the MSE-distribution figure")


def claims(p):
    p.add_argument(
        "--out", type=out, default=Path("results/claims"), help="output folder (results/claims)"
    )
    add_set(p, "override a key in every config of the study")


def identify(p):
    p.add_argument("log", type=Path, help="CSV log (t,u_ref,w_ref,u,w[,x,y,theta]) or run folder")
    p.add_argument("--out", type=out, default=None, help="output folder (results/<log>-identify)")
    p.add_argument("--settings", type=Path, default=None, help="[identify] file "
                   "(default: the shipped identify.toml's values)")  # fmt: skip
    p.add_argument("--validate", type=Path, default=None, metavar="LOG2",
                   help="a second log, of another kind of signal (wmrjax excite --validation), "
                   "that the fitted model runs free over")  # fmt: skip


def excite(p):
    p.add_argument("--out", type=out, default=None, help="output folder (results/excite)")
    p.add_argument("--settings", type=Path, default=None, help="[excite] file "
                   "(default: the shipped identify.toml's values)")  # fmt: skip
    p.add_argument("--validation", action="store_true", help="also write DIR/validation.csv, "
                   "a sequence of another kind (large-signal blocks only, other levels), for "
                   "identify --validate")  # fmt: skip


def predict(p):
    p.add_argument(
        "config", nargs="?", default=str(shipped.path("table1_pioneer3dx.toml")),
        help="the protocol (default: the shipped table1_pioneer3dx.toml)",
    )  # fmt: skip
    p.add_argument("--plant", default="mujoco", metavar="NAME",
                   help="the plant: mujoco (default), simulated or module:Class")  # fmt: skip
    p.add_argument("--gains", action="append", default=[], metavar="K1,K2,K3",
                   help="more fixed gains to predict from, beside the config's and the "
                   "model-tuned ones (repeatable)")  # fmt: skip
    p.add_argument("--out", type=out, default=None, help="output folder (results/predict)")
    p.add_argument("--settings", type=Path, default=None, help="[excite] and [identify] file "
                   "(default: the shipped identify.toml's values)")  # fmt: skip
    p.add_argument(
        "--platform", type=Path, default=None, metavar="FILE",
        help="the model to predict with, in place of identifying one from the plant: a "
        "platform file (a platform.toml identified earlier, or your own) whose [platform] keys "
        "replace the config's, before --set",
    )  # fmt: skip
    add_set(p)


def report(p):
    p.add_argument("--out", type=out, default=Path("docs"), help="output folder (docs/)")
    p.add_argument("--quick", action="store_true", help="a short protocol, for the tests")
    p.add_argument(
        "--readme", type=Path, default=None, help="also rewrite the findings block of this file"
    )


def animate(p):
    p.add_argument("run_dir", type=Path, help="a run folder (wmrjax run … --out DIR)")
    p.add_argument("--out", type=out, default=None, help="GIF or MP4 (RUN_DIR/animation.gif)")
    p.add_argument("--fps", type=int, default=10, help="frames per second of the movie (10)")
    p.add_argument("--speed", type=float, default=1.0, help="playback × real time (1)")
    p.add_argument(
        "--window", type=float, default=4.0, help="metres of plane shown around the robot "
        "(4; 0: the whole path)"
    )  # fmt: skip


def compare(p):
    p.add_argument("run_dirs", type=Path, nargs="+", help="run folders; the first is the baseline")
    p.add_argument(
        "--out", type=out, default=Path("results/compare.png"), help="figure (results/compare.png)"
    )
    p.add_argument("--labels", nargs="+", default=None, help="one label per folder")


def configs(p):
    p.add_argument("--copy", type=out, default=None, metavar="DIR", help="copy them into DIR")


def none(p):
    pass


def figure_names():
    return ["fig07", "fig08"] + [f"fig{i}" for i in range(11, 20)]
