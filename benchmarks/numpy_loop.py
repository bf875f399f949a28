"""The NN-adaptive closed loop written the way a researcher would write it in numpy: a Python loop
over control periods and substeps, one robot at a time.  It is the benchmark's baseline and a
cross-check of wmrjax: the same equations (Eq. 25–40, 53–62) with the same initial network, so it
must give the same MSE.

Not part of the package: nothing imports it but `benchmarks/run.py`.
"""

from __future__ import annotations

import math

import numpy as np


def reference_sinusoid(t, v, A, P):
    """(x_r, y_r, θ_r), v_r, ω_r of the sinusoid p = (v t, A sin(2π t/P)) by hand."""
    w = 2 * math.pi / P
    x, y = v * t, A * math.sin(w * t)
    dx, dy = v, A * w * math.cos(w * t)
    ddx, ddy = 0.0, -A * w * w * math.sin(w * t)
    sp2 = dx * dx + dy * dy
    return np.array([x, y, math.atan2(dy, dx)]), math.sqrt(sp2), (dx * ddy - dy * ddx) / sp2


def rk4(f, s, tau, dt):
    """One RK4 step of ds/dt = f(s, τ) with τ held (numpy, any leading member axes)."""
    k1 = f(s, tau)
    k2 = f(s + 0.5 * dt * k1, tau)
    k3 = f(s + 0.5 * dt * k2, tau)
    k4 = f(s + dt * k3, tau)
    return s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def wrap(a):
    return math.pi - (math.pi - a) % (2 * math.pi)


def run(p: dict, net: dict, N: int) -> dict:
    """p: plant, controller and adaptation parameters; net: initial weights W1 b1 W2 b2."""
    m, I_c, a, R, L = p["m"], p["I_c"], p["a"], p["R"], p["L"]
    kp, kd, Ts, n = np.asarray(p["kp"]), np.asarray(p["kd"]), p["Ts"], p["n"]
    gamma, eta, beta = np.asarray(p["gamma"]), np.asarray(p["eta"]), np.asarray(p["beta"])
    Kmin, Kmax, lr = np.asarray(p["K_min"]), np.asarray(p["K_max"]), p["lr"]
    W1, b1, W2, b2 = (np.array(net[k]) for k in ("W1", "b1", "W2", "b2"))
    adam = {
        k: [np.zeros_like(w), np.zeros_like(w)]
        for k, w in (("W1", W1), ("b1", b1), ("W2", W2), ("b2", b2))
    }
    Binv = 0.5 * R * np.array([[1.0, 1.0 / L], [1.0, -1.0 / L]])
    dt = Ts / n

    def f(s, tau):
        th, u, w = s[2], s[3], s[4]
        Fu = (tau[0] + tau[1]) / R
        Fw = L * (tau[0] - tau[1]) / R
        return np.array(
            [
                u * math.cos(th),
                u * math.sin(th),
                w,
                a * w * w + Fu / m,
                (Fw - m * a * w * u) / (I_c + m * a * a),
            ]
        )

    def Te(th):
        c, s = math.cos(th), math.sin(th)
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])

    def error(s, q_r):
        e = Te(s[2]) @ (q_r - s[:3])
        e[2] = wrap(q_r[2] - s[2])
        return e

    def command(e, v_r, w_r, K):
        return np.array(
            [
                v_r * math.cos(e[2]) + K[0] * e[0],
                w_r + K[1] * v_r * e[1] + K[2] * v_r * math.sin(e[2]),
            ]
        )

    ref = (p["v"], p["A"], p["P"])
    s = np.array(p["s0"], float)
    K = np.array(p["K0"], float)
    dK = np.zeros(3)
    q_r, v_r, w_r = reference_sinusoid(0.0, *ref)
    e_prev = command(error(s, q_r), v_r, w_r, K) - s[3:]
    step = 0
    e2 = smc_u = smc_w = 0.0
    for k in range(N):
        t = k * Ts
        q_r, v_r, w_r = reference_sinusoid(t, *ref)
        e_p = error(s, q_r)
        v_c = command(e_p, v_r, w_r, K)
        e2 += e_p[0] ** 2 + e_p[1] ** 2
        smc_u += abs(v_c[0])
        smc_w += abs(v_c[1])
        s_old = s.copy()
        for _ in range(n):  # the PD loop and RK4, torque held over each substep
            e_c = v_c - s[3:]
            tau = Binv @ (kp * e_c + kd * (e_c - e_prev) / dt)
            tau = np.clip(tau, -p["tau_max"], p["tau_max"])
            s = rk4(f, s, tau, dt)
            e_prev = e_c
        # the direct model: one Adam step on (u_c, ω_c, u, ω) -> robot-frame Δpose / T_s
        x = np.concatenate([v_c, s_old[3:]])
        y = Te(s_old[2]) @ (s[:3] - s_old[:3]) / Ts
        z = np.tanh(W1 @ x + b1)
        r = W2 @ z + b2 - y
        gz = (W2.T @ r) * (1 - z * z)
        grads = {"W1": np.outer(gz, x), "b1": gz, "W2": np.outer(r, z), "b2": r}
        step += 1
        params = {"W1": W1, "b1": b1, "W2": W2, "b2": b2}
        for name, g in grads.items():
            mom, vel = adam[name]
            mom[...] = 0.9 * mom + 0.1 * g
            vel[...] = 0.999 * vel + 0.001 * g * g
            mh, vh = mom / (1 - 0.9**step), vel / (1 - 0.999**step)
            params[name] -= lr * mh / (np.sqrt(vh) + 1e-8)
        # its input Jacobian (Eq. 62), rotated into the world frame
        z = np.tanh(W1 @ x + b1)
        J = Te(s_old[2]).T @ (Ts * (W2 * (1 - z * z)) @ W1[:, :2])
        # the gain update (Eq. 37–40) at the next sample
        q_r1, _, _ = reference_sinusoid(t + Ts, *ref)
        e_p1 = error(s, q_r1)
        dvdK = np.array([[e_p[0], 0, 0], [0, v_r * e_p[1], v_r * math.sin(e_p[2])]])
        g = -(gamma * e_p1) @ Te(s[2]) @ J @ dvdK
        dK = -eta * g + beta * dK
        K = np.clip(K + dK, Kmin, Kmax)
    return dict(mse=e2 / N, smc_u=smc_u, smc_w=smc_w, K=K)
