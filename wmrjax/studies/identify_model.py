"""The velocity-input model's regression form (`wmrjax identify`'s step 1) and its simulated
response over windows of a log (docs/MODEL.md §Platforms), which step 2 and the firmware fits
(`identify_firmware`) minimise.

A log is {t, u_ref, w_ref, u, w, Ts}: row k is the sample at t_k, and command k is held over
[t_k, t_k+1).  Each window is simulated from its measured first velocity under the logged
commands through the RK4 period the platform uses (`platform.VelocityInput`); its loss is the
mean squared error of the simulated (u, ω), each channel scaled by its standard deviation.
A fit's uncertainty (`uncertainty`) and its Levenberg–Marquardt finish (`polish`) act on the
windows' residuals, for this model and for the pi platform (`identify_pi`) alike.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..platform import Disturbance, VelocityInput
from ..robot import Robot


def savgol(x: np.ndarray, h: int) -> np.ndarray:
    """x smoothed by a quadratic Savitzky–Golay filter of 2h + 1 samples (shorter at the ends)."""
    out = np.empty_like(x)
    for k in range(len(x)):
        lo, hi = max(0, k - h), min(len(x), k + h + 1)
        j = np.arange(lo, hi) - k
        A = np.stack([np.ones_like(j), j, j**2], 1).astype(float)
        out[k] = np.linalg.lstsq(A, x[lo:hi], rcond=None)[0][0]
    return out


def regressors(log: dict, h: int) -> tuple:
    """(A_u, A_ω): step 1's regressors, from the measured velocities alone."""
    u, w, Ts = savgol(log["u"], h), savgol(log["w"], h), log["Ts"]
    du, dw = np.diff(u) / Ts, np.diff(w) / Ts
    um, wm = (u[1:] + u[:-1]) / 2, (w[1:] + w[:-1]) / 2
    Au = np.stack([du, -(wm**2), um], 1)  # (θ1, θ3, θ4)
    Aw = np.stack([dw, um * wm, wm], 1)  # (θ2, θ5, θ6)
    return Au, Aw


def solve(A: tuple, log: dict) -> list:
    """θ of step 1's regressions A (`regressors`) against the log's commands (or the setpoint
    its firmware made of them)."""
    t1, t3, t4 = np.linalg.lstsq(A[0], log["u_ref"][: len(A[0])], rcond=None)[0]
    t2, t5, t6 = np.linalg.lstsq(A[1], log["w_ref"][: len(A[1])], rcond=None)[0]
    return [t1, t2, t3, t4, t5, t6]


def least_squares(log: dict, h: int) -> dict:
    """Step 1: θ and the condition number of each regression (columns scaled to unit norm)."""
    Au, Aw = regressors(log, h)
    t1, t2, t3, t4, t5, t6 = solve((Au, Aw), log)

    def cond(A):
        return float(np.linalg.cond(A / np.linalg.norm(A, axis=0)))

    return dict(theta=[t1, t2, t3, t4, t5, t6], cond_u=cond(Au), cond_w=cond(Aw))


NONE = (np.inf, np.inf)  # no torque-limited wheels


def platform(theta, accel=NONE) -> VelocityInput:
    """The velocity-input platform with θ, no disturbance and no command limits; `accel`:
    (a_u, a_ω) of its torque-limited wheels (`platform.torque_limited`)."""
    z = jnp.zeros((), jnp.asarray(theta).dtype)
    robot = Robot(m=z + 1, I_c=z + 1, a=z, R=z + 0.1, L=z + 0.2, tau_max=z + jnp.inf)
    return VelocityInput(
        robot=robot,
        theta=jnp.asarray(theta),
        disturbance=Disturbance(start=z, end=z, d=jnp.zeros(2, z.dtype)),
        wheel_accel=jnp.asarray(accel, z.dtype),
    )


def simulate(theta, v0, commands, Ts, n: int, accel=NONE):
    """(u, ω) at every sample of a window: from the measured v0 under the held commands (W, 2),
    W + 1 samples, through `VelocityInput.period`."""
    plat = platform(theta, accel)
    s0 = jnp.concatenate([jnp.zeros(3, v0.dtype), v0])
    Ts = jnp.asarray(Ts, v0.dtype)

    def step(carry, vc):
        s, state = carry
        s1, state1, _ = plat.period(state, s, vc, jnp.zeros((), v0.dtype), Ts, n)
        return (s1, state1), s1[3:]

    _, v = jax.lax.scan(step, (s0, plat.init(None, s0, commands[0])), commands)
    return jnp.concatenate([v0[None], v])


def window_samples(window: float, Ts: float) -> int:
    """Samples of a window of `window` seconds (at least 2)."""
    return max(2, round(window / Ts))


def windows(log: dict, lo: int, hi: int, W: int):
    """(v0 (B, 2), commands (B, W, 2), measured (B, W + 1, 2)) of the windows in [lo, hi)."""
    starts = np.arange(lo, hi - W, W)
    v = np.stack([log["u"], log["w"]], 1)
    c = np.stack([log["u_ref"], log["w_ref"]], 1)
    return (
        jnp.asarray(v[starts]),
        jnp.asarray(np.stack([c[k : k + W] for k in starts])),
        jnp.asarray(np.stack([v[k : k + W + 1] for k in starts])),
    )


def scale(log: dict, split: int):
    """Each channel's standard deviation over the fitted part: the loss's units."""
    return jnp.asarray([np.std(log["u"][:split]), np.std(log["w"][:split])])


def residuals(theta, v0, cmds, meas, scale, Ts, n, accel=NONE):
    sim = jax.vmap(lambda a, b: simulate(theta, a, b, Ts, n, accel))(v0, cmds)
    return ((sim[:, 1:] - meas[:, 1:]) / scale).ravel()


@eqx.filter_jit
def loss(theta, v0, cmds, meas, scale, Ts, n, accel=NONE):
    return jnp.mean(residuals(theta, v0, cmds, meas, scale, Ts, n, jnp.asarray(accel)) ** 2)


def log_loss(theta, log: dict, split: int, W: int, n: int, sc=None, accel=NONE) -> float:
    """The windows' loss of θ over the first `split` samples of the log (`sc`: the channels'
    scale, by default this log's)."""
    v0, cmds, meas = windows(log, 0, split, W)
    sc = scale(log, split) if sc is None else sc
    a = jnp.asarray(accel, float)
    return float(loss(jnp.asarray(theta, float), v0, cmds, meas, sc, log["Ts"], n, a))


BOOTSTRAP = 200  # resamples of the windows
DRAWS = 40  # of the resamples' models kept with a fit (`predict`'s band)
POLISH = 30  # Levenberg–Marquardt steps at most
DISAGREE = 3.0  # the two σ differ by more than this factor: a warning


def uncertainty(J: np.ndarray, r: np.ndarray, seed: int = 0) -> dict:
    """A fit's standard deviations from each window's Jacobian J (B, R, P) and residuals r
    (B, R) there: Gauss–Newton's (the residuals taken as independent: a lower bound), and a
    block bootstrap's, whose `BOOTSTRAP` resamples (windows drawn with replacement) each move
    the fit by one Gauss–Newton step on their windows (`steps`).  A window is simulated from
    its own measured start, so the windows are nearly independent while the residuals within
    one are not: what the Gauss–Newton σ assumes away."""
    rng = np.random.default_rng(seed)
    JtJ, Jtr = np.einsum("bri,brj->bij", J, J), np.einsum("bri,br->bi", J, r)
    dof = max(1, r.size - J.shape[-1])
    cov = float(np.sum(r**2)) / dof * np.linalg.pinv(JtJ.sum(0))
    steps = []
    for _ in range(BOOTSTRAP):
        b = rng.integers(0, len(r), len(r))
        steps.append(-np.linalg.pinv(JtJ[b].sum(0)) @ Jtr[b].sum(0))
    steps = np.asarray(steps)
    return dict(std=np.sqrt(np.clip(np.diag(cov), 0, None)), std_bootstrap=steps.std(0),
                steps=steps)  # fmt: skip


def disagree(std, std_bootstrap, names) -> list[str]:
    """The warning where the two σ of `uncertainty` differ by more than × `DISAGREE`."""
    ratio = [max(b / a, a / b) if a > 0 and b > 0 else np.inf for a, b in zip(std, std_bootstrap)]
    bad = [n for n, r in zip(names, ratio) if r > DISAGREE]
    if not bad:
        return []
    return [
        f"warning: the Gauss–Newton and bootstrap σ differ by more than × {DISAGREE:g} for "
        f"{', '.join(bad)}: the residuals are correlated or the model misses part of the log; "
        "trust the larger, and check with --validate on a log of another kind"
    ]


def polish(residuals, jacobian, z, iters: int = POLISH):
    """Levenberg–Marquardt from z on the windows' residuals (`residuals(z)` (B, R), and
    `jacobian(z)` (B, R, P)): each step solves (JᵀJ + λ diag JᵀJ) δ = −Jᵀr; a step that lowers
    the mean square is taken (λ ÷ 3), one that does not is tried again with λ × 4, up to λ =
    1e6; it ends where a step gains less than 1e-12 of the loss.  Returns z, its loss, r and J
    there."""
    z = np.asarray(z, float)
    r, J = np.asarray(residuals(z)), np.asarray(jacobian(z))
    lam, L = 1e-3, float(np.mean(r**2))
    for _ in range(iters):
        Jf = J.reshape(-1, J.shape[-1])
        A, g = Jf.T @ Jf, Jf.T @ r.ravel()
        while lam <= 1e6:
            z1 = z - np.linalg.pinv(A + lam * np.diag(np.diag(A))) @ g
            r1 = np.asarray(residuals(z1))
            L1 = float(np.mean(r1**2))
            if np.isfinite(L1) and L1 < L:
                break
            lam *= 4
        if lam > 1e6:
            break
        gain, z, r, L, lam = (L - L1) / L, z1, r1, L1, lam / 3
        J = np.asarray(jacobian(z))
        if gain < 1e-12:
            break
    return z, L, r, J
