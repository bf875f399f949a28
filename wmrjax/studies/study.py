"""The paper's simulation study (Sec. 4) and experiment (Sec. 5) as runs of configs: every
figure and every claim check takes its data from here.

- Table 1 protocol (`configs/table1.toml`): fixed gains against NN-adaptive, on the sinusoid.
- Gain tuning on a linear reference (Figs. 11–13): the adaptive run for several γ_y.
- Dynamic-level NN controller (Fig. 5): its kinematic gains tuned once, by a grid search on the
  linear reference, then held fixed for every other path, as the paper does.  The grid spans
  the paper's gains (K up to (4, 120, 6)); the MSE alone rewards ever faster gains on a line
  (the best point lies on the grid's upper edge, and a grid twice as wide again picks its edge,
  (8, 240, 12)), so the grid's extent is the choice that keeps the gains of the paper's size.
- Disturbance (Fig. 7, `configs/disturbance.toml`) and trajectories (Fig. 8: sinusoid, square,
  circle): the dynamic-level NN controller against the indirect adaptive one.

`Study(sets)` applies `--set` overrides to every config it loads, so the whole study can be
shortened (`sim.duration=10`) for tests or changed in one line.
"""

from __future__ import annotations

import itertools
from functools import cached_property, wraps
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .. import config as C
from .. import jacobians
from ..config import shipped
from ..progress import Bar
from .baseline import grid_mse, tuned_gains
from .paper import PAPER_GAINS
from .run import simulate, simulate_seeds

CONFIGS = shipped.folder()
LINEAR = ("reference.kind=linear", "reference.speed=0.3", "reference.heading=0.0")
PATHS = {
    "sinusoid": (),
    "square": (
        "reference.kind=square",
        "reference.speed=0.3",
        "reference.side=3.0",
        "reference.corner_radius=0.5",
    ),
    "circle": ("reference.kind=circle", "reference.speed=0.3", "reference.radius=1.5"),
}
GAMMA_Y = (1.0, 5.0, 20.0, 80.0)
SEEDS = (0, 1, 2, 3, 4)  # network seeds of every claim (never one seed)
ACTS = 100.0  # η × ACTS, where adaptation moves the gains: Figs. 8, 19 and SMC are checked there
# the Jacobian sources the indirect controller's claims are checked with beside the config's own
# (the network reading increments, in the shipped configs): the network under the paper's
# literal Sec. 3.2 reading, and the nominal model (what a model-based user attains)
SOURCES = {
    jacobians.label("nn", "command"): ("adaptation.jacobian=nn", "network.inputs=command"),
    jacobians.label("nominal"): ("adaptation.jacobian=nominal",),
}
# the controllers compared at the same kinematic gains (one change at a time): the indirect one
# with the config's own source and with each of `SOURCES`, the dynamic-level NN and its model
CONTROLLERS = {
    "indirect": (),
    **{f"indirect, {k}": v for k, v in SOURCES.items()},
    "dynamic": ("controller.type=dynamic_nn", "adaptation.enabled=false"),
    "computed torque": (
        "controller.type=dynamic_nn",
        "adaptation.enabled=false",
        "dynamic_nn.network=false",
    ),
}
INDIRECT = tuple(k for k in CONTROLLERS if k.startswith("indirect"))  # they have no model
# the protocol variants every claim is checked in (a verdict holds in every one tested)
PLATFORMS = {"PD stand-in": "table1", "Pioneer 3-DX": "table1_pioneer3dx"}  # Table 1 claims
MODEL_ERRORS = (-0.3, 0.3)  # the dynamic-level NN's nominal model: 30 % light, 30 % heavy
GAIN_GRID = dict(K_x=(0.5, 1.0, 2.0, 4.0), K_y=(10.0, 30.0, 60.0, 120.0), K_theta=(1.0, 3.0, 6.0))


def source_of(cfg: C.Config) -> str:
    """The label of cfg's own Jacobian source (`jacobians.label`), as `SOURCES` names others."""
    return jacobians.label(cfg.adaptation.jacobian, cfg.network.inputs)


def seeds_of(cfg: C.Config) -> tuple:
    """`SEEDS` where the network seed changes cfg's run (a network acts, or noise is drawn),
    else cfg's own seed alone: a model-based source has no seed."""
    model_based = cfg.adaptation.jacobian != "nn" and cfg.controller.type != "dynamic_nn"
    if model_based and not any(x > 0 for x in cfg.sim.velocity_noise):
        return (cfg.network.seed,)
    return SEEDS


def _gains(gains) -> str:
    return f"controller.gains=[{gains[0]}, {gains[1]}, {gains[2]}]"


def _dynamic(gains) -> tuple:
    return (*CONTROLLERS["dynamic"], _gains(gains))


# each stage of `Study`: (the progress bar's pieces it runs itself, the stages it reads)
STAGES: dict[str, tuple[int, tuple[str, ...]]] = {}


def stage(pieces: int, *reads: str):
    """A cached stage of `Study` that runs `pieces` pieces and reads the stages `reads`."""

    def wrap(f):
        STAGES[f.__name__] = (pieces, reads)

        @wraps(f)
        def counted(self):
            self.bar.expect(pieces)
            return f(self)

        return cached_property(counted)

    return wrap


class Study:
    def __init__(self, sets=(), configs: Path = CONFIGS, bar: Bar | None = None):
        self.sets = tuple(sets)
        self.configs = Path(configs)
        self.bar = bar or Bar()

    def _run(self, cfg: C.Config) -> dict:
        out = simulate(cfg)
        self.bar.step()
        return out

    def _runs(self, cfg: C.Config, seeds, twin: bool = False) -> list:
        out = simulate_seeds(cfg, seeds, twin=twin)
        self.bar.step()
        return out

    def pieces(self, *stages: str) -> int:
        """The pieces the named stages and those they read will run, less the stages this study
        has run already: a progress bar's total, known before they start."""
        todo: set = set()

        def visit(name):
            if name not in todo and name not in self.__dict__:
                todo.add(name)
                for r in STAGES[name][1]:
                    visit(r)

        for name in stages:
            visit(name)
        return sum(STAGES[name][0] for name in todo)

    def cfg(self, name: str, *extra) -> C.Config:
        return C.load(self.configs / f"{name}.toml", [*self.sets, *extra])

    def command(self, what: str) -> str:
        sets = "".join(f" --set {s}" for s in self.sets)
        return f"wmrjax {what}{sets}"

    @stage(2)
    def table1(self) -> dict:
        """Fixed gains and NN-adaptive on the sinusoid (Figs. 14–19, Table 1)."""
        cfg = self.cfg("table1")
        return dict(
            fixed=self._run(self.cfg("table1", "adaptation.enabled=false")),
            adaptive=self._run(cfg),
            config=cfg,
        )

    @stage(len(GAMMA_Y))
    def linear_gamma(self) -> dict:
        """The adaptive run on a linear reference for several γ_y (Figs. 11–13)."""
        return {
            g: self._run(self.cfg("table1", *LINEAR, f"adaptation.gamma=[1.0, {g}, 1.0]"))
            for g in GAMMA_Y
        }

    @stage(len(GAMMA_Y))
    def linear_gamma_seeds(self) -> dict:
        """The MSE of `linear_gamma`'s runs for every seed of `SEEDS`: {γ_y: [per seed]}."""
        return {
            g: [
                r["metrics"]["mse"]
                for r in self._runs(
                    self.cfg("table1", *LINEAR, f"adaptation.gamma=[1.0, {g}, 1.0]"), SEEDS
                )
            ]
            for g in GAMMA_Y
        }

    @stage(1)
    def dynamic_gains(self) -> tuple:
        """Kinematic gains of the dynamic-level NN controller: the best of a grid on the linear
        reference (MSE), then held fixed."""
        grid = np.array(list(itertools.product(*GAIN_GRID.values())))
        pb = C.to_problem(self.cfg("table1", *LINEAR, *_dynamic((1.0, 1.0, 1.0))))
        mse = np.asarray(grid_mse(pb, jnp.asarray(grid, pb.gains.K0.dtype)))
        self.bar.step()
        mse = np.where(np.isfinite(mse), mse, np.inf)
        return tuple(float(k) for k in grid[int(np.argmin(mse))])

    @stage(2, "dynamic_gains")
    def disturbance(self) -> dict:
        """Fig. 7: both controllers under the disturbance pulse of configs/disturbance.toml."""
        return dict(
            indirect=self._run(self.cfg("disturbance")),
            dynamic=self._run(self.cfg("disturbance", *_dynamic(self.dynamic_gains))),
            config=self.cfg("disturbance"),
        )

    def _cases(self, gains, sets, paths=PATHS) -> dict:
        """{"disturbance": [window error per seed], path: [MSE per seed]} of one controller,
        each seed also nudged (`run.nudged`): "twin" holds the same cases of those twins, and
        "final_gains" the disturbance runs' K(T) per seed."""
        dcfg = self.cfg("disturbance", *sets, _gains(gains))
        runs = self._runs(dcfg, seeds_of(dcfg), twin=True)
        out = {"disturbance": [window_error(r, dcfg) for r in runs]}
        twin = {"disturbance": [window_error(r["twin"], dcfg) for r in runs]}
        for path in paths:
            pcfg = self.cfg("table1", *PATHS[path], *sets, _gains(gains))
            prun = self._runs(pcfg, seeds_of(pcfg), twin=True)
            out[path] = [r["metrics"]["mse"] for r in prun]
            twin[path] = [r["twin"]["metrics"]["mse"] for r in prun]
        return out | dict(twin=twin, final_gains=[r["metrics"]["final_gains"] for r in runs])

    @stage(
        2
        * (len(INDIRECT) + len(MODEL_ERRORS) * (len(CONTROLLERS) - len(INDIRECT)))
        * (1 + len(PATHS)),
        "dynamic_gains",
    )
    def controlled(self) -> dict:
        """Figs. 7 and 8 as controlled comparisons: every controller of `CONTROLLERS` at the
        same kinematic gains, the paper's and the dynamic-level NN's linear-grid set, with the
        dynamic-level NN's nominal model 30 % light and 30 % heavy (`MODEL_ERRORS`), for every
        seed of `SEEDS` (one vmapped call each).  {(gains, model error): {controller: {case:
        [per seed]}}}, a case being "disturbance" (its window error) or a path of Fig. 8 (its
        MSE); the indirect controllers have no such model, so their runs are shared."""
        out, gain_sets = {}, (PAPER_GAINS, self.dynamic_gains)
        for gains in gain_sets:
            indirect = {name: self._cases(gains, CONTROLLERS[name]) for name in INDIRECT}
            for err in MODEL_ERRORS:
                out[gains, err] = indirect | {
                    name: self._cases(gains, (*sets, f"dynamic_nn.model_error={err}"))
                    for name, sets in CONTROLLERS.items()
                    if name not in INDIRECT
                }
        return out

    def _sources(self, name: str, *extra) -> dict:
        """{source label: dict(seeds=[adaptive run per seed, with its `twin`], config)} of config
        `name` with the config's own Jacobian source and each of `SOURCES`, at the seeds of
        `seeds_of`."""
        own = self.cfg(name, *extra)
        out = {}
        for label, sets in {source_of(own): (), **SOURCES}.items():
            cfg = self.cfg(name, *extra, *sets)
            out[label] = dict(seeds=self._runs(cfg, seeds_of(cfg), twin=True), config=cfg)
        return out

    @stage((len(PLATFORMS) - 1) + len(PLATFORMS) * (1 + len(SOURCES)), "table1")
    def table1_platforms(self) -> dict:
        """The Table 1 protocol on each platform of `PLATFORMS`: {label: dict(fixed=run,
        sources=`_sources`, config)}."""
        out = {}
        for label, name in PLATFORMS.items():
            if name == "table1":
                fixed = self.table1["fixed"]
            else:
                fixed = self._run(self.cfg(name, "adaptation.enabled=false"))
            out[label] = dict(fixed=fixed, sources=self._sources(name), config=self.cfg(name))
        return out

    def acting(self, cfg: C.Config) -> str:
        """The override that scales cfg's η by `ACTS`."""
        return "adaptation.eta=[" + ", ".join(f"{e * ACTS!r}" for e in cfg.adaptation.eta) + "]"

    @stage(len(PLATFORMS), "table1_platforms")
    def table1_tuned(self) -> dict:
        """Each platform's fixed gains tuned on its own Table 1 run (`baseline.tuned_gains`,
        in-sample), run held fixed: {label: dict(gains, fixed=run)}."""
        out = {}
        for label, name in PLATFORMS.items():
            K = tuned_gains(self.table1_platforms[label]["config"])["gains"]
            out[label] = dict(gains=K, fixed=self._run(self.cfg(name, "adaptation.enabled=false",
                                                                _gains(K))))  # fmt: skip
        return out

    @stage(len(PLATFORMS) * (1 + len(SOURCES)), "table1_platforms")
    def table1_acting(self) -> dict:
        """`table1_platforms` with the adaptive runs at η × ACTS (the same fixed runs)."""
        out = {}
        for label, name in PLATFORMS.items():
            base = self.table1_platforms[label]
            act = self.acting(base["config"])
            out[label] = dict(fixed=base["fixed"], sources=self._sources(name, act),
                              config=self.cfg(name, act))  # fmt: skip
        return out

    @stage(2 * len(PATHS), "dynamic_gains")
    def paths_acting(self) -> dict:
        """Fig. 8's paths for the indirect controller at η × ACTS, at the gain sets of
        `controlled`: {gains: {path: [MSE per seed]}}, "twin" the nudged seeds' (`_cases`)."""
        out, gain_sets = {}, (PAPER_GAINS, self.dynamic_gains)
        for gains in gain_sets:
            out[gains] = {"twin": {}}
            for path, psets in PATHS.items():
                sets = (*psets, _gains(gains))
                runs = self._runs(self.cfg("table1", *sets, self.acting(self.cfg("table1"))),
                                  SEEDS, twin=True)  # fmt: skip
                out[gains][path] = [r["metrics"]["mse"] for r in runs]
                out[gains]["twin"][path] = [r["twin"]["metrics"]["mse"] for r in runs]
        return out

    @stage(2 * len(INDIRECT), "dynamic_gains")
    def disturbance_acting(self) -> dict:
        """Fig. 7's disturbance for each indirect controller of `CONTROLLERS` at η × ACTS, where
        its gains move, at the gain sets of `controlled`: {gains: {controller: `_cases`}}."""
        act = self.acting(self.cfg("disturbance"))
        return {
            gains: {n: self._cases(gains, (*CONTROLLERS[n], act), paths=()) for n in INDIRECT}
            for gains in (PAPER_GAINS, self.dynamic_gains)
        }

    @stage(1)
    def table1_seeds(self) -> list:
        """The Table 1 adaptive run for every seed of `SEEDS` (the fixed run has no seed)."""
        return self._runs(self.cfg("table1"), SEEDS)

    @stage(2 * len(PATHS), "dynamic_gains")
    def trajectories(self) -> dict:
        """Fig. 8: both controllers on the sinusoid, the square and the circle."""
        out = {}
        for name, sets in PATHS.items():
            out[name] = dict(
                indirect=self._run(self.cfg("table1", *sets)),
                dynamic=self._run(self.cfg("table1", *sets, *_dynamic(self.dynamic_gains))),
            )
        return out


def over_seeds(x) -> dict | None:
    """{median, min, max} of one number per seed (None where a seed has none)."""
    if any(v is None for v in x):
        return None
    x = np.asarray(x, float)
    return dict(median=float(np.median(x)), min=float(x.min()), max=float(x.max()))


def rank(x: float, among) -> int:
    """Where x falls among the seeds' values: 1 + how many are smaller (1 = lowest)."""
    return 1 + int(np.sum(np.asarray(among, float) < x))


def window_error(result: dict, cfg: C.Config, after: float = 2.0) -> dict:
    """RMS and max of e_tr from the start of the disturbance to `after` seconds past its end."""
    log = result["log"]
    t = log["t"]
    e = np.hypot(log["s"][:, 0] - log["q_r"][:, 0], log["s"][:, 1] - log["q_r"][:, 1])
    w = (t >= cfg.disturbance.start) & (t < cfg.disturbance.end + after)
    return dict(
        rms=float(np.sqrt(np.mean(e[w] ** 2))), max=float(np.max(e[w])), samples=int(w.sum())
    )
