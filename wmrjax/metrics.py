"""Performance indices of Sec. 5 (Eq. 63–67), computed on the host from a run's log.

    e_tr(k) = |(x, y) − (x_r, y_r)|                       (Eq. 63)
    MSE = mean_k e_tr(k)²,  RMSE = √MSE,  max error       (Eq. 64)
    SMC_u = Σ_k |u_c(k)|,  SMC_ω = Σ_k |ω_c(k)|             (Eq. 65–66, commanded velocities)
    PI = (fixed − adaptive) / fixed × 100                  (Eq. 67)
    each of MSE and SMC also over the transient samples t_k < T_tr and the steady rest
    PSD of e_tr by Welch's method (Fig. 19)

`rollout.run` accumulates the same sums inside the scan (`run(pb, log=False)`); the tests check that
the two agree.
"""

from __future__ import annotations

import numpy as np


def e_tr(log: dict) -> np.ndarray:
    """|p − p_r| per sample, p the tracked point: the log's `p` where the centre of mass is
    tracked, else the axle midpoint (x, y) of `s`."""
    s, q_r = np.asarray(log["p"] if "p" in log else log["s"]), np.asarray(log["q_r"])
    return np.hypot(s[:, 0] - q_r[:, 0], s[:, 1] - q_r[:, 1])


def summary(log: dict, final_K=None, N_tr: int = 0) -> dict:
    """MSE, RMSE, max error, SMC of the commanded and measured velocities, and the final gains:
    K(N), those after the last period (`rollout.Final.K`), when given; the log holds K(0) …
    K(N−1), so without it they are K(N−1).  MSE and SMC also over the first N_tr samples (the
    transient part) and the rest (the steady part): None for a part without samples."""
    e = e_tr(log)
    v_c, s = np.asarray(log["v_c"]), np.asarray(log["s"])
    mse = float(np.mean(e**2))
    parts = {}
    for part, sl in (("transient", slice(0, N_tr)), ("steady", slice(N_tr, None))):
        some = len(e[sl]) > 0
        parts[f"mse_{part}"] = float(np.mean(e[sl] ** 2)) if some else None
        parts[f"smc_u_{part}"] = float(np.sum(np.abs(v_c[sl, 0]))) if some else None
        parts[f"smc_w_{part}"] = float(np.sum(np.abs(v_c[sl, 1]))) if some else None
    return dict(
        mse=mse,
        rmse=float(np.sqrt(mse)),
        max_error=float(np.max(e)),
        final_error=float(e[-1]),
        smc_u=float(np.sum(np.abs(v_c[:, 0]))),
        smc_w=float(np.sum(np.abs(v_c[:, 1]))),
        smc_u_measured=float(np.sum(np.abs(s[:, 3]))),
        smc_w_measured=float(np.sum(np.abs(s[:, 4]))),
        final_gains=np.asarray(log["K"][-1] if final_K is None else final_K).tolist(),
        **parts,
    )


def limit_use(log: dict, u_max: float, w_max: float, tau_max: float) -> dict:
    """How hard a run drives the platform: the peak |u_c|, |ω_c| the controller commanded and
    the share of samples beyond the platform's command limits (0 where it has none: inf), and
    the peak wheel torque with the share of substeps at the torque limit (None where the
    platform takes no torques)."""
    v_c, tau = np.abs(np.asarray(log["v_c"])), np.abs(np.asarray(log["tau"]))
    torques = bool(np.any(tau > 0))
    return dict(
        peak_u_c=float(v_c[:, 0].max()), peak_w_c=float(v_c[:, 1].max()),
        u_max=u_max if np.isfinite(u_max) else None, w_max=w_max if np.isfinite(w_max) else None,
        share_u_over=float(np.mean(v_c[:, 0] > u_max)),
        share_w_over=float(np.mean(v_c[:, 1] > w_max)),
        peak_torque=float(tau.max()) if torques else None,
        torque_limit=tau_max if np.isfinite(tau_max) else None,
        share_at_torque_limit=float(np.mean(tau.max(-1) >= tau_max * (1 - 1e-9)))
        if torques else None,
    )  # fmt: skip


def motion(u, w, Ts: float) -> np.ndarray:
    """(|u|, |ω|, |u̇|, |ω̇|) per sample (N, 4), the rates over one period (0 at the first):
    the range an identification log explores and a run on its model asks for."""
    v = np.stack([np.asarray(u, float), np.asarray(w, float)], 1)
    return np.concatenate([np.abs(v), np.abs(np.diff(v, axis=0, prepend=v[:1])) / Ts], 1)


def envelope_use(log: dict, envelope, Ts: float) -> dict | None:
    """Where a run takes the platform beyond the envelope its model was identified over
    (`[platform] envelope`: |u|, |ω|, |u̇|, |ω̇|): the run's peaks of each, the share of samples
    beyond any of them, and `outside`; None where the platform states no envelope."""
    env = np.asarray(envelope, float)
    if not np.isfinite(env).any():
        return None
    s = np.asarray(log["s"])
    x = motion(s[:, 3], s[:, 4], Ts)
    beyond = x > env[None]
    return dict(envelope=[float(e) if np.isfinite(e) else None for e in env],
                peak=x.max(0).tolist(), share=float(np.mean(beyond.any(1))),
                outside=bool(beyond.any()))  # fmt: skip


def envelope_warning(where: str, use: dict | None) -> str | None:
    """One line saying where a run leaves the envelope (`envelope_use`), or None."""
    if not use or not use["outside"]:
        return None
    names = ("|u| [m/s]", "|ω| [rad/s]", "|u̇| [m/s²]", "|ω̇| [rad/s²]")
    over = [f"{n} up to {p:.3g} > {e:.3g}" for n, p, e in zip(names, use["peak"], use["envelope"])
            if e is not None and p > e]  # fmt: skip
    return (
        f"warning: {where} takes the model beyond the range its identification log "
        f"explored ([platform] envelope) in {use['share']:.0%} of the samples: "
        + "; ".join(over)
        + "; the model is untested there"
    )


def diverged_at(log: dict, final_s) -> float | None:
    """t [s] of the first sample whose state, command or gains are non-finite (t_N = N T_s for
    the state after the last period), or None if the run stayed finite."""
    bad = ~np.isfinite(np.asarray(log["s"])).all(1)
    for k in ("v_c", "K"):
        bad |= ~np.isfinite(np.asarray(log[k])).all(1)
    t = np.asarray(log["t"])
    if bad.any():
        return float(t[np.argmax(bad)])
    if not np.isfinite(np.asarray(final_s)).all():
        return float(t[-1] + (t[1] - t[0] if len(t) > 1 else t[-1]))
    return None


def PI(fixed: float, adaptive: float) -> float:
    """Improvement index of Eq. 67, in percent."""
    return (fixed - adaptive) / fixed * 100.0


def welch(x: np.ndarray, fs: float, nperseg: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD by Welch's method: Hann window, 50 % overlap, mean removed per segment,
    density scaling (as scipy.signal.welch's defaults)."""
    x = np.asarray(x, float)
    nperseg = min(nperseg, len(x))
    step = nperseg - nperseg // 2  # scipy's default overlap is nperseg // 2
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(nperseg) / nperseg)  # periodic Hann
    starts = range(0, len(x) - nperseg + 1, step)
    segs = np.stack([x[i : i + nperseg] for i in starts])
    segs = (segs - segs.mean(axis=1, keepdims=True)) * w
    P = np.abs(np.fft.rfft(segs, axis=1)) ** 2 / (fs * np.sum(w**2))
    P[:, 1:] *= 2.0
    if nperseg % 2 == 0:
        P[:, -1] /= 2.0
    return np.fft.rfftfreq(nperseg, 1.0 / fs), P.mean(axis=0)


def unwrap_log(log: dict) -> dict:
    """A host copy of the log with θ_r unwrapped (references return θ_r in (−π, π])."""
    out = {k: np.asarray(v) for k, v in log.items()}
    q_r = out["q_r"].copy()
    q_r[:, 2] = np.unwrap(q_r[:, 2])
    # put the unwrapped reference heading on the robot's winding
    q_r[:, 2] += 2 * np.pi * np.round((out["s"][0, 2] - q_r[0, 2]) / (2 * np.pi))
    out["q_r"] = q_r
    return out
