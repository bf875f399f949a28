"""Robustness study (beyond the paper): every controller on the same random draws of the
uncertainty the paper's experiment faced but its simulation did not model.

Controllers, one compiled sweep each: the paper's fixed gains; tuned fixed gains (`tune`);
adaptive at η × `eta_scale` with the exact Jacobian (an oracle), the nominal model's and the
network's; the dynamic-level NN of Fig. 5.  Uncertainty, a Latin hypercube over the ranges:
mass, inertia, CoM offset and wheel radius relative to the nominal robot, velocity noise, a
one-period control delay (a Bernoulli draw) and a torque limit; the controllers' models keep
the nominal robot (the nominal source's by `nominal_of = "config"`).  Every draw runs with each
network seed, the same seeds for every controller; each statistic is its median and range over
the seeds.  The draws × seeds are the members of a sweep (`sweep.run_sweep`): sharded,
resumable, divergent members flagged.  `--platform FILE` puts a pd or pi platform file over the
base's (the dynamic-level NN, a torque controller for pd, then sits out).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .. import config as C
from .. import io, limits
from ..config import ConfigError
from ..progress import Bar
from . import sweep
from .result import Result, aside
from .study import STAGES, Study, over_seeds
from .tune import pieces as tune_pieces
from .tune import tune

FACTORS = {  # uncertainty key -> (config key, relative)
    "mass": ("robot.mass", True),
    "inertia": ("robot.inertia", True),
    "com_offset": ("robot.com_offset", True),
    "wheel_radius": ("robot.wheel_radius", True),
    "velocity_noise": ("sim.velocity_noise", False),
    "torque_limit": ("robot.torque_limit", False),
}
CONTROLLERS = (
    "paper fixed gains",
    "tuned fixed gains",
    "adaptive (exact J)",
    "adaptive (nominal J)",
    "adaptive (NN J)",
    "dynamic-level NN",
)


@dataclasses.dataclass(frozen=True)
class Robustness:
    source: str
    base: Path
    sets: tuple
    samples: int
    seed: int
    network_seeds: int
    chunk: int
    error_bound: float
    eta_scale: float
    tune_steps: int
    ranges: dict
    delay_share: float
    raw: dict
    platform: Path | None = None  # a platform file over the base's (--platform)
    controllers: tuple = CONTROLLERS  # the dynamic-level NN only on the pd platform


def _load(st: Robustness, sets=()) -> C.Config:
    """The base config with the study's platform file and `sets`."""
    return C.load(st.base, list(sets), platform=st.platform)


def _low_high(v):
    return None if 0 <= v[0] <= v[1] else "[low, high] with 0 <= low <= high"


def _positive_low(v):
    return _low_high(v) or (None if v[0] > 0 else "[low, high] with a positive low end")


@dataclasses.dataclass(frozen=True)
class RobustnessSection:
    """[robustness]: the study's own keys."""

    base: str = C.key("str", doc="the path of a base config, relative to this file")
    set: tuple = C.key("strs", (), "'section.key=value' overrides of the base for every run")
    samples: int = C.key("int", 600, "random draws of the uncertainty", C.positive)
    seed: int = C.key("int", 0, "seed of the draws", C.nonneg)
    network_seeds: int = C.key(
        "int",
        5,
        "network seeds 0 … N−1 every draw runs with (weights, excitation, noise); 1: the "
        "base config's seed",
        C.positive,
    )
    chunk: int = C.key("int", 256, "members per compiled call", C.positive)
    error_bound: float = C.key("float", 5.0, "[m]: a larger e_tr counts as diverged", C.positive)
    eta_scale: float = C.key("float", 1.0, "the adaptive controllers' η × this", C.nonneg)
    tune_steps: int = C.key("int", 40, "tuning steps of the tuned fixed gains", C.positive)


def _range(doc, check=_low_high):
    return C.key("vec", None, doc, check, 2)


@dataclasses.dataclass(frozen=True)
class UncertaintySection:
    """[uncertainty]: the ranges drawn (Latin hypercube), each optional."""

    mass: tuple = _range("× the nominal mass", _positive_low)
    inertia: tuple = _range("× the nominal inertia", _positive_low)
    com_offset: tuple = _range("× the nominal CoM offset")
    wheel_radius: tuple = _range("× the nominal wheel radius", _positive_low)
    velocity_noise: tuple = _range("std of the velocity noise")
    torque_limit: tuple = _range("per-wheel torque limit [N m]", _positive_low)
    delay_share: float = C.key(
        "float", 0.0, "share of draws with a one-period delay", lambda v: None if 0 <= v <= 1
        else "a share in [0, 1]"
    )  # fmt: skip


def load(path, samples: int | None = None, platform: Path | None = None) -> Robustness:
    """The study file at `path`; `platform`: a platform file over its base config's (a pd or
    pi platform: the draws act on the robot's m, I_c, a and R; the dynamic-level NN, a
    torque controller, runs on pd alone)."""
    path = Path(path)
    raw = C.read_toml(path)
    src = str(path)
    for sec in raw:
        if sec not in ("robustness", "uncertainty"):
            raise ConfigError(
                f"{src}: [{sec}]: unknown section (expected [robustness], [uncertainty])"
            )
    if "robustness" not in raw:
        raise ConfigError(f"{src}: [robustness]: missing section (expected base, samples, ...)")
    if samples is not None and samples < 1:
        raise ConfigError(f"{src}: --samples {samples}: expected a positive integer")
    r = C.section(src, "[robustness]", raw["robustness"], RobustnessSection)
    u = C.section(src, "[uncertainty]", raw.get("uncertainty", {}), UncertaintySection)
    study = Robustness(
        source=src,
        base=path.parent / r.base,
        sets=r.set,
        samples=samples or r.samples,
        seed=r.seed,
        network_seeds=r.network_seeds,
        chunk=r.chunk,
        error_bound=r.error_bound,
        eta_scale=r.eta_scale,
        tune_steps=r.tune_steps,
        ranges={k: getattr(u, k) for k in FACTORS if getattr(u, k) is not None},
        delay_share=u.delay_share,
        raw=raw if platform is None else dict(raw, platform=C.read_toml(platform)),
        platform=platform,
    )
    kind = _load(study).platform.kind  # an error in the base config names the base config
    if kind == "velocity_input":
        raise ConfigError(
            f"{src}: [robustness] base: expected a pd or pi platform, got velocity_input "
            "(the draws act on the robot's m, I_c, a and R, which the velocity-input model has "
            'not: identify the pi platform, [identify] model = "pi")'
        )
    if kind != "pd":
        study = dataclasses.replace(
            study, controllers=tuple(c for c in CONTROLLERS if c != "dynamic-level NN")
        )
    for name in study.controllers:  # validate every controller's config before anything runs
        try:
            cfg = _controller_cfg(study, name, gains=(1.0, 1.0, 1.0))
        except ConfigError as e:
            raise ConfigError(f"{src}: [robustness] set (for {name}): {e}") from None
    members = study.samples * study.network_seeds
    limits.check_members(src, members * len(study.controllers), "[robustness] samples")
    limits.check(cfg, members=members, log=False, repeats=len(study.controllers), where=src)
    return study


def _controller_cfg(st: Robustness, name: str, gains=None) -> C.Config:
    sets = [*st.sets, "sim.velocity_noise=[0.01, 0.01]"]  # noise drawn (its size is an axis)
    eta = [f"adaptation.eta=[{', '.join(str(x * st.eta_scale) for x in (0.9, 0.9, 0.9))}]"]
    g = f"controller.gains=[{', '.join(str(x) for x in gains)}]" if gains else None
    extra = {
        "paper fixed gains": ["adaptation.enabled=false", "controller.gains=[1.0, 120.0, 3.0]"],
        "tuned fixed gains": ["adaptation.enabled=false", g],
        "adaptive (exact J)": ["adaptation.enabled=true", "adaptation.jacobian=exact", *eta],
        "adaptive (nominal J)": [
            "adaptation.enabled=true",
            "adaptation.jacobian=nominal",
            "adaptation.nominal_of=config",
            *eta,
        ],
        "adaptive (NN J)": ["adaptation.enabled=true", "adaptation.jacobian=nn", *eta],
        "dynamic-level NN": ["adaptation.enabled=false", "controller.type=dynamic_nn", g],
    }[name]
    return _load(st, [*sets, *[e for e in extra if e]])


def draws(st: Robustness) -> dict:
    """The uncertainty of every member: {sweep axis name: values}, shared by every controller.
    Member i is draw i % samples under network seed i // samples."""
    rng = np.random.default_rng(st.seed)
    n, names = st.samples, list(st.ranges)
    u = sweep.lhs(rng, n, len(names))
    out = {
        FACTORS[k][0]: lo + (hi - lo) * u[:, j] for j, (k, (lo, hi)) in enumerate(st.ranges.items())
    }
    out["sim.control_delay"] = (rng.random(n) < st.delay_share).astype(float)
    if st.network_seeds > 1:  # one seed: the base config's, and no axis (nothing batched)
        out = {k: np.tile(v, st.network_seeds) for k, v in out.items()}
        out["network.seed"] = np.repeat(np.arange(st.network_seeds), n).astype(float)
    return out


def _axes(st: Robustness) -> tuple:
    axes = [
        sweep.Axis(key=FACTORS[k][0], index=None, values=(), range=r, relative=FACTORS[k][1])
        for k, r in st.ranges.items()
    ]
    for key, hi in (("sim.control_delay", 1.0), ("network.seed", st.network_seeds - 1.0)):
        if hi > 0:
            axes.append(sweep.Axis(key=key, index=None, values=(), range=(0.0, hi), relative=False))
    return tuple(axes)


def _nominal(st: Robustness) -> C.Config:
    """The fixed-gain config whose gains `tune` tunes (from the paper's)."""
    nominal = _load(
        st, [*st.sets, "adaptation.enabled=false", "controller.gains=[1.0, 120.0, 3.0]"]
    )
    nominal = dataclasses.replace(
        nominal,
        tune=dataclasses.replace(
            nominal.tune,
            params=("controller.gains",),
            steps=st.tune_steps,
            learning_rate=0.05,
            train_references=(),
            held_out_references=(),
            initial_poses=(),
        ),
    )
    return nominal


def gains(st: Robustness, bar: Bar | None = None) -> dict:
    """The tuned fixed gains and the dynamic-level NN's linear-tuned gains (where it runs)."""
    tuned = tuple(tune(_nominal(st), bar)["tuned"]["controller.gains"])
    if "dynamic-level NN" not in st.controllers:
        return {"tuned fixed gains": tuned}
    dyn = Study(st.sets, configs=st.base.parent, bar=bar).dynamic_gains
    return {"tuned fixed gains": tuned, "dynamic-level NN": dyn}


def pieces(st: Robustness) -> int:
    """The progress bar's pieces of the study: the tuning's, the gain grid, each sweep chunk."""
    per_controller = sweep.chunks(st.chunk, st.samples * st.network_seeds)
    return (
        tune_pieces(_nominal(st).tune)
        + STAGES["dynamic_gains"][0] * ("dynamic-level NN" in st.controllers)
        + len(st.controllers) * per_controller
    )


def _folder(name: str) -> str:
    """The sub-folder of controller `name`'s sweep."""
    return name.replace(" ", "_").replace("(", "").replace(")", "")


OUTPUTS = ("robustness.md", "robustness.json", "robustness.csv", "robustness.png")


def check_folder(st: Robustness, out: Path, figure: Path | None = None) -> None:
    """Refuse, before the tuning, a folder that holds anything but this study: a file it does
    not write (`figure` aside), or a controller's sweep of other settings (the sweeps resume
    their own)."""
    out = Path(out)
    if not out.is_dir():
        return
    mine = {_folder(n) for n in st.controllers} | set(OUTPUTS)
    if figure is not None and Path(figure).resolve().parent == out.resolve():
        mine.add(Path(figure).name)
    for p in sorted(out.iterdir()):
        if p.name not in mine:
            raise ConfigError(
                f"{st.source}: --out {out}: holds {p.name!r}, which this study does not write; "
                "refusing to write into it (choose another --out)"
            )
    for name in st.controllers:
        sweep.check_paths(out / _folder(name), st.source)
        mf = out / _folder(name) / "manifest.json"
        if not mf.exists():
            continue
        old = sweep.read_manifest(mf, st.source)
        held = {k: v for k, v in (old.get("sweep") or {}).items() if k != "gains"}
        if held != io.strict(dict(st.raw, controller=name)) or old.get("members") != (
            st.samples * st.network_seeds
        ):
            raise ConfigError(
                f"{st.source}: --out {out}: holds a robustness study of other settings "
                f"({old.get('source')}); refusing to mix it with this one (choose another --out)"
            )


@dataclasses.dataclass(frozen=True, kw_only=True)
class RobustnessResult(Result):
    """`wmrjax robustness`' result, DIR/robustness.json (each controller's draws in
    DIR/<controller>/, as a sweep keeps them)."""

    FILE = "robustness.json"
    source: str
    gains: dict  # controller -> the gains it runs with
    summary: dict  # `summarize`: per controller, the MSE's quantiles and its failures
    null: str = "a p10/median/p90 of null falls on a diverged draw (counted as infinite MSE)"
    markdown: str
    tables: dict = aside(None)  # controller -> its sweep's columns


def run_study(
    st: Robustness, out: Path, quiet: bool = False, figure: Path | None = None, bar=None
) -> RobustnessResult:
    """The study into `out`; its progress on `bar` if given, else on a bar of its own."""
    check_folder(st, out, figure)
    if bar is not None:
        return _study(st, Path(out), bar, figure)
    with Bar("robustness", quiet, total=pieces(st)) as bar:
        return _study(st, Path(out), bar, figure)


def _study(st: Robustness, out: Path, bar: Bar, figure: Path | None) -> RobustnessResult:
    g = gains(st, bar)
    values = draws(st)
    tables = {}
    for name in st.controllers:
        cfg = _controller_cfg(st, name, g.get(name))
        sw = sweep.Sweep(
            source=f"{st.source} [{name}]",
            base=cfg,
            axes=_axes(st),
            mode="random",
            chunk=st.chunk,
            error_bound=st.error_bound,
            samples=st.samples * st.network_seeds,
            method="lhs",
            seed=st.seed,
            heatmap=None,
            profile=None,
            raw=dict(st.raw, controller=name, gains=g),
        )
        sub = out / _folder(name)
        t = sweep.run_sweep(sw, sub, values=values, bar=bar)
        t.setdefault("network.seed", np.full(len(t["mse"]), float(cfg.network.seed)))
        tables[name] = t
    summary = summarize(tables)
    md = markdown(st, g, summary)
    rows = [
        "controller,member,"
        + ",".join(FACTORS[k][0] for k in st.ranges)
        + ",sim.control_delay,network.seed,mse,status"
    ]
    for name, t in tables.items():
        for i in range(len(t["member"])):
            vals = ",".join(repr(float(t[FACTORS[k][0]][i])) for k in st.ranges)
            rows.append(
                f'"{name}",{i},{vals},{int(t["sim.control_delay"][i])},'
                f"{int(t['network.seed'][i])},{float(t['mse'][i])!r},{t['status'][i]}"
            )
    io.write_text(out / "robustness.csv", "\n".join(rows) + "\n")
    res = RobustnessResult(workdir=out, source=st.source, gains=g, summary=summary, markdown=md,
                           tables=tables)  # fmt: skip
    res.write()
    from .. import plots

    for path in [out / "robustness.png"] + ([figure] if figure else []):
        io.write_figure(
            path,
            plots.robustness_figure(
                {k: t["mse"] for k, t in tables.items()},
                {k: t["sim.control_delay"] for k, t in tables.items()},
                f"\n{st.samples} draws × network seeds 0–{st.network_seeds - 1}, pooled",
            ),
        )
    return res


PARTS = ("transient", "steady")


def _median(x, sel, common):
    """The median of x over the members `sel` where `common`; None if none, or one is NaN (a
    part without samples)."""
    x = np.asarray(x, float)[sel][common]
    return float(np.median(x)) if len(x) and np.isfinite(x).all() else None


def _summary(tables: dict, sel: np.ndarray) -> dict:
    """Per controller, over the members `sel`: survival (no delay / delay), MSE quantiles with a
    diverged draw counted as infinite MSE (so survivors are not cherry-picked), the median over
    the draws that every controller survives (a paired comparison), with its transient and steady
    parts (`[metrics] transient`), and the rank correlation of each factor with log MSE among
    survivors."""
    common = np.all([np.isfinite(np.asarray(t["mse"], float)[sel]) for t in tables.values()], 0)
    out = {}
    for name, t in tables.items():
        mse = np.asarray(t["mse"], float)[sel]
        ok = np.isfinite(mse)
        d = np.asarray(t["sim.control_delay"])[sel] > 0.5
        q = np.percentile(np.where(ok, mse, np.inf), [10, 50, 90], method="nearest")
        corr = {}
        for k in t:
            if k.startswith(("robot.", "sim.velocity")) and ok.sum() > 2:
                x = np.asarray(t[k], float)[sel][ok]
                rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(np.log(mse[ok])))
                corr[k] = float(np.corrcoef(rx, ry)[0, 1]) if np.ptp(x) > 0 else 0.0
        out[name] = dict(
            members=len(mse),
            diverged=int((~ok).sum()),
            survive_no_delay=float(ok[~d].mean()) if (~d).any() else None,
            survive_delay=float(ok[d].mean()) if d.any() else None,
            p10=float(q[0]),
            median=float(q[1]),
            p90=float(q[2]),
            median_common=float(np.median(mse[common])) if common.any() else None,
            **{f"median_common_{p}": _median(t[f"mse_{p}"], sel, common) for p in PARTS},
            common_draws=int(common.sum()),
            rank_correlation=corr,
        )
    return out


def summarize(tables: dict) -> dict:
    """Per controller: `_summary` for each network seed over its draws (the common draws being
    those every controller survives under that seed), and each statistic's median, min and max
    over the seeds."""
    seed = np.asarray(next(iter(tables.values()))["network.seed"])
    per = [_summary(tables, seed == s) for s in np.unique(seed)]
    out = {}
    for name in tables:
        ps = [p[name] for p in per]
        stats = {
            k: over_seeds([p[k] for p in ps]) for k, v in ps[0].items() if k != "rank_correlation"
        }
        corr = {
            f: over_seeds([p["rank_correlation"].get(f) for p in ps])
            for f in ps[0]["rank_correlation"]
        }
        out[name] = dict(stats, rank_correlation=corr, seeds=len(ps), per_seed=ps)
    return out


def markdown(st: Robustness, g: dict, summary: dict) -> str:
    ranges = ", ".join(
        f"{k} {lo:g}–{hi:g}{' ×' if FACTORS[k][1] else ''}" for k, (lo, hi) in st.ranges.items()
    )
    n = st.network_seeds
    seeds = "network seed 0" if n == 1 else f"median (min–max) over network seeds 0–{n - 1}"
    lines = [
        f"Robustness study ({st.source}"
        + (f", on the platform of {st.platform}" if st.platform else "")
        + f"): {st.samples} draws of {ranges}; "
        f"one-period delay in {st.delay_share:.0%} of them; each draw under every network seed "
        f"0–{n - 1}.",
        f"Tuned fixed gains {tuple(round(x, 3) for x in g['tuned fixed gains'])}; "
        + (f"dynamic-level NN gains {g['dynamic-level NN']}; " if "dynamic-level NN" in g else "")
        + f"adaptive η × {st.eta_scale:g}. "
        f"Diverged (non-finite or e_tr > {st.error_bound:g} m) counts as infinite MSE. "
        f"Each cell: {seeds}. The transient part is the first "
        f"{_load(st, st.sets).metrics.transient:g} s, the steady part the rest.",
        "",
        "| controller | survives, no delay | survives, delay | median MSE [m²] | 90 % | "
        "median on the draws all survive | its transient / steady part | "
        "strongest factor (rank corr.) |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def fmt(x):
        return "∞" if x is None or not np.isfinite(x) else f"{x:.4g}"

    def pct(x):
        return "–" if x is None else f"{x:.0%}"

    def cell(m, f, sep="–"):
        if m is None:
            return f(None)
        med, lo, hi = f(m["median"]), f(m["min"]), f(m["max"])
        return med if lo == hi else f"{med} ({lo}{sep}{hi})"

    for name, s in summary.items():
        f = max(
            ((k, v["median"]) for k, v in s["rank_correlation"].items() if v),
            key=lambda kv: abs(kv[1]),
            default=("", 0.0),
        )
        lines.append(
            f"| {name.replace('exact J', 'exact J: an oracle')} | "
            f"{cell(s['survive_no_delay'], pct)} | {cell(s['survive_delay'], pct)} | "
            f"{cell(s['median'], fmt)} | {cell(s['p90'], fmt)} | "
            f"{cell(s['median_common'], fmt)} on {cell(s['common_draws'], lambda x: f'{x:g}')} "
            f"draws | {cell(s['median_common_transient'], fmt)} / "
            f"{cell(s['median_common_steady'], fmt)} | {f[0]} ({f[1]:+.2f}) |"
        )
    return "\n".join(lines) + "\n"


def run(st: Robustness, workdir: Path, quiet: bool = False, figure: Path | None = None):
    """`wmrjax robustness`: the study into workdir, DIR/robustness.md beside its tables."""
    res = run_study(st, Path(workdir), quiet=quiet, figure=figure)
    io.write_text(res.workdir / "robustness.md", res.markdown)
    return res


def report(res: RobustnessResult) -> str:
    return res.markdown + (
        f"wrote {res.workdir}/robustness.md, robustness.json, robustness.csv, robustness.png"
    )
