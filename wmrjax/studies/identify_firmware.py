"""What a robot's firmware does to its commands before its velocity loop acts on them, as
`wmrjax identify` fits it beside θ (docs/MODEL.md §Platforms): a control delay of 0–3
periods, the command limits u_max, ω_max, and the setpoint's acceleration limits du_max, dω_max
(`platform.AbstractPlatform.ramp`).

All three act on the commands alone, so the setpoint the loop acted on (`acted`) is computed
from the log's commands and its first velocity, and θ is then fitted to it as to any log.
Each is kept only where the log supports it: the windows' loss falls below `SUPPORT` × its
value without it, and (a limit) it binds in at least `BINDS` samples of the fitted part.
A shift of −1 fitting best is no delay but a log whose velocities lag its commands.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import jax.numpy as jnp
import numpy as np

from ..metrics import motion
from .identify_model import (
    NONE,
    log_loss,
    regressors,
    scale,
    simulate,
    solve,
    window_samples,
)

SUPPORT = 0.99  # a delay or a limit is kept where it cuts the windows' loss by 1 %
BINDS = 10  # … and a limit binds in at least this many samples
SHIFTS = (-1, 0, 1, 2, 3)  # delays tried; −1: a timing misalignment, never a delay
GRID = 25
DEAD = 0.1  # small commands whose regression residual is this share of them …
DEAD_Z = 5.0  # … at this many standard errors: a dead zone (`dead_zone`)


@dataclass(frozen=True)
class Firmware:
    """What the fit found: None where the log shows no limit."""

    delay: int = 0
    u_max: float | None = None
    w_max: float | None = None
    du_max: float | None = None
    dw_max: float | None = None
    wheel_accel: tuple | None = None  # (a_u, a_ω) of torque-limited wheels

    def limits(self) -> dict:
        return dict(u_max=self.u_max, w_max=self.w_max, du_max=self.du_max, dw_max=self.dw_max)

    @property
    def accel(self) -> tuple:
        return NONE if self.wheel_accel is None else self.wheel_accel


def acted(log: dict, fw: Firmware) -> dict:
    """The log with its commands replaced by the setpoint the loop acted on: command k − delay
    (the first one before it), clipped to the command limits, then moved from the last setpoint
    by at most (du_max, dω_max) T_s, from the log's first velocity."""
    out = dict(log)
    for ch, v, L, r in (("u_ref", "u", fw.u_max, fw.du_max), ("w_ref", "w", fw.w_max, fw.dw_max)):
        c = np.asarray(log[ch], float)
        if fw.delay > 0:
            c = np.concatenate([np.full(fw.delay, c[0]), c[: -fw.delay]])
        elif fw.delay < 0:
            c = np.concatenate([c[-fw.delay :], np.full(-fw.delay, c[-1])])
        if L is not None:
            c = np.clip(c, -L, L)
        if r is not None:
            c = _ramp(c, float(log[v][0]), r * log["Ts"])
        out[ch] = c
    return out


def _ramp(c: np.ndarray, start: float, step: float) -> np.ndarray:
    out, last = np.empty_like(c), start
    for k, x in enumerate(c):
        last = min(max(x, last - step), last + step)
        out[k] = last
    return out


@dataclass(frozen=True)
class Profile:
    """The loss of a firmware with θ fitted to it: step 1's regression (`regressors`, from
    the measured velocities, so solved at once for each setpoint) on the fitted part, then the
    windows' loss of that θ.  θ is profiled out, so a limit is never judged with a θ that a
    limit it lacks has distorted."""

    A: tuple
    split: int
    W: int
    n: int
    scale: object

    @classmethod
    def of(cls, log: dict, split: int, spec) -> Profile:
        fitted = {k: (v[:split] if isinstance(v, np.ndarray) else v) for k, v in log.items()}
        return cls(regressors(fitted, spec.smooth), split, window_samples(spec.window, log["Ts"]),
                   spec.substeps, scale(log, split))  # fmt: skip

    def loss(self, log: dict, fw: Firmware) -> float:
        a = acted(log, fw)
        value = log_loss(solve(self.A, a), a, self.split, self.W, self.n, self.scale, fw.accel)
        return value if np.isfinite(value) else np.inf


def delay(log: dict, fw: Firmware, prof: Profile) -> tuple[int, dict]:
    """(the best-fitting shift, {shift: loss}) of `SHIFTS`: 0 unless another cuts the loss
    below `SUPPORT` × the loss at 0."""
    losses = {d: prof.loss(log, replace(fw, delay=d)) for d in SHIFTS}
    best = min(losses, key=losses.get)
    return (best if losses[best] < SUPPORT * losses[0] else 0), losses


def _grid_fit(log, fw: Firmware, field: str, grid, prof: Profile) -> float | None:
    """The value of `field` on `grid` (then a finer grid between its neighbours) of least
    profiled loss, where it is supported (module docstring)."""
    base = prof.loss(log, fw)

    def best(values):
        losses = [prof.loss(log, replace(fw, **{field: float(x)})) for x in values]
        k = int(np.argmin(losses))
        return k, losses[k]

    k, _ = best(grid)
    fine = np.linspace(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)], GRID)
    k, value = best(fine)
    x = float(fine[k])
    ch = "u_ref" if field in ("u_max", "du_max") else "w_ref"
    binds = np.count_nonzero(acted(log, replace(fw, **{field: x}))[ch][: prof.split]
                             != acted(log, fw)[ch][: prof.split])  # fmt: skip
    return x if value < SUPPORT * base and x < grid[-1] and binds >= BINDS else None


def command_limits(log: dict, fw: Firmware, prof: Profile) -> Firmware:
    """`fw` with each channel's command limit L, where supported: a grid over [the 30 %
    quantile of |command|, its largest value]."""
    for field, ch in (("u_max", "u_ref"), ("w_max", "w_ref")):
        mag = np.abs(acted(log, replace(fw, **{field: None}))[ch][: prof.split])
        grid = np.linspace(np.quantile(mag, 0.3), mag.max(), GRID)
        fw = replace(fw, **{field: _grid_fit(log, replace(fw, **{field: None}), field, grid, prof)})
    return fw


def rate_limits(log: dict, fw: Firmware, prof: Profile) -> Firmware:
    """`fw` with each channel's acceleration limit, where supported: a log-spaced grid from a
    quarter of the largest measured acceleration to the largest step of the commands / T_s
    (above it the ramp never binds)."""
    Ts, lo = log["Ts"], prof.split
    for field, ch, v in (("du_max", "u_ref", "u"), ("dw_max", "w_ref", "w")):
        free = replace(fw, **{field: None})
        top = np.max(np.abs(np.diff(acted(log, free)[ch][:lo]))) / Ts
        low = 0.25 * np.max(np.abs(np.diff(log[v][:lo]))) / Ts
        found = None
        if 0 < low < top:
            found = _grid_fit(log, free, field, np.geomspace(low, top, GRID), prof)
        fw = replace(fw, **{field: found})
    return fw


def firmware(log: dict, split: int, spec) -> tuple[Firmware, int, dict]:
    """(the firmware the log supports, the best shift, {shift: loss}): the acceleration
    limits, the command limits, the acceleration limits again and the delay in turn, then the
    limits again under that delay."""
    prof = Profile.of(log, split, spec)

    def limits(fw):  # the rates first: a ramp that binds also looks like a command limit
        return rate_limits(log, command_limits(log, rate_limits(log, fw, prof), prof), prof)

    fw = limits(Firmware())
    shift, losses = delay(log, fw, prof)
    if shift > 0:
        fw = limits(Firmware(delay=shift))
    return fw, shift, losses


def wheel_limits(theta, log: dict, fw: Firmware, split: int, spec) -> Firmware:
    """`fw` with torque-limited wheels (a_u, a_ω), where supported: with step 2's θ, a grid
    from half to four times the largest measured |u̇| (then |ω̇|, the other held), twice; kept
    where the windows' loss falls below `SUPPORT` × its value without them (a limit that never
    binds changes no window)."""
    W, sc, n = window_samples(spec.window, log["Ts"]), scale(log, split), spec.substeps
    a = acted(log, fw)

    def cost(acc):
        value = log_loss(theta, a, split, W, n, sc, acc)
        return value if np.isfinite(value) else np.inf

    base = cost(NONE)
    top = [np.max(np.abs(np.diff(log[v][:split]))) / log["Ts"] for v in ("u", "w")]
    acc = list(top)
    for _ in range(2):
        for i in range(2):
            grid = np.geomspace(0.5 * top[i], 4 * top[i], GRID)
            costs = [cost(tuple(x if j == i else acc[j] for j in range(2))) for x in grid]
            acc[i] = float(grid[int(np.argmin(costs))])
    if not cost(tuple(acc)) < SUPPORT * base:
        return fw
    return replace(fw, wheel_accel=tuple(acc))


def free_run(theta, log: dict, fw: Firmware, lo: int, n: int) -> dict:
    """The model with its firmware run free over the samples [lo, N) of the log from the first
    one's measured velocity, its errors per channel (`free_run_errors`)."""
    a = acted(log, fw)
    v = np.stack([log["u"], log["w"]], 1)[lo:]
    c = np.stack([a["u_ref"], a["w_ref"]], 1)[lo:-1]
    sim = np.asarray(simulate(jnp.asarray(theta), jnp.asarray(v[0]), jnp.asarray(c), log["Ts"], n,
                              jnp.asarray(fw.accel)))  # fmt: skip
    return free_run_errors(v, sim, log["t"][lo:])


def free_run_errors(v: np.ndarray, sim: np.ndarray, t) -> dict:
    """A free run's errors against the measured v, per channel: the RMSE, its share of the
    signal's RMS and the share of variance explained (1 − var(e)/var(y)); with the curves."""
    e = sim - v
    out = {}
    for i, ch in enumerate(("u", "w")):
        rmse = float(np.sqrt(np.mean(e[:, i] ** 2)))
        out[ch] = dict(
            rmse=rmse,
            of_rms=rmse / max(float(np.sqrt(np.mean(v[:, i] ** 2))), 1e-300),
            explained=float(1 - np.var(e[:, i]) / np.var(v[:, i])),
        )
    return dict(out, t=np.asarray(t).tolist(), measured=v.tolist(), simulated=sim.tolist())


def envelope(log: dict) -> dict:
    """The range the log explored: the largest |u|, |ω| and (over one period) |u̇|, |ω̇|
    (`metrics.motion`)."""
    peak = motion(log["u"], log["w"], log["Ts"]).max(0)
    return dict(zip(("u", "w", "du", "dw"), map(float, peak)))


def dead_zone(log: dict, fw: Firmware, split: int, h: int) -> dict:
    """{channel: None or its worst bin of small commands}: step 1's residual, the command sent
    less the command the model needs for the measured motion, signed by the command, in five
    bins of |command| (quintiles of the fitted part); in the lower three a mean beyond `DEAD`
    of the bin's mean |command| at `DEAD_Z` standard errors is a dead zone or static friction
    (the robot moves less than the model says).  θ of a correct model leaves every bin at 0."""
    a = acted(log, fw)
    fitted = {k: (v[:split] if isinstance(v, np.ndarray) else v) for k, v in a.items()}
    A = regressors(fitted, h)
    th = solve(A, fitted)
    out = {}
    for ch, Ai, t in (("u", A[0], [th[0], th[2], th[3]]), ("w", A[1], [th[1], th[4], th[5]])):
        c = fitted[f"{ch}_ref"][: len(Ai)]
        s, mag = (c - Ai @ np.asarray(t)) * np.sign(c), np.abs(c)
        edges = np.quantile(mag, np.linspace(0, 1, 6))
        worst = None
        for lo, hi in zip(edges[:3], edges[1:4]):
            m = (mag >= lo) & (mag <= hi) & (mag > 0)
            if m.sum() < BINDS:
                continue
            share = float(s[m].mean() / mag[m].mean())
            z = float(abs(s[m].mean()) / max(s[m].std() / np.sqrt(m.sum()), 1e-300))
            if abs(share) > DEAD and z > DEAD_Z and (worst is None or z > worst["z"]):
                worst = dict(share=share, z=z, below=float(hi))
        out[ch] = worst
    return out


OWN_LAGS = 40  # the command's own past the feedback test regresses on (a multisine of up to
# 20 lines is a recurrence of this order: its own past predicts it exactly) …
VELOCITY_LAGS = 5  # … and the measured velocities' past it adds
FEEDBACK = 0.05  # the share of the next command the velocities explain beyond: a closed loop


def feedback(log: dict) -> dict:
    """{channel: the share of the next command's variance that the last `VELOCITY_LAGS`
    measured (u, ω) explain beyond the command's own last `OWN_LAGS` values} (a partial R²:
    Granger's test of feedback from the output to the input, the command prewhitened by its
    own past).  A sequence played open-loop is its own past's, and the velocities, which
    respond to it, add little; a controller's next command follows the velocities it measured.
    A command its own past predicts exactly (to 1e-12 of its variance) has none to explain; a
    log of fewer than 10 rows per regressor is not tested (None)."""
    N, L = len(log["t"]), max(OWN_LAGS, VELOCITY_LAGS)
    if N - L < 10 * (1 + OWN_LAGS + 2 * VELOCITY_LAGS):
        return None

    def lags(x, q):  # row k: x[k], x[k − 1], …, x[k − q + 1], for k = L − 1 … N − 2
        return np.stack([np.asarray(x, float)[L - 1 - j : N - 1 - j] for j in range(q)], 1)

    out = {}
    v = np.concatenate([lags(log["u"], VELOCITY_LAGS), lags(log["w"], VELOCITY_LAGS)], 1)
    for ch in ("u", "w"):
        c = np.asarray(log[f"{ch}_ref"], float)
        own = np.concatenate([np.ones((N - L, 1)), lags(c, OWN_LAGS)], 1)
        s0, s1 = (float(np.sum((c[L:] - X @ np.linalg.lstsq(X, c[L:], rcond=None)[0]) ** 2))
                  for X in (own, np.concatenate([own, v], 1)))  # fmt: skip
        out[ch] = (s0 - s1) / s0 if s0 > 1e-12 * float(np.sum((c - c.mean()) ** 2)) else 0.0
    return out
