"""`wmrjax identify LOG`: θ1 … θ6 of the velocity-input model (docs/MODEL.md §Platforms) fitted
to a log of a robot, ready for every study.

1. Linear least squares on the model's regression form over each hold interval [t_k, t_k+1),
   where the command is known exactly:  θ1 u̇ − θ3 ω² + θ4 u = u_ref,  θ2 ω̇ + θ5 u ω + θ6 ω = ω_ref,
   with u and ω smoothed by a Savitzky–Golay filter (`[identify] smooth` samples each side, a
   quadratic), u̇ their difference over the interval and u, ω its midpoint values.
2. Refinement by Adam on the simulated-response error over windows of the log, each simulated
   from its measured first velocity under the logged commands through the same RK4 period the
   platform uses (`platform.VelocityInput`), differentiated with `jax.value_and_grad`; the best
   step is kept, step 1 included, so it is never worse than step 1.
The last fifth of the log is held out: the model runs free over it from its first measured
velocity.  θ's uncertainty is the Gauss–Newton covariance of step 2 with independent residuals
(a lower bound where the noise is coloured); a command limit the log shows is fitted too.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import io, limits
from ..config import ConfigError
from ..descent import descend
from . import identify_firmware as F
from . import identify_pi as P
from .identify_model import (
    DRAWS,
    NONE,
    disagree,
    least_squares,
    loss,
    residuals,
    scale,
    simulate,
    uncertainty,
    window_samples,
    windows,
)
from .identify_settings import IdentifySection, IdentifySpec, load_settings
from .result import Result, optional

COLUMNS = ("t", "u_ref", "w_ref", "u", "w")
NAMES = ("θ1", "θ2", "θ3", "θ4", "θ5", "θ6")
UNITS = ("s", "s", "m s", "1", "s/m", "1")
SPACING = 0.01  # a log's time steps may differ from their median by this share, no more
MIN_SAMPLES = 100
ILL = 1e4  # a regression whose condition number passes this does not excite the model enough
MAX_SPEED = 1e3  # |u|, |ω| and their commands beyond this [m/s, rad/s]: a glitch, not a robot
MIN_CHANGES = 10  # a command that changes fewer times than this does not excite the model
MAX_LOG_BYTES = 2**30


def load_identify(path: Path | None) -> IdentifySection:
    """[identify] of an identification file (none: the defaults); [excite] is checked too."""
    return load_settings(path)[1]


def read_log(path: Path) -> dict:
    """{t, u_ref, w_ref, u, w} (and x, y, theta where given) of a CSV log or a run folder,
    checked: one line naming the file and what was expected otherwise."""
    path = Path(path)
    if path.is_dir():
        return check_log(path, _run_folder(path))
    if path.exists() and not path.is_file():  # a FIFO or a device: never opened
        raise ConfigError(f"{path}: not a regular file (expected a CSV log)")
    if path.is_file() and path.stat().st_size > MAX_LOG_BYTES:
        raise ConfigError(
            f"{path}: {path.stat().st_size / 2**20:.0f} MiB (expected a CSV log of at most "
            f"{MAX_LOG_BYTES // 2**20} MiB)"
        )
    try:  # utf-8-sig: a spreadsheet's byte-order mark before the header is read as nothing
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = [r for r in csv.reader(f) if any(c.strip() for c in r)]  # blank lines skipped
    except (OSError, UnicodeError) as e:
        raise ConfigError(f"{path}: cannot read the log ({e.__class__.__name__})") from None
    except csv.Error as e:
        raise ConfigError(f"{path}: not a CSV log ({e})") from None
    if not rows:
        raise ConfigError(f"{path}: empty (expected a header naming {','.join(COLUMNS)})")
    head = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS if c not in head]
    if missing:
        raise ConfigError(
            f"{path}: missing column(s) {', '.join(missing)} (expected a header naming at "
            f"least {','.join(COLUMNS)}; x,y,theta optional)"
        )
    wanted = [c for c in (*COLUMNS, "x", "y", "theta") if c in head]
    data = {c: [] for c in wanted}
    for n, row in enumerate(rows[1:], 2):
        try:
            vals = [float(row[head.index(c)]) for c in wanted]
        except (ValueError, IndexError):
            raise ConfigError(f"{path}: row {n}: expected a number in each of {wanted}") from None
        for c, v in zip(wanted, vals):
            data[c].append(v)
    return check_log(path, {c: np.asarray(v, float) for c, v in data.items()})


def _run_folder(path: Path) -> dict:
    run = io.read_run(path)
    log = run["log"]
    s, v = np.asarray(log["s"], float), np.asarray(log["v_c"], float)
    return dict(
        t=np.asarray(log["t"], float),
        u_ref=v[:, 0],
        w_ref=v[:, 1],
        u=s[:, 3],
        w=s[:, 4],
        x=s[:, 0],
        y=s[:, 1],
        theta=s[:, 2],
    )


def check_log(path, d: dict) -> dict:
    """The log `d` ({t, u_ref, w_ref, u, w, …} arrays) with its T_s, or a ConfigError naming
    `path` and what is wrong: a NaN, too few samples, t not increasing or not evenly sampled,
    or a constant command."""
    n = len(d["t"])
    bad = ~np.all([np.isfinite(d[c]) for c in d], axis=0) if n else np.zeros(0, bool)
    if bad.any():
        raise ConfigError(f"{path}: sample {int(np.argmax(bad)) + 1} is not finite (NaN or inf)")
    for c in COLUMNS[1:]:  # a glitch or a unit slip, far beyond any wheeled robot
        big = np.abs(d[c]) > MAX_SPEED
        if big.any():
            k = int(np.argmax(big))
            raise ConfigError(
                f"{path}: sample {k + 1}: {c} = {d[c][k]:g} (expected |{c}| ≤ {MAX_SPEED:g} "
                "m/s or rad/s: a glitch, or a column in other units?)"
            )
    if n < MIN_SAMPLES:
        raise ConfigError(
            f"{path}: {n} samples: too short for the model (expected at least {MIN_SAMPLES})"
        )
    dt = np.diff(d["t"])
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ConfigError(
            f"{path}: t is not increasing at sample {k + 2} ({d['t'][k]:g} then {d['t'][k + 1]:g})"
        )
    Ts = float(np.median(dt))
    off = float(np.max(np.abs(dt - Ts)) / Ts)
    if off > SPACING:
        raise ConfigError(
            f"{path}: t is not evenly sampled: steps of {dt.min():g} … {dt.max():g} s, up to "
            f"{off:.1%} from the median T_s = {Ts:g} s (expected within {SPACING:.0%})"
        )
    for c in ("u_ref", "w_ref"):
        changes = int(np.count_nonzero(np.diff(d[c])))
        if changes == 0:
            raise ConfigError(
                f"{path}: {c} is constant (expected a varying command: wmrjax excite writes one)"
            )
        if changes < MIN_CHANGES:
            raise ConfigError(
                f"{path}: {c} changes {changes} times (expected a command that varies, at least "
                f"{MIN_CHANGES} changes: wmrjax excite writes one)"
            )
    for c in ("u", "w"):
        if np.ptp(d[c]) == 0:
            raise ConfigError(f"{path}: {c} is constant: the robot did not respond to the commands")
    return dict(d, Ts=Ts)


def refine(theta0, log: dict, split: int, spec: IdentifySection, accel=NONE) -> dict:
    """Step 2 on the windows of the first `split` samples: the best θ of Adam's steps (θ0, step
    1's, counts), its loss, θ0's loss, θ's standard deviations, Gauss–Newton and by a block
    bootstrap over the windows, and `DRAWS` of the bootstrap's θ (`identify_model.uncertainty`);
    `accel`: the torque-limited wheels, if any."""
    W = window_samples(spec.window, log["Ts"])
    v0, cmds, meas = windows(log, 0, split, W)
    sc = scale(log, split)
    n, Ts, acc = spec.substeps, log["Ts"], jnp.asarray(accel, float)
    theta0 = jnp.asarray(theta0, float)
    size = jnp.abs(theta0) + 0.01  # each θ moves in units of its own size (θ3, θ5 are near 0)

    @eqx.filter_jit
    def value_and_grad(z):
        def of(z):
            return loss(theta0 + size * z, v0, cmds, meas, sc, Ts, n, acc), None

        return jax.value_and_grad(of, has_aux=True)(z)

    first = float(loss(theta0, v0, cmds, meas, sc, Ts, n, acc))
    kept = dict(theta=theta0, loss=first)

    def see(i, z, value, aux):  # the step of least finite loss, θ0 included
        if np.isfinite(float(value)) and float(value) < kept["loss"]:
            kept.update(theta=theta0 + size * z, loss=float(value))

    z0 = jnp.zeros_like(theta0)
    descend(lambda z, i: value_and_grad(z), z0, spec.steps, spec.learning_rate, see)
    best, best_loss = kept["theta"], kept["loss"]
    r = residuals(best, v0, cmds, meas, sc, Ts, n, acc)
    J = jax.jacfwd(lambda th: residuals(th, v0, cmds, meas, sc, Ts, n, acc))(best)
    B = int(v0.shape[0])
    u = uncertainty(np.asarray(J).reshape(B, -1, len(NAMES)), np.asarray(r).reshape(B, -1))
    return dict(
        theta=np.asarray(best).tolist(),
        loss=best_loss,
        loss_step1=first,
        std=u["std"].tolist(),
        std_bootstrap=u["std_bootstrap"].tolist(),
        draws=(np.asarray(best) + u["steps"][:DRAWS]).tolist(),
        windows=B,
        window_samples=W,
    )


def held_out(theta, log: dict, split: int, n: int, fw=None) -> dict:
    """The model (with its firmware `fw`) run free over the held-out samples [split, N) from
    the first one's measured velocity (`identify_firmware.free_run`)."""
    return F.free_run(theta, log, fw or F.Firmware(), split, n)


def identify(log: dict, spec: IdentifySection, source: str = "the log", validate=None) -> dict:
    """The firmware the log supports (`identify_firmware.firmware`: command limits,
    acceleration limits and a delay, with θ profiled out by step 1), then steps 1 and 2 on the
    setpoint it gives.  A step 1 that no robot gives (`check_model`) is refused before step 2
    simulates it.  `validate`: a second log, of another kind, that the model runs free over."""
    split = int(len(log["t"]) * 4 // 5)

    def fit(fw):
        a = F.acted(log, fw)
        ls = least_squares({k: (v[:split] if isinstance(v, np.ndarray) else v)
                            for k, v in a.items()}, spec.smooth)  # fmt: skip
        check_model(source, ls["theta"])
        return ls, refine(ls["theta"], a, split, spec, fw.accel)

    fw, shift, shifts = F.firmware(log, split, spec)
    ls, ref = fit(fw)
    wheels = F.wheel_limits(ref["theta"], log, fw, split, spec)
    if wheels != fw:
        fw = wheels
        ls, ref = fit(fw)
    n = spec.substeps
    return dict(
        limits=fw.limits(), delay=fw.delay, wheel_accel=fw.wheel_accel,
        shifts={str(d): x for d, x in shifts.items()},
        misaligned=shift < 0,
        Ts=log["Ts"], samples=len(log["t"]), held_out_from=float(log["t"][split]),
        envelope=F.envelope(log),
        dead_zone=F.dead_zone(log, fw, split, spec.smooth),
        feedback=F.feedback(log),
        step1=dict(ls, held_out=_fit(held_out(ls["theta"], log, split, n, fw))),
        step2=dict(ref, held_out=_fit(curves := held_out(ref["theta"], log, split, n, fw))),
        validation=None if validate is None else _fit(F.free_run(ref["theta"], validate, fw, 0, n)),
        pi=None if spec.model != "pi" else P.identified(log, fw, split, spec, ref["theta"],
                                                         validate),
        curves=curves,
        ill=max(ls["cond_u"], ls["cond_w"]) > ILL,
    )  # fmt: skip


def _fit(h: dict) -> dict:
    return {ch: h[ch] for ch in ("u", "w")}


def platform_toml(
    theta,
    source: str,
    limits: dict | None = None,
    path="platform.toml",
    delay: int = 0,
    envelope: dict | None = None,
    wheel_accel=None,
) -> str:
    """The identified platform, its command and acceleration limits included, as a file every
    command that reads a config takes with `--platform` (`path`: where it is written, for the
    comment); the delay is stated in its comments, the envelope the log explored in both."""
    vals = ", ".join(f"{x:.6g}" for x in theta)
    found = "".join(f"{k} = {v:.4g}\n" for k, v in (limits or {}).items() if v is not None)
    if wheel_accel is not None:
        found += f"wheel_accel = [{wheel_accel[0]:.4g}, {wheel_accel[1]:.4g}]\n"
    if envelope:
        found += "envelope = [{u:.4g}, {w:.4g}, {du:.4g}, {dw:.4g}]\n".format(**envelope)
    notes = ""
    if delay:
        more = " (at most 1 is modelled)" if delay > 1 else ""
        notes += (f"# The log shows a control delay of {delay} period(s): run with --set "
                  f"sim.control_delay={min(delay, 1)}{more}\n")  # fmt: skip
    if envelope:
        notes += ("# The log explored |u| ≤ {u:.3g} m/s, |ω| ≤ {w:.3g} rad/s, |u̇| ≤ {du:.3g} "
                  "m/s², |ω̇| ≤ {dw:.3g} rad/s²: the model is untested beyond.\n"
                  ).format(**envelope)  # fmt: skip
    return (
        f"# The velocity-input model identified from {source} by `wmrjax identify`\n"
        "# (identify.json holds the fit and the uncertainty), with the command and acceleration\n"
        f"# limits the log shows.  Use it as: wmrjax table1 --platform {path}\n{notes}"
        f'[platform]\nkind = "velocity_input"\ntheta = [{vals}]\n{found}'
    )


def check_sizes(path, log: dict, spec: IdentifySection) -> None:
    """Refuse, before any computation, a log whose fitted part holds no window of step 2, or
    whose simulation would take more substeps than the machine can run."""
    split, W = int(len(log["t"]) * 4 // 5), max(2, round(spec.window / log["Ts"]))
    if split - W < 1:
        raise ConfigError(
            f"{path}: its fitted part ({split} samples, the first four fifths) is shorter than "
            f"one window of step 2 ([identify] window = {spec.window:g} s, {W} samples): "
            "expected a longer log or a shorter window"
        )
    substeps = len(log["t"]) * spec.substeps * (spec.steps + 110)  # steps, grids, checks
    if substeps > limits.MAX_SUBSTEPS:
        raise ConfigError(
            f"{path}: {substeps:.3g} substeps of simulation ([identify] substeps × steps × "
            f"samples; expected at most {limits.MAX_SUBSTEPS:.0e})"
        )


def check_model(source: str, theta) -> None:
    """Refuse a fit that no velocity-controlled robot gives: a time constant θ1 or θ2 that is
    not positive, or a negative damping θ4 or θ6 (the model's u and ω would run away)."""
    bad = [(i, "a time constant that is not positive") for i in (0, 1) if not theta[i] > 0]
    bad += [(i, "a negative damping") for i in (3, 5) if theta[i] < 0]
    for i, what in bad[:1]:
        raise ConfigError(
            f"{source}: the fit gives {NAMES[i]} = {theta[i]:.3g} {UNITS[i]}, {what}: no "
            "velocity-controlled robot gives this log (is u or ω logged with the wrong sign, or "
            "are columns swapped?); nothing was written"
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class IdentifyResult(Result):
    """`wmrjax identify`'s result, DIR/identify.json: `identify`'s record (platform.toml holds
    the model it fitted)."""

    FILE = "identify.json"
    limits: dict
    delay: int
    wheel_accel: list | None
    shifts: dict  # shift -> windows' loss, −1, 0, +1 samples
    misaligned: bool
    Ts: float
    samples: int
    held_out_from: float
    envelope: dict
    dead_zone: dict | None
    step1: dict  # least squares: θ, condition numbers, held-out fit
    step2: dict  # simulated response: θ, σ, bootstrap σ, held-out fit, losses
    validation: dict | None
    ill: bool
    source: str
    validated: str | None = None  # the validation log
    pi: dict | None = optional()  # the pi platform's fit, with [identify] model = "pi"
    feedback: dict | None = optional()  # per channel: the velocities' share of the next command


def run(spec: IdentifySpec, workdir: Path) -> IdentifyResult:
    """Write DIR/platform.toml, DIR/identify.json and DIR/identify.png."""
    from .. import plots

    try:
        res = identify(spec.log, spec.settings, spec.source, spec.validate)
    except np.linalg.LinAlgError as e:
        raise ConfigError(
            f"{spec.source}: the log does not determine the model ({e}): expected a log of "
            "the robot's response to a varying command (wmrjax excite writes one)"
        ) from None
    check_model(spec.source, res["step2"]["theta"])
    curves = res.pop("curves")
    out = IdentifyResult(workdir=Path(workdir), source=spec.source,
                         validated=spec.validate_source, **res)  # fmt: skip
    fig = plots.identify_figure(
        np.asarray(curves["t"]), np.asarray(curves["measured"]), np.asarray(curves["simulated"])
    )
    toml = platform_toml(out.step2["theta"], out.source, out.limits, out.workdir / "platform.toml",
                         out.delay, out.envelope, out.wheel_accel)  # fmt: skip
    if out.pi is not None:
        toml = P.platform_toml(out.pi, out.limits, out.source, out.workdir / "platform.toml")
    out.workdir.mkdir(parents=True, exist_ok=True)
    io.write_text(out.workdir / "platform.toml", toml)
    out.write()
    io.write_figure(out.workdir / "identify.png", fig)
    return out


def report(res: IdentifyResult) -> str:
    s1, s2 = res.step1, res.step2
    lines = [
        f"{res.source}: {res.samples} samples every {res.Ts:g} s; the last fifth "
        f"(t ≥ {res.held_out_from:g} s) held out"
    ]
    if Path(res.source).is_dir():
        lines.append(
            "warning: a run folder holds closed-loop commands, which excite u ω and the command "
            "limits little: θ5 and any limit are poorly determined (wmrjax excite writes a "
            "sequence that excites them)"
        )
    elif res.feedback and max(res.feedback.values()) > F.FEEDBACK:
        lines.append(
            f"warning: the log's commands follow its velocities, which explain "
            f"{res.feedback['u']:.0%} of the next u command and {res.feedback['w']:.0%} of the "
            f"next ω command beyond the commands' own past (an open-loop sequence leaves under "
            f"{F.FEEDBACK:.0%}): a closed-loop log, whose commands correlate with the noise and "
            "the disturbances the velocities carry, so θ and any limit it shows are biased "
            "(wmrjax excite writes an open-loop sequence)"
        )
    if res.ill:
        lines.append(
            f"warning: the log does not excite the model enough (condition numbers "
            f"{s1['cond_u']:.3g}, {s1['cond_w']:.3g} > {ILL:g}): θ is poorly determined; "
            "wmrjax excite writes a sequence that does"
        )
    lines += _timing(res) + _dead_zone(res.dead_zone)
    lines.append("  θ      unit   step 1 (least squares)   step 2 (simulated response) ± 1 σ "
                 "(Gauss–Newton, a lower bound; block bootstrap over the windows)")  # fmt: skip
    for i, (name, unit) in enumerate(zip(NAMES, UNITS)):
        lines.append(
            f"  {name:<6} {unit:<6} {s1['theta'][i]:>12.5g}   "
            f"{s2['theta'][i]:>16.5g} ± {s2['std'][i]:.2g}; ± {s2['std_bootstrap'][i]:.2g}"
        )
    lines += disagree(s2["std"], s2["std_bootstrap"], NAMES)
    for tag, s in (("step 1", s1), ("step 2", s2)):
        h = s["held_out"]
        lines.append(
            f"  held out, {tag}: u RMSE {h['u']['rmse']:.3g} m/s ({h['u']['explained']:.1%} of "
            f"its variance), ω RMSE {h['w']['rmse']:.3g} rad/s ({h['w']['explained']:.1%})"
        )
    lines += _validation(res)
    lines += P.report_lines(res.pi)
    lines.append(f"  windows' loss: step 1 {s2['loss_step1']:.4g}, step 2 {s2['loss']:.4g}")
    lim = {k: v for k, v in res.limits.items() if v is not None}
    if res.wheel_accel:
        lim["wheel_accel (a_u, a_ω)"] = res.wheel_accel
    if lim:
        lines.append(
            "  the log shows firmware limits, θ fitted on the setpoint they give: "
            + ", ".join(f"{k} = {_num(v)}" for k, v in lim.items())
        )
    lines.append(f"wrote {res.workdir}/platform.toml, identify.json, identify.png")
    return "\n".join(lines)


def _num(v) -> str:
    return f"({v[0]:.3g}, {v[1]:.3g})" if isinstance(v, (tuple, list)) else f"{v:.3g}"


def _timing(res: IdentifyResult) -> list[str]:
    sh = {int(d): x for d, x in res.shifts.items()}
    if res.misaligned:
        return [
            f"warning: the commands shifted one sample earlier fit better (windows' loss "
            f"{sh[-1]:.4g} against {sh[0]:.4g}): the velocities respond to each command a row "
            "before it is sent, a timing slip (its commands logged a row late or its velocities "
            "a row early; expected row k the sample at t_k and command k held over "
            "[t_k, t_k+1)); θ was fitted to the log as it is"
        ]
    if res.delay:
        return [
            f"  the log shows a control delay of {res.delay} period(s) (windows' loss "
            f"{sh[res.delay]:.4g} against {sh[0]:.4g} without): θ fitted with it; a log whose "
            "velocities are logged a row late looks the same"
        ]
    return []


def _dead_zone(found: dict | None) -> list[str]:
    out = []
    for ch, unit in (("u", "m/s"), ("w", "rad/s")):
        d = (found or {}).get(ch)
        if d:
            less = "less" if d["share"] > 0 else "more"
            out.append(
                f"warning: {'uω'[ch == 'w']}'s small commands (|{ch}_ref| ≤ {d['below']:.3g} "
                f"{unit}) move the robot {abs(d['share']):.0%} {less} "
                f"than the model says ({d['z']:.0f} standard errors): a dead zone or static "
                "friction the model lacks, which biases θ; motion near the reference is not "
                "predicted"
            )
    return out


def _validation(res: IdentifyResult) -> list[str]:
    v = res.validation
    if v is None:
        return ["  the held-out part is the same kind of signal as the fit: --validate LOG2 "
                "checks the model on another kind"]  # fmt: skip
    return [
        f"  validation on {res.validated}, run free: u RMSE {v['u']['rmse']:.3g} m/s "
        f"({v['u']['of_rms']:.0%} of its RMS), ω RMSE {v['w']['rmse']:.3g} rad/s "
        f"({v['w']['of_rms']:.0%})"
    ]


def synthetic_log(
    theta,
    commands: dict,
    n: int = 10,
    noise=(0.0, 0.0),
    seed: int = 0,
    limits=(None, None),
    firmware: F.Firmware | None = None,
) -> dict:
    """A log of the velocity-input model with θ under `commands` ({t, u_ref, w_ref}, as
    `excite.commands` gives), from rest, with Gaussian measurement noise of std (σ_u, σ_ω) and
    the robot's firmware (default: clipping its commands at `limits`) acting on them (the log
    keeps the commands it was sent): the planted truth that `identify` is tested on."""
    t = np.asarray(commands["t"], float)
    sent = np.stack([commands["u_ref"], commands["w_ref"]], 1)
    fw = firmware or F.Firmware(u_max=limits[0], w_max=limits[1])
    rest = np.zeros(len(t))
    a = F.acted(dict(commands, u=rest, w=rest, Ts=float(t[1] - t[0])), fw)
    c = np.stack([a["u_ref"], a["w_ref"]], 1)
    v = np.asarray(simulate(jnp.asarray(theta, float), jnp.zeros(2), jnp.asarray(c[:-1]),
                            float(t[1] - t[0]), n, jnp.asarray(fw.accel, float)))  # fmt: skip
    v = v + np.random.default_rng(seed).normal(size=v.shape) * np.asarray(noise)[None]
    return dict(t=t, u_ref=sent[:, 0], w_ref=sent[:, 1], u=v[:, 0], w=v[:, 1])
