"""Figures.  Each function takes host arrays, draws one figure and returns it (the CLI saves it);
the arrays it plots are the log's, unchanged, so tests can check the data handed to matplotlib."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from . import metrics
from .jacobians import SOURCES, label


def subplots(*args, **kw):
    """`pyplot.subplots` without pyplot: a bare Figure needs no backend and changes none."""
    figsize = kw.pop("figsize", None)
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kw)


def gain_names(n: int, gains: tuple | None = None) -> list[str]:
    """The gains' symbols as math text: the law's (`laws.AbstractLaw.gains`), else Kanayama's
    for three gains and K_1 … K_n otherwise."""
    gains = gains or (("K_x", "K_y", "K_θ") if n == 3 else tuple(f"K_{i + 1}" for i in range(n)))
    return ["$" + g.replace("θ", r"\theta") + "$" for g in gains]


def run_figure(log: dict, title: str = "", gains: tuple | None = None):
    """x–y path against the reference, the tracking errors and the gains over time."""
    log = metrics.unwrap_log(log)
    t, s, q_r, e_p = log["t"], log["s"], log["q_r"], log["e_p"]
    fig, ax = subplots(1, 3, figsize=(15, 4.2))
    ax[0].plot(q_r[:, 0], q_r[:, 1], "k--", lw=1, label="reference")
    ax[0].plot(s[:, 0], s[:, 1], "C0", lw=1.5, label="robot (point A)")
    ax[0].plot(s[0, 0], s[0, 1], "C0o")
    ax[0].set(xlabel="x [m]", ylabel="y [m]", title="path")
    ax[0].axis("equal")
    ax[0].legend()
    ax[1].plot(t, e_p[:, 0], label="$e_x$ [m]")
    ax[1].plot(t, e_p[:, 1], label="$e_y$ [m]")
    ax[1].plot(t, e_p[:, 2], label=r"$e_\theta$ [rad]")
    ax[1].plot(t, metrics.e_tr(log), "k", lw=1, label="$e_{tr}$ [m]")
    ax[1].set(xlabel="t [s]", title="errors (Eq. 26, 63)")
    ax[1].legend()
    K = log["K"]
    for i, name in enumerate(gain_names(K.shape[1], gains)):
        ax[2].plot(t, K[:, i] / K[0, i], label=f"{name} / {K[0, i]:.3g}")
    ax[2].set(xlabel="t [s]", title="gains relative to their initial values")
    ax[2].legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


LINES, MARKS = ("-", "--", ":", "-."), ("—", "– –", "···", "–·")


def compare_figure(logs: list, labels: list):
    """Runs overlaid (`wmrjax compare`): x–y paths against the reference (across the top), e_tr,
    the gains relative to their initial values (the first solid, the second dashed, the third
    dotted, …) and the commanded (solid) and measured (dotted) u and ω; one colour per run."""
    fig = Figure(figsize=(14, 9))
    gs = fig.add_gridspec(3, 2, height_ratios=(1.1, 1, 1))
    path = fig.add_subplot(gs[0, :])
    e, K, u, w = (fig.add_subplot(gs[i, j]) for i, j in ((1, 0), (1, 1), (2, 0), (2, 1)))
    q_r = logs[0]["q_r"]
    path.plot(q_r[:, 0], q_r[:, 1], "k--", lw=1, label="reference")
    for i, (log, name) in enumerate(zip(logs, labels)):
        c, t, s = f"C{i}", log["t"], log["s"]
        path.plot(s[:, 0], s[:, 1], color=c, lw=1.3, label=name)
        e.plot(t, log["e_tr"], color=c, lw=1, label=name)
        for j, a in ((0, u), (1, w)):
            a.plot(t, log["v_c"][:, j], color=c, lw=1)
            a.plot(t, s[:, 3 + j], color=c, lw=1, ls=":")
        for j in range(log["K"].shape[1]):
            K.plot(t, log["K"][:, j] / log["K"][0, j], color=c, ls=LINES[j % 4], lw=1)
    path.set(xlabel="x [m]", ylabel="y [m]", title="path (point A)", aspect="equal")
    path.legend(fontsize=8, loc="best")
    e.set(ylabel="$e_{tr}$ [m]", title="trajectory error (Eq. 63)")
    marks = ", ".join(f"{g} {m}" for g, m in zip(gain_names(logs[0]["K"].shape[1]), MARKS))
    K.set(title=f"gains / initial ({marks})")
    u.set(xlabel="t [s]", ylabel="u [m/s]", title="linear velocity (commanded —, measured ···)")
    w.set(xlabel="t [s]", ylabel=r"$\omega$ [rad/s]", title="angular velocity")
    fig.tight_layout()
    return fig


def jacobian_figure(log: dict, title: str = ""):
    """The six entries of J (Eq. 34) over time, one panel each, for every source."""
    t = log["t"]
    fig, ax = subplots(3, 2, figsize=(12, 8), sharex=True)
    rows, cols = ("x", "y", r"\theta"), ("u_c", r"\omega_c")
    styles = {name: cls.style for name, cls in SOURCES.items()}
    for i in range(3):
        for j in range(2):
            a = ax[i, j]
            for name, (c, ls) in styles.items():
                if f"J_{name}" not in log:  # a source not defined for the run's platform
                    continue
                a.plot(t, log[f"J_{name}"][:, i, j], color=c, ls=ls, lw=1.2, label=label(name))
            a.set_ylabel(rf"$\partial {rows[i]}/\partial {cols[j]}$")
    ax[0, 0].legend()
    ax[2, 0].set_xlabel("t [s]")
    ax[2, 1].set_xlabel("t [s]")
    fig.suptitle(title or "J = ∂q(k+1)/∂v_c(k) by source (Eq. 34)")
    fig.tight_layout()
    return fig


def _bins(x: np.ndarray, max_bins: int = 12):
    """Category index of each value: the distinct values if few, else equal-count bins."""
    u = np.unique(x)
    if len(u) <= max_bins:
        return np.searchsorted(u, x), u
    edges = np.quantile(x, np.linspace(0, 1, max_bins + 1))
    i = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, max_bins - 1)
    return i, 0.5 * (edges[:-1] + edges[1:])


def sweep_heatmap_data(table: dict, a: str, b: str):
    """Median MSE over the other axes for each (a, b) cell (NaN where every member diverged)."""
    ia, ua = _bins(np.asarray(table[a], float))
    ib, ub = _bins(np.asarray(table[b], float))
    Z = np.full((len(ub), len(ua)), np.nan)
    mse = np.asarray(table["mse"], float)
    for j in range(len(ua)):
        for i in range(len(ub)):
            cell = mse[(ia == j) & (ib == i)]
            if np.any(np.isfinite(cell)):
                Z[i, j] = np.nanmedian(cell)
    return ua, ub, Z


def sweep_profile_data(table: dict, a: str):
    """Median and 10–90 % band of MSE against one axis, across all the others."""
    ia, ua = _bins(np.asarray(table[a], float))
    mse = np.asarray(table["mse"], float)
    q = np.array(
        [
            np.nanpercentile(mse[ia == j], [10, 50, 90])
            if np.any(np.isfinite(mse[ia == j]))
            else [np.nan] * 3
            for j in range(len(ua))
        ]
    )
    return ua, q


def sweep_figure(table: dict, heatmap=None, profile=None, title: str = ""):
    panels = int(heatmap is not None) + int(profile is not None)
    fig, axs = subplots(1, max(panels, 1), figsize=(6.5 * max(panels, 1), 4.8), squeeze=False)
    axs = list(axs[0])
    if heatmap is not None:
        a, b = heatmap
        ua, ub, Z = sweep_heatmap_data(table, a, b)
        ax = axs.pop(0)
        im = ax.imshow(np.log10(Z), origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(ua)), [f"{v:.3g}" for v in ua], rotation=45)
        ax.set_yticks(range(len(ub)), [f"{v:.3g}" for v in ub])
        ax.set(xlabel=a, ylabel=b, title="log10 median MSE [m²] (blank: diverged)")
        fig.colorbar(im, ax=ax)
    if profile is not None:
        ua, q = sweep_profile_data(table, profile)
        ax = axs.pop(0)
        ax.fill_between(ua, q[:, 0], q[:, 2], alpha=0.3, label="10–90 % over the other axes")
        ax.plot(ua, q[:, 1], "o-", label="median")
        ax.set(xlabel=profile, ylabel="MSE [m²]", yscale="log", title="MSE against " + profile)
        if np.all(ua > 0) and ua.max() / ua.min() > 50:
            ax.set_xscale("log")
        ax.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


# ---- the paper's figures (Figs. 7, 8, 11–19); each takes host logs and plots their arrays ----


def _e_tr(log):
    return metrics.e_tr(log)


def _pair(ax, runs: dict, y, label_suffix=""):
    for (name, log), c in zip(runs.items(), ("C0", "C3", "C2", "C1")):
        ax.plot(log["t"], y(log), color=c, lw=1.2, label=f"{name}{label_suffix}")


def _paths(ax, runs: dict, title: str):
    """The reference (of the first run) and each run's path of A in the x–y plane."""
    ref = next(iter(runs.values()))["q_r"]
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference")
    for name, log in runs.items():
        ax.plot(log["s"][:, 0], log["s"][:, 1], lw=1.2, label=name)
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
    ax.legend()


def fig07_disturbance(runs: dict, start: float, end: float):
    """e_tr and the path under a disturbance pulse, for each controller in `runs`."""
    fig, ax = subplots(1, 2, figsize=(13, 4.3))
    _pair(ax[0], runs, _e_tr)
    ax[0].axvspan(start, end, color="0.85", label="disturbance")
    ax[0].set(xlabel="t [s]", ylabel="$e_{tr}$ [m]", title="trajectory error")
    ax[0].legend()
    _paths(ax[1], runs, "path")
    fig.tight_layout()
    return fig


def fig08_trajectories(study_runs: dict):
    """x–y paths of each controller on each reference: {path: {controller: log}}."""
    fig, ax = subplots(1, len(study_runs), figsize=(5 * len(study_runs), 4.5))
    for a, (path, runs) in zip(np.atleast_1d(ax), study_runs.items()):
        _paths(a, runs, path)
        a.axis("equal")
    fig.tight_layout()
    return fig


def fig11_linear_tuning(runs: dict):
    """The robot's y(x) on the linear reference for each γ_y: {label: log}."""
    fig, ax = subplots(figsize=(7, 4.3))
    _paths(ax, runs, "gain tuning on a linear reference")
    fig.tight_layout()
    return fig


def _velocities(runs: dict, title: str):
    fig, ax = subplots(1, 2, figsize=(13, 4.2))
    for name, log in runs.items():
        ax[0].plot(log["t"], log["v_c"][:, 0], lw=1.1, label=name)
        ax[1].plot(log["t"], log["v_c"][:, 1], lw=1.1, label=name)
    ax[0].set(xlabel="t [s]", ylabel="$u_c$ [m/s]", title=title + ": linear velocity")
    ax[1].set(xlabel="t [s]", ylabel=r"$\omega_c$ [rad/s]", title=title + ": angular velocity")
    ax[0].legend()
    fig.tight_layout()
    return fig


def fig12_linear_velocities(runs: dict):
    """Commanded (u_c, ω_c) on the linear reference for each γ_y."""
    return _velocities(runs, "linear reference")


def _state_errors(runs: dict, title: str):
    fig, ax = subplots(3, 1, figsize=(9, 7), sharex=True)
    for name, log in runs.items():
        for i in range(3):
            ax[i].plot(log["t"], log["e_p"][:, i], lw=1.1, label=name)
    for i, lab in enumerate(("$e_x$ [m]", "$e_y$ [m]", r"$e_\theta$ [rad]")):
        ax[i].set_ylabel(lab)
    ax[0].set_title(title)
    ax[0].legend()
    ax[2].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def fig13_linear_errors(runs: dict):
    """e_x, e_y, e_θ (Eq. 26) on the linear reference."""
    return _state_errors(runs, "state errors, linear reference")


def fig14_sinusoid_paths(runs: dict):
    """x–y paths of fixed against adaptive gains on the sinusoid."""
    fig, ax = subplots(figsize=(9, 4.3))
    _paths(ax, runs, "sinusoidal reference")
    fig.tight_layout()
    return fig


def fig15_sinusoid_errors(runs: dict):
    return _state_errors(runs, "state errors, sinusoidal reference")


def fig16_sinusoid_velocities(runs: dict):
    return _velocities(runs, "sinusoid")


def fig17_gains(runs: dict):
    """K_x, K_y, K_θ over time."""
    fig, ax = subplots(3, 1, figsize=(9, 7), sharex=True)
    for name, log in runs.items():
        for i in range(3):
            ax[i].plot(log["t"], log["K"][:, i], lw=1.2, label=name)
    for i, lab in enumerate(("$K_x$", "$K_y$", r"$K_\theta$")):
        ax[i].set_ylabel(lab)
    ax[0].legend()
    ax[2].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def fig18_trajectory_error(runs: dict):
    """e_tr (Eq. 63) over time."""
    fig, ax = subplots(figsize=(9, 4))
    _pair(ax, runs, _e_tr)
    ax.set(xlabel="t [s]", ylabel="$e_{tr}$ [m]", title="trajectory position error")
    ax.legend()
    fig.tight_layout()
    return fig


def fig19_psd(runs: dict, fs: float):
    """Welch PSD of e_tr."""
    fig, ax = subplots(figsize=(8, 4))
    for (name, log), c in zip(runs.items(), ("C0", "C3")):
        f, P = metrics.welch(_e_tr(log), fs)
        ax.semilogy(f, P, color=c, lw=1.2, label=name)
    ax.set(
        xlabel="frequency [Hz]",
        ylabel="PSD of $e_{tr}$ [m²/Hz]",
        title="power spectral density of the trajectory error",
    )
    ax.legend()
    fig.tight_layout()
    return fig


def loss_curve(history: list[dict]):
    """The tuning loss (and its MSE part) per Adam step."""
    fig, ax = subplots(figsize=(7, 4))
    steps = [h["step"] for h in history]
    ax.semilogy(steps, [h["loss"] for h in history], label="loss")
    ax.semilogy(steps, [h["mse"] for h in history], "--", label="MSE part")
    ax.set(xlabel="Adam step", ylabel="training loss", title="differentiable tuning")
    ax.legend()
    fig.tight_layout()
    return fig


def robustness_figure(mse: dict, delay: dict, note: str = ""):
    """Distribution of log10 MSE per controller, without and with the one-period delay (`note`
    ends the title: what the members pool)."""
    fig, ax = subplots(figsize=(11, 4.8))
    names = list(mse)
    pos, data, colors = [], [], []
    for i, n in enumerate(names):
        m, d = np.asarray(mse[n], float), np.asarray(delay[n]) > 0.5
        for j, sel in enumerate((~d, d)):
            x = np.log10(m[sel & np.isfinite(m)])
            if len(x):
                pos.append(3 * i + j)
                data.append(x)
                colors.append("C0" if j == 0 else "C3")
    spread = [k for k, x in enumerate(data) if np.ptp(x) > 0]  # a violin needs a spread
    if spread:
        parts = ax.violinplot(
            [data[k] for k in spread], positions=[pos[k] for k in spread], showmedians=True,
            widths=0.9,
        )  # fmt: skip
        for body, k in zip(parts["bodies"], spread):
            body.set_facecolor(colors[k])
    for k in set(range(len(data))) - set(spread):  # every draw gave the same MSE: a mark
        ax.plot([pos[k]], [data[k][0]], "_", color=colors[k], markersize=30, mew=2)
    if not data:
        ax.text(0.5, 0.5, "every member diverged", ha="center", transform=ax.transAxes)
    labels = [n.replace("exact J", "exact J: an oracle") for n in names]
    ax.set_xticks([3 * i + 0.5 for i in range(len(names))], labels, rotation=10)
    ax.set(
        ylabel="log10 MSE [m²]",
        title="MSE under uncertainty (blue: no delay, red: one-period "
        f"delay; diverged members left out){note}",
    )
    fig.tight_layout()
    return fig


def calibration_figure(res: dict):
    """PI(MSE) against η for every refined protocol (`calibrate`): the mean over the network
    seeds that stayed finite with their range, fitting protocols solid, the paper's 59.18 %
    dashed."""
    fig, ax = subplots(figsize=(8, 4.8))
    etas = np.asarray(res["etas"], float)
    for i, p in enumerate(res["protocols"]):
        mean = np.asarray(p["PI_mean"], float)[:, 0]
        lo, hi = (np.asarray(p[k], float)[:, 0] for k in ("PI_min", "PI_max"))
        x = etas * (1.0 + 0.03 * (i - len(res["protocols"]) / 2))  # spread the bars apart
        style = dict(fmt="-o", ms=3, capsize=2, alpha=0.9 if p["fits"] else 0.35)
        ax.errorbar(x, mean, yerr=[mean - lo, hi - mean], color=f"C{i % 10}", **style)
    ax.axhline(res.get("paper_PI_mse", 59.18), color="k", ls="--", lw=1, label="paper: 59.18 %")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xscale("log")
    ax.set_ylim(max(-100.0, ax.get_ylim()[0]), 100.0)
    ax.set(
        xlabel="η (every gain)",
        ylabel="PI(MSE) [%]",
        title="The adaptive law on protocols fitted to the paper's fixed-gain row\n"
        "(mean and range over network seeds; faint: no fit within the tolerance)",
    )
    ax.legend(loc="lower right")
    fig.tight_layout()
    return fig


def identify_figure(t: np.ndarray, measured: np.ndarray, simulated: np.ndarray):
    """`wmrjax identify`: the identified model run free over the held-out part of the log,
    against the measured u and ω."""
    fig, ax = subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for i, (name, unit) in enumerate((("u", "m/s"), ("ω", "rad/s"))):
        ax[i].plot(t, measured[:, i], "k", lw=1, label="measured")
        ax[i].plot(t, simulated[:, i], "C3", lw=1, label="identified model")
        ax[i].set_ylabel(f"{name} [{unit}]")
        ax[i].grid(alpha=0.3)
    ax[0].legend(loc="upper right")
    ax[0].set_title("held-out part of the log: the model run free from its first sample")
    ax[1].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def gains_over_time(runs: dict, title: str = ""):
    """K(t) of each run of `runs` ({label: log}), one panel per gain."""
    first = next(iter(runs.values()))
    n = np.asarray(first["K"]).shape[1]
    fig, ax = subplots(1, n, figsize=(5 * n, 3.6))
    for i, (lab, log) in enumerate(runs.items()):
        K = np.asarray(log["K"])
        for j, name in enumerate(gain_names(n)):
            ax[j].plot(log["t"], K[:, j], color=f"C{i}", lw=1.2, label=lab)
            ax[j].set(xlabel="t [s]", ylabel=name, yscale="log")
            ax[j].grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig
