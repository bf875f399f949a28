"""Figures.  Each function takes host arrays, draws one figure and returns it (the CLI saves it);
the arrays it plots are the log's, unchanged, so tests can check the data handed to matplotlib."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import metrics  # noqa: E402


def run_figure(log: dict, title: str = ""):
    """x–y path against the reference, the tracking errors and the gains over time."""
    log = metrics.unwrap_log(log)
    t, s, q_r, e_p = log["t"], log["s"], log["q_r"], log["e_p"]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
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
    for i, name in enumerate(["$K_x$", "$K_y$", r"$K_\theta$"]):
        ax[2].plot(t, K[:, i] / K[0, i], label=f"{name} / {K[0, i]:.3g}")
    ax[2].set(xlabel="t [s]", title="gains relative to their initial values")
    ax[2].legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def jacobian_figure(log: dict, title: str = ""):
    """The six entries of J (Eq. 34) over time, one panel each, for every source."""
    t = log["t"]
    fig, ax = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    rows, cols = ("x", "y", r"\theta"), ("u_c", r"\omega_c")
    styles = {"exact": ("k", "-"), "analytic": ("C3", "--"), "nn": ("C0", "-")}
    for i in range(3):
        for j in range(2):
            a = ax[i, j]
            for name, (c, ls) in styles.items():
                a.plot(t, log[f"J_{name}"][:, i, j], color=c, ls=ls, lw=1.2, label=name)
            a.set_ylabel(rf"$\partial {rows[i]}/\partial {cols[j]}$")
    ax[0, 0].legend()
    ax[2, 0].set_xlabel("t [s]")
    ax[2, 1].set_xlabel("t [s]")
    fig.suptitle(title or "J = ∂q(k+1)/∂v_c(k) by source (Eq. 34)")
    fig.tight_layout()
    return fig
