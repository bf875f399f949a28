"""The paper's unknown protocol recovered from its own fixed-gain row (`wmrjax calibrate`).

Table 1's fixed-gain row (K = (1, 120, 3); MSE, SMC_u, SMC_ω of Eq. 64–66) is three numbers any
protocol the paper ran must reproduce.  A calibration file (configs/calibrate.toml) states a
family of protocols: its base, target and tolerance, the (T_s, T) cells, the unknowns as axes.

1. Basins: each (T_s, T) cell is one random sweep with adaptation off (resumable, DIR/search/);
   a member's misfit is d = Σ_j log²(m_j / m*_j).
2. Refinement: the best members are refined by Adam on d through the whole rollout, each axis
   mapped onto its range by a sigmoid, so a protocol stays in the family.
3. Prediction: every refined protocol runs the paper's adaptive law at each η of `etas` over
   network seeds (DIR/predict/); its PI (Eq. 67) against its own fixed-gain run predicts the
   paper's adaptive row rather than fitting it.  It runs with the config's Jacobian source and
   with each other of `bound.SOURCES` (the network's two readings, the nominal model).
4. Bound: the largest PI at the paper's η found in the family under the fit (`bound`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import config as C
from .. import io, limits, rollout
from ..config import ConfigError
from ..descent import descend
from ..jacobians import label
from ..progress import Bar
from . import bound as B
from . import sweep
from .calibration_md import markdown
from .paper import PAPER_PI, PAPER_TABLE1
from .result import Result, aside
from .sweep.spec import parse_axis

NUMBERS = ("mse", "smc_u", "smc_w")  # Eqs. 64–66, in the order of `target`
PAPER_FIXED = tuple(PAPER_TABLE1[k][0] for k in NUMBERS)  # Table 1, fixed gains (1, 120, 3)


def _positives(v):
    ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
    return None if ok and all(0 < x < math.inf for x in v) else "a list of positive numbers"


def _nonnegs(v):
    ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
    return None if ok and all(0 <= x < math.inf for x in v) else "a list of numbers ≥ 0"


def _seeds(v):
    ok = all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2**32 for x in v)
    return None if ok and len(set(v)) == len(v) else "a list of distinct seeds in [0, 2^32)"


@dataclasses.dataclass(frozen=True)
class CalibrateSection:
    """[calibrate]: the family searched and how."""

    base: str = C.key("str", doc="the path of a base config, relative to this file")
    sets: tuple = C.key(
        "strs", (), "settings of the base before the axes (a noise axis needs a noisy base)"
    )
    target: tuple = C.key(
        "vec", PAPER_FIXED, "the fixed-gain row to reproduce: MSE, SMC_u, SMC_ω", C.all_positive, 3
    )
    tolerance: float = C.key("float", 0.10, "a fit is within this fraction of each", C.positive)
    control_periods: tuple = C.key("list", None, "T_s [s] of the cells", _positives)
    durations: tuple = C.key("list", None, "T [s] of the cells", _positives)
    samples: int = C.key("int", 512, "Latin-hypercube members per cell", C.positive)
    seed: int = C.key("int", 0, "seed of the draws", C.seed)
    chunk: int = C.key("int", 512, "members per compiled call", C.positive)
    error_bound: float = C.key(
        "float", 10.0, "[m]: a member whose e_tr passes it is flagged diverged", C.positive
    )
    refine_cells: int = C.key("int", 3, "cells whose best members are refined", C.positive)
    keep: int = C.key("int", 4, "members refined in each of those cells", C.positive)
    refine_steps: int = C.key("int", 60, "Adam steps of the refinement", C.nonneg)
    learning_rate: float = C.key("float", 0.1, "Adam's step in the sigmoid space", C.positive)
    etas: tuple = C.key(
        "list", (0.9,), "η of the predicted adaptive runs (every gain); the first is reported "
        "first", _nonnegs,
    )  # fmt: skip
    seeds: tuple = C.key("list", (0,), "network seeds of the prediction", _seeds)
    bound_steps: int = B.KEYS["bound_steps"]
    bound_starts: int = B.KEYS["bound_starts"]
    bound_sources: tuple = B.KEYS["bound_sources"]
    bound_delays: tuple = B.KEYS["bound_delays"]


@dataclasses.dataclass(frozen=True)
class Calibration:
    source: str
    base: Path
    section: CalibrateSection
    axes: tuple  # sweep.Axis, random mode
    cells: tuple  # ((T_s, T, fixed Config, adaptive Config), ...)
    raw: dict
    bound: dict  # {(cell index, source): the adaptive Config of the bound}
    others: dict  # {(cell index, source): the adaptive Config of a prediction beside the own}


def _cell_sets(ts, T):
    return [f"sim.control_period={ts!r}", f"sim.duration={T!r}"]


def load(path, sizes: dict | None = None) -> Calibration:
    """Read and validate a calibration file: every cell's configs and every axis, before
    anything runs; `sizes`: [calibrate] keys that replace the file's (a shorter run)."""
    path = Path(path)
    raw = C.read_toml(path)
    if sizes and isinstance(raw.get("calibrate"), dict):
        raw["calibrate"] = {**raw["calibrate"], **sizes}
    src = str(path)
    for sec in raw:
        if sec not in ("calibrate", "axis"):
            raise ConfigError(f"{src}: [{sec}]: unknown section (expected [calibrate], [[axis]])")
    if "calibrate" not in raw:
        raise ConfigError(f"{src}: [calibrate]: missing section (expected base, durations, ...)")
    cs = C.section(src, "[calibrate]", raw["calibrate"], CalibrateSection)
    for name in ("control_periods", "durations"):
        if getattr(cs, name) is None:
            raise ConfigError(f"{src}: [calibrate] {name}: missing (expected a list of seconds)")
        if len(set(getattr(cs, name))) != len(getattr(cs, name)):
            raise ConfigError(
                f"{src}: [calibrate] {name}: a value is given twice (expected each cell once)"
            )
    tables = raw.get("axis", [])
    if not isinstance(tables, list) or not tables:
        raise ConfigError(f"{src}: [[axis]]: expected at least one [[axis]] table")
    base_path = path.parent / cs.base
    try:  # an error in the base names the base
        base = C.load(base_path, list(cs.sets))
    except ConfigError as e:
        raise ConfigError(f"{src}: [calibrate] sets: {e}") from None
    base_pb = C.to_problem(base)
    axes = tuple(
        parse_axis(src, i, t, "random", base, base_pb, path.parent) for i, t in enumerate(tables)
    )
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise ConfigError(f"{src}: [[axis]] key: an axis is given twice: {names}")
    if "reference" in names:
        raise ConfigError(f"{src}: [[axis]] key: 'reference' is not a continuous unknown")

    def cell_load(ts, T, sets):
        try:
            return C.load(base_path, [*cs.sets, *_cell_sets(ts, T), *sets])
        except ConfigError as e:
            raise ConfigError(f"{src}: [calibrate] (T_s = {ts}, T = {T}): {e}") from None

    pairs = [(float(ts), float(T)) for ts in cs.control_periods for T in cs.durations]
    cells = [(*c, *(cell_load(*c, [f"adaptation.enabled={on}"]) for on in ("false", "true")))
             for c in pairs]  # fmt: skip
    bound = B.configs(cell_load, cells, cs.bound_sources) if cs.bound_steps else {}
    others = {
        k: cfg for k, cfg in B.configs(cell_load, cells, B.SOURCES).items()
        if cfg.to_dict() != cells[k[0]][3].to_dict()
    }  # fmt: skip
    n_pred = cs.refine_cells * cs.keep * len(cs.seeds) * len(cs.etas)
    limits.check_members(src, max(cs.samples, n_pred), "[calibrate] samples")
    longest = max(cells, key=lambda c: c[2].N)
    limits.check(longest[2], members=cs.samples, log=False, repeats=len(cells), where=src)
    limits.check(
        longest[2], members=cs.keep, log=False, repeats=3 * cs.refine_steps * cs.refine_cells,
        where=src,
    )  # fmt: skip
    limits.check(longest[3], members=n_pred, log=False, where=src)
    n_bound = (cs.keep + cs.bound_starts) * len(cs.bound_delays)
    limits.check(longest[3], members=n_bound * (len(cs.seeds) + len(axes)), log=False, where=src)
    return Calibration(src, base_path, cs, axes, tuple(cells), raw, bound, others)


def _label(ts, T) -> str:
    return f"Ts{ts:g}_T{T:g}"


def _sweep(cal: Calibration, cfg: C.Config, ts, T, what: str, axes=None, samples=None):
    cs = cal.section
    return sweep.Sweep(
        source=f"{cal.source} [{what} T_s = {ts:g} s, T = {T:g} s]",
        base=cfg,
        axes=cal.axes if axes is None else axes,
        mode="random",
        chunk=cs.chunk,
        error_bound=cs.error_bound,
        samples=cs.samples if samples is None else samples,
        method="lhs",
        seed=cs.seed,
        heatmap=None,
        profile=None,
        raw=dict(cal.raw, cell=dict(control_period=ts, duration=T), stage=what),
    )


def misfit(m: np.ndarray, target) -> np.ndarray:
    """d = Σ_j log²(m_j / m*_j): (..., 3) -> (...); inf where a number is not positive."""
    m = np.asarray(m, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.log(m / np.asarray(target, float))
    d = np.sum(r**2, -1)
    return np.where(np.isfinite(d), d, np.inf)


def fits(m, target, tol) -> np.ndarray:
    return np.all(np.abs(np.asarray(m) / np.asarray(target) - 1.0) <= tol, -1)


def _numbers(table) -> np.ndarray:
    return np.stack([np.asarray(table[k], float) for k in NUMBERS], -1)


def search(cal: Calibration, out: Path, bar: Bar) -> list:
    """Step 1: one sweep per (T_s, T) cell; [{ts, T, values, numbers, d}]."""
    found = []
    for ts, T, fixed, _ in cal.cells:
        sw = _sweep(cal, fixed, ts, T, "search")
        values = sweep.members(sw)
        table = sweep.run_sweep(sw, out / "search" / _label(ts, T), values=values, bar=bar)
        m = _numbers(table)
        found.append(dict(ts=ts, T=T, values=values, numbers=m, d=misfit(m, cal.section.target)))
    return found


def _sigmoid_map(a: sweep.Axis):
    lo, hi = a.range
    width = hi - lo

    def to(v):
        u = np.clip((np.asarray(v, float) - lo) / width, 1e-6, 1 - 1e-6)
        return np.log(u / (1 - u))

    return to, lambda th: lo + width * jax.nn.sigmoid(th)


def refine(cal: Calibration, cfg: C.Config, ts, T, start: dict, bar: Bar | None = None) -> dict:
    """Step 2: Adam on d through the rollout, for every start member at once (one compilation
    per cell); the step of least d of each member is kept."""
    cs = cal.section
    sw = _sweep(cal, cfg, ts, T, "refine")
    pb = C.to_problem(cfg)
    maps = {a.name: _sigmoid_map(a) for a in cal.axes}
    k = len(next(iter(start.values())))
    target = jnp.asarray(cs.target, pb.q0.dtype)

    def numbers(theta, pb):
        values = {n: maps[n][1](th) for n, th in theta.items()}
        batch, varies = sweep.chunk_problem(pb, sw, values, np.arange(k))
        varying, fixed = eqx.partition(batch, varies)
        m = rollout.sweep(varying, fixed, log=False).metrics
        return jnp.stack([m.mse, m.smc_u, m.smc_w], -1)

    def loss(theta, pb):
        m = numbers(theta, pb)
        d = jnp.sum(jnp.log(m / target) ** 2, -1)
        return jnp.sum(d), (d, m)

    step = eqx.filter_jit(jax.value_and_grad(loss, has_aux=True))
    theta = {n: jnp.asarray(maps[n][0](v), pb.q0.dtype) for n, v in start.items()}
    kept = dict(
        d=np.full(k, np.inf), theta=jax.tree.map(np.asarray, theta), m=np.full((k, 3), np.nan)
    )
    bar = bar or Bar()
    bar.expect(cs.refine_steps + 1)

    def see(i, theta, loss, aux):  # each member's step of least d
        d, m = (np.asarray(x) for x in aux)
        better = np.isfinite(d) & (d < kept["d"])
        kept["d"] = np.where(better, d, kept["d"])
        kept["m"] = np.where(better[:, None], m, kept["m"])
        kept["theta"] = {n: np.where(better, np.asarray(theta[n]), kept["theta"][n]) for n in theta}
        bar.step(misfit=f"{np.min(kept['d']):.3g}")

    descend(lambda th, i: step(th, pb), theta, cs.refine_steps, cs.learning_rate, see)
    values = {n: np.asarray(maps[n][1](jnp.asarray(th))) for n, th in kept["theta"].items()}
    return dict(values=values, numbers=kept["m"], d=kept["d"])


def predict(cal: Calibration, cfg: C.Config, ts, T, values: dict, out: Path, bar: Bar, tag=""):
    """Step 3: the adaptive law on every refined protocol for every η and network seed (one
    sweep, in DIR/predict/<cell><tag>); its numbers (k, etas, seeds, 3)."""
    cs = cal.section
    seeds, etas = np.asarray(cs.seeds, float), np.asarray(cs.etas, float)
    k, E, S = len(next(iter(values.values()))), len(etas), len(seeds)
    axes = (
        *cal.axes,
        sweep.Axis("adaptation.eta", None, tuple(cs.etas), None, False),
        sweep.Axis("network.seed", None, tuple(cs.seeds), None, False),
    )
    vals = {n: np.repeat(np.asarray(v, float), E * S) for n, v in values.items()}
    vals["adaptation.eta"] = np.tile(np.repeat(etas, S), k)
    vals["network.seed"] = np.tile(seeds, k * E)
    sw = _sweep(cal, cfg, ts, T, "predict" + tag, axes=axes, samples=k * E * S)
    table = sweep.run_sweep(sw, out / "predict" / (_label(ts, T) + tag), values=vals, bar=bar)
    return _numbers(table).reshape(k, E, S, 3)


def _refined(cs, k: int, sources: int = 1) -> int:
    """The progress bar's pieces of one cell's refinement and prediction from k protocols,
    under `sources` Jacobian sources."""
    return (
        cs.refine_steps + 1 + sources * sweep.chunks(cs.chunk, k * len(cs.etas) * len(cs.seeds))
        + B.pieces(cs)
    )  # fmt: skip


def _others(cal: Calibration, c: int) -> list:
    """The sources of cell c's prediction beside the config's own."""
    return [s for s in B.SOURCES if (c, s) in cal.others]


def pieces(cal: Calibration) -> int:
    """The progress bar's pieces of `calibrate`: each search chunk, then the refinement steps
    and prediction chunks of each cell refined (a cell refined from fewer protocols, or none,
    steps what it does not run)."""
    cs = cal.section
    n = 1 + len(_others(cal, 0))
    refined = min(cs.refine_cells, len(cal.cells)) * _refined(cs, cs.keep, n)
    return len(cal.cells) * sweep.chunks(cs.chunk, cs.samples) + refined


def calibrate(cal: Calibration, out: Path, bar: Bar | None = None) -> dict:
    cs, bar = cal.section, bar or Bar()
    found = search(cal, out, bar)
    order = sorted(range(len(found)), key=lambda c: float(np.min(found[c]["d"])))
    protocols, bounds = [], {}
    for c in order[: cs.refine_cells]:
        f, n = found[c], 1 + len(_others(cal, c))
        if not np.isfinite(np.min(f["d"])):
            if bar.planned:
                bar.step(_refined(cs, cs.keep, n))
            continue
        best = np.argsort(f["d"])[: cs.keep]
        best = best[np.isfinite(f["d"][best])]
        if bar.planned:
            bar.step(_refined(cs, cs.keep, n) - _refined(cs, len(best), n))
        start = {n: v[best] for n, v in f["values"].items()}
        fixed, adaptive = cal.cells[c][2], cal.cells[c][3]
        r = refine(cal, fixed, f["ts"], f["T"], start, bar)
        pred = predict(cal, adaptive, f["ts"], f["T"], r["values"], out, bar)
        beside = {
            s: predict(cal, cal.others[(c, s)], f["ts"], f["T"], r["values"], out, bar, f"_{s}")
            for s in _others(cal, c)
        }
        if cs.bound_steps:
            maps = {a.name: _sigmoid_map(a) for a in cal.axes}
            sweep_of = lambda cfg, axes, f=f: _sweep(cal, cfg, f["ts"], f["T"], "bound", axes)  # noqa: E731
            found_b = B.bound(cal, c, r["values"], maps, sweep_of, bar)
            for s, ps in found_b.items():
                bounds.setdefault(s, []).extend(ps)
        protocols += [_protocol(cs, f, r, best, j, pred, beside) for j in range(len(best))]
    protocols.sort(key=lambda p: p["misfit"])
    return _result(cal, found, protocols, bounds)


def _protocol(cs, f: dict, r: dict, best, j: int, pred, beside: dict) -> dict:
    """Refined protocol j of a cell: its values, what the search found, its fixed-gain numbers
    and the adaptive law's PI (Eq. 67) under the cell's own source and each other."""
    fixed_m = r["numbers"][j]
    pi = (fixed_m - pred[j]) / fixed_m * 100.0  # Eq. 67, (etas, seeds, 3)
    by_source = {}
    for s, ps in beside.items():
        pi_s = (fixed_m - ps[j]) / fixed_m * 100.0
        by_source[s] = dict(adaptive=ps[j].tolist(), PI=pi_s.tolist(), **_spread(pi_s, cs.etas))
    return dict(
        control_period=f["ts"],
        duration=f["T"],
        values={n: float(v[j]) for n, v in r["values"].items()},
        searched=dict(
            values={n: float(v[best[j]]) for n, v in f["values"].items()},
            numbers=f["numbers"][best[j]].tolist(),
            misfit=float(f["d"][best[j]]),
        ),
        fixed=fixed_m.tolist(),
        misfit=float(r["d"][j]),
        fits=bool(fits(fixed_m, cs.target, cs.tolerance)),
        adaptive=pred[j].tolist(),
        PI=pi.tolist(),
        **_spread(pi, cs.etas),
        by_source=by_source,
    )


def _result(cal: Calibration, found: list, protocols: list, bounds: dict) -> dict:
    cs = cal.section
    cells = [
        dict(
            control_period=f["ts"],
            duration=f["T"],
            members=int(len(f["d"])),
            finite=int(np.isfinite(f["d"]).sum()),
            best_misfit=float(np.min(f["d"])),
            best_numbers=f["numbers"][int(np.argmin(f["d"]))].tolist(),
            fitting=int(fits(f["numbers"], cs.target, cs.tolerance).sum()),
        )
        for f in found
    ]
    own = cal.cells[0][3]
    return dict(
        source=cal.source,
        jacobian=label(own.adaptation.jacobian, own.network.inputs),
        summary=_summary(protocols, cs.etas),
        summary_by_source={
            s: _summary(
                [dict(p, **p["by_source"][s]) for p in protocols if s in p["by_source"]], cs.etas
            )
            for s in dict.fromkeys(s for p in protocols for s in p["by_source"])
        },
        target=list(cs.target),
        tolerance=cs.tolerance,
        etas=list(cs.etas),
        seeds=list(cs.seeds),
        axes=[dict(name=a.name, range=list(a.range), relative=a.relative) for a in cal.axes],
        cells=cells,
        protocols=protocols,
        fitting=sum(p["fits"] for p in protocols),
        paper_PI_mse=PAPER_PI[0],
        bound=B.summary(bounds, cs) if cs.bound_steps else None,
        bound_protocols=bounds,
    )


def _spread(pi: np.ndarray, etas) -> dict:
    """PI (etas, seeds, 3) -> mean, min and max over the seeds that stayed finite, the number
    of seeds that diverged at each η, and the least η whose mean PI(MSE) reaches the paper's
    59.18 % with no seed diverged (None if no η on the list does)."""
    ok = np.isfinite(pi)
    n = ok.sum(1)  # (etas, 3)
    mean = np.where(n > 0, np.where(ok, pi, 0.0).sum(1) / np.maximum(n, 1), np.nan)
    lo = np.where(n > 0, np.where(ok, pi, np.inf).min(1), np.nan)
    hi = np.where(n > 0, np.where(ok, pi, -np.inf).max(1), np.nan)
    diverged = (~ok[..., 0]).sum(1)
    hits = [float(e) for e, m, d in zip(etas, mean[:, 0], diverged) if d == 0 and m >= PAPER_PI[0]]
    return dict(
        PI_mean=mean.tolist(),
        PI_min=lo.tolist(),
        PI_max=hi.tolist(),
        diverged=diverged.tolist(),
        eta_reaching_paper=min(hits) if hits else None,
    )


def _summary(protocols: list, etas) -> list:
    """Per η, over the protocols that fit: the range of their mean PI (MSE, SMC_u, SMC_ω), the
    range over every seed, the diverged runs, and how many protocols reach 59.18 % there
    (mean PI(MSE) over the seeds, none of them diverged)."""
    fit = [p for p in protocols if p["fits"]]
    out = []
    for e, eta in enumerate(etas):
        row = dict(eta=float(eta), protocols=len(fit))
        if fit:
            mean = np.asarray([p["PI_mean"][e] for p in fit], float)  # (fits, 3), nan: all div.
            lo = np.asarray([p["PI_min"][e] for p in fit], float)
            hi = np.asarray([p["PI_max"][e] for p in fit], float)
            finite = np.isfinite(mean[:, 0])
            row.update(
                mean_min=np.min(mean[finite], 0).tolist() if finite.any() else None,
                mean_max=np.max(mean[finite], 0).tolist() if finite.any() else None,
                seed_min=np.min(lo[finite], 0).tolist() if finite.any() else None,
                seed_max=np.max(hi[finite], 0).tolist() if finite.any() else None,
                runs=int(sum(len(p["PI"][e]) for p in fit)),
                diverged=int(sum(p["diverged"][e] for p in fit)),
                reaching=int(
                    sum(p["diverged"][e] == 0 and p["PI_mean"][e][0] >= PAPER_PI[0] for p in fit)
                ),
            )
        out.append(row)
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class CalibrationResult(Result):
    """`wmrjax calibrate`'s result, DIR/calibration.json: `calibrate`'s record."""

    FILE = "calibration.json"
    source: str
    jacobian: str
    summary: list  # `_summary` over the protocols that fit
    summary_by_source: dict
    target: list
    tolerance: float
    etas: list
    seeds: list
    axes: list
    cells: list  # per (T_s, T) cell: its search
    protocols: list  # `_protocol` per refined protocol
    fitting: int
    paper_PI_mse: float
    bound: dict | None  # `bound.summary`, where the calibration asks for it
    bound_protocols: dict
    seconds: float
    figures: tuple = aside(())  # the figures it drew


def run(cal: Calibration, workdir: Path, quiet: bool = False, figure: Path | None = None):
    """`wmrjax calibrate`: DIR/calibration.json and DIR/calibration.md, the sweeps under
    DIR/search/ and DIR/predict/ (rerunning the same command resumes them)."""
    workdir = Path(workdir)
    for c, (ts, T, _, _) in enumerate(cal.cells):  # the sweeps' folders, before any runs
        cell = _label(ts, T)
        tags = ("", *(f"_{s}" for s in _others(cal, c)))
        for folder in (
            workdir / "search" / cell,
            *(workdir / "predict" / (cell + t) for t in tags),
        ):
            sweep.check_paths(folder, cal.source)
    t0 = time.perf_counter()
    with Bar("calibrate", quiet, total=pieces(cal)) as bar:
        res = calibrate(cal, workdir, bar)
    res = CalibrationResult(workdir=workdir, seconds=time.perf_counter() - t0, **res)
    res.write()
    io.write_text(workdir / "calibration.md", markdown(res.record()))
    written = []
    if len(cal.section.etas) > 1 and res.protocols:
        from .. import plots  # matplotlib, only when there is a figure to draw

        for path in [workdir / "calibration.png"] + ([figure] if figure else []):
            io.write_figure(path, plots.calibration_figure(res.record()))
            written.append(path)
    return dataclasses.replace(res, figures=tuple(written))


def report(res: CalibrationResult) -> str:
    figure = ", calibration.png" if res.workdir / "calibration.png" in res.figures else ""
    extra = "".join(f"; wrote {p}" for p in res.figures[1:])
    return markdown(res.record()) + (
        f"{res.seconds:.0f} s; wrote {res.workdir}/calibration.md, calibration.json"
        f"{figure}, search/, predict/{extra}"
    )
