"""The NN-adaptive closed loop in numpy, vectorised over members: what a careful numpy user would
write for a sweep (issue 13).  The same equations as `numpy_loop.py` (Eq. 25–40, 53–62), one
Python loop over periods and substeps, every array with a leading member axis; each member has
its own η (the sweep's axis), everything else is shared.  Float64, single-threaded numpy.

Adam is in the folded form of `wmrjax.direct_model.adam` (one division per weight), so that the
speed comparison is of the same arithmetic; the scalar loop keeps Algorithm 1's form.  Not part
of the package: nothing imports it but `benchmarks/run.py`, which checks that every member gives
the scalar loop's MSE and wmrjax's.
"""

from __future__ import annotations

import numpy as np
from numpy_loop import reference_sinusoid, rk4


def _wrap(a):
    return np.pi - (np.pi - a) % (2 * np.pi)


def _Te(th):
    """T_e(θ) of each member, (M, 3, 3)."""
    c, s = np.cos(th), np.sin(th)
    z, o = np.zeros_like(th), np.ones_like(th)
    return np.stack(
        [np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def run(p: dict, net: dict, N: int, eta: np.ndarray) -> dict:
    """p, net as `numpy_loop.run`; eta (M, 3), one learning rate per member and gain."""
    eta = np.asarray(eta, float)
    M = eta.shape[0]
    m, I_c, a, R, L = p["m"], p["I_c"], p["a"], p["R"], p["L"]
    kp, kd, Ts, n = np.asarray(p["kp"]), np.asarray(p["kd"]), p["Ts"], p["n"]
    gamma, beta = np.asarray(p["gamma"]), np.asarray(p["beta"])
    Kmin, Kmax, lr = np.asarray(p["K_min"]), np.asarray(p["K_max"]), p["lr"]
    params = {k: np.repeat(np.asarray(net[k], float)[None], M, 0) for k in ("W1", "b1", "W2", "b2")}
    adam = {k: [np.zeros_like(w), np.zeros_like(w)] for k, w in params.items()}
    BinvT = (0.5 * R * np.array([[1.0, 1.0 / L], [1.0, -1.0 / L]])).T
    dt = Ts / n

    def f(s, tau):
        th, u, w = s[:, 2], s[:, 3], s[:, 4]
        Fu = (tau[:, 0] + tau[:, 1]) / R
        Fw = L * (tau[:, 0] - tau[:, 1]) / R
        return np.stack(
            [u * np.cos(th), u * np.sin(th), w, a * w * w + Fu / m,
             (Fw - m * a * w * u) / (I_c + m * a * a)], -1
        )  # fmt: skip

    def error(s, q_r):
        d = q_r - s[:, :3]
        c, sn = np.cos(s[:, 2]), np.sin(s[:, 2])
        return np.stack([c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1],
                         _wrap(q_r[2] - s[:, 2])], -1)  # fmt: skip

    def command(e, v_r, w_r, K):
        return np.stack(
            [v_r * np.cos(e[:, 2]) + K[:, 0] * e[:, 0],
             w_r + K[:, 1] * v_r * e[:, 1] + K[:, 2] * v_r * np.sin(e[:, 2])], -1
        )  # fmt: skip

    ref = (p["v"], p["A"], p["P"])
    s = np.repeat(np.asarray(p["s0"], float)[None], M, 0)
    K = np.repeat(np.asarray(p["K0"], float)[None], M, 0)
    dK = np.zeros((M, 3))
    q_r, v_r, w_r = reference_sinusoid(0.0, *ref)
    e_prev = command(error(s, q_r), v_r, w_r, K) - s[:, 3:]
    e2, smc_u, smc_w = np.zeros(M), np.zeros(M), np.zeros(M)
    for k in range(N):
        t = k * Ts
        q_r, v_r, w_r = reference_sinusoid(t, *ref)
        e_p = error(s, q_r)
        v_c = command(e_p, v_r, w_r, K)
        e2 += e_p[:, 0] ** 2 + e_p[:, 1] ** 2
        smc_u += np.abs(v_c[:, 0])
        smc_w += np.abs(v_c[:, 1])
        s_old = s
        for _ in range(n):  # the PD loop and RK4, torque held over each substep
            e_c = v_c - s[:, 3:]
            tau = np.clip(
                (kp * e_c + kd * (e_c - e_prev) / dt) @ BinvT, -p["tau_max"], p["tau_max"]
            )
            s = rk4(f, s, tau, dt)
            e_prev = e_c
        # the direct model: one Adam step per member on (u_c, ω_c, u, ω) -> Δpose / T_s
        W1, b1, W2, b2 = (params[k] for k in ("W1", "b1", "W2", "b2"))
        Te_old = _Te(s_old[:, 2])
        x = np.concatenate([v_c, s_old[:, 3:]], -1)
        y = np.einsum("mij,mj->mi", Te_old, s[:, :3] - s_old[:, :3]) / Ts
        z = np.tanh(np.einsum("mhi,mi->mh", W1, x) + b1)
        r = np.einsum("moh,mh->mo", W2, z) + b2 - y
        gz = np.einsum("moh,mo->mh", W2, r) * (1 - z * z)
        grads = dict(
            W1=gz[:, :, None] * x[:, None, :], b1=gz, W2=r[:, :, None] * z[:, None, :], b2=r
        )
        # Adam in the folded form wmrjax uses (`direct_model.adam`): one division per weight
        c1, c2 = 1 - 0.9 ** (k + 1), 1 - 0.999 ** (k + 1)
        alpha, eps_hat = lr * np.sqrt(c2) / c1, 1e-8 * np.sqrt(c2)
        for name, g in grads.items():
            mom, vel = adam[name]
            mom *= 0.9
            mom += 0.1 * g
            vel *= 0.999
            vel += 0.001 * g * g
            params[name] -= alpha * mom / (np.sqrt(vel) + eps_hat)
        # its input Jacobian (Eq. 62), rotated into the world frame
        W1, b1, W2 = params["W1"], params["b1"], params["W2"]
        z = np.tanh(np.einsum("mhi,mi->mh", W1, x) + b1)
        Jr = Ts * np.einsum("moh,mhi->moi", W2 * (1 - z * z)[:, None, :], W1[:, :, :2])
        J = np.einsum("mji,mjk->mik", Te_old, Jr)
        # the gain update (Eq. 37–40) at the next sample
        q_r1, _, _ = reference_sinusoid(t + Ts, *ref)
        e_p1 = error(s, q_r1)
        zero = np.zeros(M)
        dvdK = np.stack(
            [np.stack([e_p[:, 0], zero, zero], -1),
             np.stack([zero, v_r * e_p[:, 1], v_r * np.sin(e_p[:, 2])], -1)], -2
        )  # fmt: skip
        row = np.einsum("mi,mij->mj", gamma * e_p1, _Te(s[:, 2]))
        g = -np.einsum("mk,mkl->ml", np.einsum("mj,mjk->mk", row, J), dvdK)
        dK = -eta * g + beta * dK
        K = np.clip(K + dK, Kmin, Kmax)
    return dict(mse=e2 / N, smc_u=smc_u, smc_w=smc_w, K=K)
