"""`wmrjax predict --plant NAME`: does the identified model predict the closed loop on the plant?

1. The plant plays `wmrjax excite`'s sequence ([excite] of the settings file); its log is
   identified (`identify`, with the command limits it shows) into a velocity-input platform.
2. One protocol (the config) runs twice, on that model and on the plant, for fixed gains at
   the config's and at the best fixed gains for the model (`baseline.tuned_gains`, tuned on the
   model: what a user can tune without the robot), and for the adaptive law started from the
   config's gains at η × `ETAS` under every source an outside plant allows (the network's, the
   nominal model's, Eq. 52's; the exact one needs the true plant).
3. Each row: MSE and PI (Eq. 67, against the same gains held fixed) predicted and on the
   plant, and the verdict: the prediction holds where the MSE is within a factor of `FACTOR`
   and PI has the plant's sign (PI within ±1 point on both counts as the same sign, zero).
   A fixed row also states the band of the fit's bootstrap draws' MSE (`band_notes`).
With `--platform FILE` the model is that file's (`given`), and step 1 is not run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .. import io, plant
from ..config import PLATFORM_SECTIONS, Config
from ..jacobians import label
from ..metrics import PI
from ..progress import Bar
from . import excite, identify
from . import identify_pi as P
from .baseline import tuned_gains
from .result import Result
from .run import on_plant, simulate
from .table1 import fixed_variant, source_variant

ETAS = (1.0, 10.0, 100.0, 1000.0)
SOURCES = ("nn", "nominal", "analytic")  # those an outside plant allows
FACTOR = 1.5
POINTS = 1.0  # |PI| within a point: no change either way


def excitation_log(cfg: Config, name: str, ex, cmds: dict | None = None) -> dict:
    """The plant's response to the excitation (`cmds`, by default `excite.commands`):
    {t, u_ref, w_ref, u, w} (row k the sample at t_k, command k held over [t_k, t_k+1)), from
    rest at the config's initial pose."""
    cmds = excite.commands(ex) if cmds is None else cmds
    p = plant.load(name)(cfg)
    try:
        pose, vel = p.reset(np.asarray(cfg.sim.initial_pose))
        v = [vel]
        for u, w in zip(cmds["u_ref"][:-1], cmds["w_ref"][:-1]):
            pose, vel = p.apply(np.asarray([u, w]), ex.control_period)
            v.append(vel)
    finally:
        if hasattr(p, "close"):
            p.close()
    v = np.asarray(v, float)
    return dict(t=cmds["t"], u_ref=cmds["u_ref"], w_ref=cmds["w_ref"], u=v[:, 0], w=v[:, 1])


def identified(cfg: Config, fit: dict, path: Path) -> Config:
    """The config on the identified velocity-input platform, its firmware included (written to
    `path` as the platform.toml `wmrjax identify` writes): its command and acceleration limits,
    and a delay of one period where the log shows one (`[sim] control_delay`, at most 1); or on
    the pi platform, where `[identify] model = "pi"` fitted it (`identify_pi`)."""
    theta, limits = fit["step2"]["theta"], fit["limits"]
    sim = dataclasses.replace(cfg.sim, control_delay=min(fit["delay"], 1))
    if fit.get("pi") is not None:
        io.write_text(path, P.platform_toml(fit["pi"], limits, "the plant", path))
        return dataclasses.replace(P.on_config(cfg, fit["pi"], limits), sim=sim)
    io.write_text(path, identify.platform_toml(theta, "the plant", limits, path, fit["delay"],
                                               fit["envelope"], fit["wheel_accel"]))  # fmt: skip
    found = {k: float(v) for k, v in limits.items() if v is not None}
    if fit["wheel_accel"] is not None:
        found["wheel_accel"] = tuple(map(float, fit["wheel_accel"]))
    platform = dataclasses.replace(
        cfg.platform, kind="velocity_input", theta=tuple(map(float, theta)), **found
    )
    return dataclasses.replace(cfg, platform=platform, sim=sim)


def _with_gains(cfg: Config, K) -> Config:
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, gains=K))


def _eta(cfg: Config, s: float) -> Config:
    eta = tuple(x * s for x in cfg.adaptation.eta)
    return dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, eta=eta))


def runs(cfg: Config) -> list[tuple]:
    """(row name, config) of every run: the fixed gains, then each source at each η."""
    out = [("fixed", fixed_variant(cfg))]
    for src in SOURCES:
        for s in ETAS:
            out.append(
                (f"{label(src, cfg.network.inputs)}, η × {s:g}", _eta(source_variant(cfg, src), s))
            )
    return out


def verdict(pred: dict, real: dict) -> str:
    mse_ok = real["mse"] / FACTOR <= pred["mse"] <= FACTOR * real["mse"]
    if "PI" not in pred:
        return "the prediction holds" if mse_ok else "does not hold"
    same = np.sign(pred["PI"] if abs(pred["PI"]) > POINTS else 0.0) == np.sign(
        real["PI"] if abs(real["PI"]) > POINTS else 0.0
    )
    return "the prediction holds" if mse_ok and same else "does not hold"


def _identify(cfg: Config, name: str, ex, settings, workdir: Path, bar: Bar) -> tuple:
    """Step 1: (the config on the model identified from the plant's excitation, what was
    identified, its free runs over the held-out fifth and the validation sequence)."""
    log = identify.check_log("the plant's excitation", excitation_log(cfg, name, ex))
    other = excitation_log(cfg, name, ex, excite.validation_commands(ex))
    bar.step()
    other = dict(other, Ts=log["Ts"])
    body = (cfg.robot.mass, cfg.robot.wheel_radius, cfg.robot.half_axle)  # the config's
    settings = dataclasses.replace(settings, robot=body)
    fit = identify.identify(log, settings, "the plant's excitation", validate=other)
    bar.step()
    found = dict(theta=fit["step2"]["theta"], limits=fit["limits"], delay=fit["delay"],
                 wheel_accel=fit["wheel_accel"], envelope=fit["envelope"],
                 dead_zone=fit["dead_zone"], pi=fit.get("pi"))  # fmt: skip
    return identified(cfg, fit, Path(workdir) / "identified.toml"), found, fit


def given(model: Config, source: str) -> dict:
    """What `predict` says of a model it was given (`--platform`) rather than identified."""
    p = model.platform
    vi = p.kind == "velocity_input"
    limits = dict(u_max=p.u_max, w_max=p.w_max, du_max=p.du_max, dw_max=p.dw_max)
    limits = {k: v if np.isfinite(v) else None for k, v in limits.items()}
    none = dict(wheel_accel=None, envelope=None, dead_zone=None)
    return dict(source=source, kind=p.kind, theta=list(p.theta) if vi else None, limits=limits,
                delay=model.sim.control_delay, **none)  # fmt: skip


def predict(cfg: Config, name: str, ex, settings, workdir: Path, bar: Bar, gains=(), model=None,
            model_source: str | None = None) -> dict:  # fmt: skip
    """Steps 1-3 (module docstring); with `model`, that model in place of step 1's."""
    if model is None:
        model_cfg, found, fit = _identify(cfg, name, ex, settings, workdir, bar)
    else:
        bar.step(2)
        model_cfg, found, fit = model, given(model, model_source), {}
    tuned = tuple(tuned_gains(model_cfg)["gains"])
    bar.step()
    drawn = draws(model_cfg, fit)
    rows = []
    gain_sets = [("the config's gains", cfg.controller.gains), ("tuned on the model", tuned)]
    gain_sets += [(f"K = ({', '.join(f'{k:g}' for k in K)})", K) for K in gains]
    for gains_name, K in gain_sets:
        base_model, base_plant = {}, {}
        for row, true in runs(_with_gains(cfg, tuple(K))):
            c = _model_of(true, model_cfg)  # the controller's model: the identified one
            r = on_plant(c, name, plant_cfg=true)["metrics"]["mse"]  # on the plant as it is
            m = simulate(_delayed(c, model_cfg))["metrics"]["mse"]  # on that model
            bar.step()
            if row == "fixed":
                base_model, base_plant = m, r
                pred, real = dict(mse=m), dict(mse=r)
                if drawn:
                    pred["band"] = band([simulate(_delayed(_model_of(true, d), d))["metrics"]
                                         ["mse"] for d in drawn])  # fmt: skip
            else:
                pred = dict(mse=m, PI=PI(base_model, m))
                real = dict(mse=r, PI=PI(base_plant, r))
            rows.append(dict(gains=gains_name, K=list(K), run=row, predicted=pred, plant=real,
                             verdict=verdict(pred, real)))  # fmt: skip
    return dict(
        plant=name, config=cfg.source, identified=found,
        held_out=(fit.get("pi") or fit["step2"])["held_out"] if fit else None,
        validation=(fit.get("pi") or fit).get("validation"),
        rows=rows, holds=sum(r["verdict"] == "the prediction holds" for r in rows), n=len(rows),
    )  # fmt: skip


BAND = (0.05, 0.95)  # the quantiles of the bootstrap's predictions a fixed row states


def draws(model_cfg: Config, fit: dict) -> list[Config]:
    """The model at each of the fit's bootstrap draws (`identify_model.DRAWS`: the models the
    log supports about as well); none where the model was given, not identified."""
    if not fit:
        return []
    if fit.get("pi") is not None:
        pi = fit["pi"]
        return [P.on_config(model_cfg, dict(pi, params=dict(zip(P.NAMES, d))), fit["limits"])
                for d in pi["draws"]]  # fmt: skip
    p = model_cfg.platform
    return [dataclasses.replace(model_cfg, platform=dataclasses.replace(p, theta=tuple(d)))
            for d in fit["step2"]["draws"]]  # fmt: skip


def band(mse: list) -> dict:
    """The `BAND` quantiles of the draws' MSE (a draw that diverged counts as +∞), and how
    many diverged."""
    x = np.where(np.isfinite(mse), np.asarray(mse, float), np.inf)
    lo, hi = np.quantile(x, BAND, method="inverted_cdf")
    return dict(lo=float(lo), hi=float(hi), diverged=int(np.sum(~np.isfinite(x))), draws=len(x))


def _model_of(c: Config, model_cfg: Config) -> Config:
    """Run config c with the model's platform in place of its own: the sections a platform
    file sets (`config.PLATFORM_SECTIONS`: [platform], [robot], [velocity_loop])."""
    return dataclasses.replace(c, **{s: getattr(model_cfg, s) for s in PLATFORM_SECTIONS})


def _delayed(c: Config, model_cfg: Config) -> Config:
    """c with the identified model's delay, which only the simulation needs."""
    return dataclasses.replace(c, sim=dataclasses.replace(
        c.sim, control_delay=model_cfg.sim.control_delay))  # fmt: skip


def markdown(res: dict) -> str:
    found = res["identified"]
    pi = found.get("pi")
    kept = found["limits"] if not pi else P.limits_kept(pi, found["limits"])
    lim = ", ".join(f"{k} = {v:.3g}" for k, v in kept.items() if v)
    if found.get("wheel_accel") and not pi:
        a_u, a_w = found["wheel_accel"]
        lim += f"{', ' if lim else ''}torque-limited wheels (a_u, a_ω) = ({a_u:.3g}, {a_w:.3g})"
    shown = (
        ", θ = ({})".format(", ".join(f"{x:.4g}" for x in found["theta"])) if found["theta"] else ""
    )
    if pi:  # the pi platform: its fitted parameters (θ was only its start)
        shown = ", the pi platform: " + ", ".join(f"{k} {v:.4g}" for k, v in pi["params"].items())
    model = (
        "the model identified from the plant's excitation" if "source" not in found
        else f"the model of {found['source']} (given, not identified: {found['kind']})"
    )  # fmt: skip
    lines = [
        f"Prediction against the plant `{res['plant']}` ({res['config']}): {model}"
        + shown
        + (f", {lim}" if lim else "")
        + (f", a delay of {found['delay']} period(s)" if found["delay"] else "")
        + f"; it holds in {res['holds']} of {res['n']} rows "
        f"(MSE within × {FACTOR:g} and PI of the plant's sign, ±{POINTS:g} point counted as "
        "none).",
        "",
        _free_run("the held-out fifth of the excitation", res["held_out"]),
        _free_run("the validation sequence (large-signal blocks only)", res.get("validation")),
        *(f"- {w}" for w in identify._dead_zone(res["identified"])),
        *(f"- {w}" for w in band_notes(res["rows"])),
        "",
        "| gains | run | MSE predicted [m²] | its band [m²] | MSE on the plant [m²] "
        "| PI predicted | PI on the plant | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in res["rows"]:
        p, q = r["predicted"], r["plant"]
        pi = (f"{p['PI']:.1f} %", f"{q['PI']:.1f} %") if "PI" in p else ("—", "—")
        lines.append(f"| {r['gains']} | {r['run']} | {p['mse']:.4g} | {_band(p.get('band'))} | "
                     f"{q['mse']:.4g} | {pi[0]} | {pi[1]} | {r['verdict']} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _band(b: dict | None) -> str:
    if b is None:
        return "—"
    return f"{b['lo']:.3g} – {'diverges' if b['hi'] is None else format(b['hi'], '.3g')}"


def band_notes(rows: list) -> list[str]:
    """What the bootstrap's band says of each fixed row: the plant more than × `FACTOR` beyond
    both of its ends (the middle `BAND` of the models the log supports all miss the plant: the
    model class, not the sampling error, is wrong there), or ends more than × `FACTOR`² apart
    (no one value is within × `FACTOR` of all of it: the log does not pin the prediction
    down)."""
    out = []
    for r in rows:
        b = r["predicted"].get("band")
        if b is None:
            continue
        real, hi = r["plant"]["mse"], np.inf if b["hi"] is None else b["hi"]
        span = f"{_band(b)} m², {BAND[0]:.0%}–{BAND[1]:.0%} of {b['draws']} draws"
        far = real < b["lo"] / FACTOR or real > FACTOR * hi
        if far:
            out.append(f"{r['gains']}: none of the middle {BAND[1] - BAND[0]:.0%} of the "
                       "models the log supports predicts the plant's fixed-gain MSE "
                       f"{real:.4g} m² within × {FACTOR:g} (the fit's bootstrap gives {span}): "
                       "what is wrong is the model class, not the fit's sampling error; a "
                       "longer log of the same kind will not help")  # fmt: skip
        elif hi > FACTOR**2 * b["lo"]:
            out.append(f"{r['gains']}: the fit's bootstrap predicts a fixed-gain MSE of {span}, "
                       f"wider than × {FACTOR:g} either way: the log does not pin the "
                       "prediction down")  # fmt: skip
    return out


def _free_run(what: str, fit: dict | None) -> str:
    if fit is None:
        return ""
    rms = [f"{fit[ch]['of_rms']:.0%}" if "of_rms" in fit[ch] else "—" for ch in ("u", "w")]
    return (f"- the model run free over {what}: u RMSE {fit['u']['rmse']:.3g} m/s ({rms[0]} of "
            f"its RMS), ω RMSE {fit['w']['rmse']:.3g} rad/s ({rms[1]})")  # fmt: skip


def pieces(gains=()) -> int:
    return 3 + (2 + len(gains)) * (1 + len(SOURCES) * len(ETAS))


@dataclasses.dataclass(frozen=True)
class PredictSpec:
    """What `wmrjax predict` runs: the config, the plant, the excitation and identification
    settings, extra gain sets, and a given model (`--platform`) in place of identifying one."""

    cfg: Config
    plant: str
    excite: object  # identify_settings.ExciteSection
    identify: object  # identify_settings.IdentifySection
    gains: tuple = ()
    model: Config | None = None
    model_source: str | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class PredictResult(Result):
    """`wmrjax predict`'s result, DIR/predict.json: `predict`'s record."""

    FILE = "predict.json"
    plant: str
    config: str
    identified: dict  # the model: kind, θ, limits, delay, envelope (`given` where given)
    held_out: dict | None  # the fit on the log's held-out part
    validation: dict | None  # the fit on the validation sequence
    rows: list  # per gain set and run: predicted and measured MSE and PI, and the verdict
    holds: int
    n: int


def run(spec: PredictSpec, workdir: Path, quiet: bool = True) -> PredictResult:
    """Write DIR/predict.json, DIR/predict.md and DIR/identified.toml (the identified model;
    none where the model is given)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    with Bar("predict", quiet, total=pieces(spec.gains)) as bar:
        res = predict(spec.cfg, spec.plant, spec.excite, spec.identify, workdir, bar, spec.gains,
                      spec.model, spec.model_source)  # fmt: skip
    out = PredictResult(workdir=workdir, **res)
    out.write()
    io.write_text(workdir / "predict.md", markdown(res))
    return out


def report(res: PredictResult) -> str:
    return markdown(res.record()) + (
        f"\nwrote {res.workdir}/predict.md, predict.json, identified.toml"
    )
