"""Issue 13's layout hypothesis, measured: the NN-adaptive loop of `numpy_vectorised.py` written
by hand in jax with the member axis LAST (every per-member array is (..., M)), jitted, scanned
over periods and substeps, its members sharded over the devices, and timed against the package's
sweep in the same process (`rollout.sweep`, members last since issue 13; when this loop was first
measured, at commit f185c5c, the package's sweep was vmapped).

vmap puts the member axis first, so a per-member (16, 4) weight is a (M, 16, 4) array whose last
axis of 4 is what XLA's CPU loops vectorise over; here it is (16, 4, M).  The equations are those
of `numpy_loop.py` (Eq. 25–40, 53–62) with the package's plant form (cos θ and sin θ carried as
states, `robot.dynamics_cs`), the PD loop's B̄⁻¹ written out, the network's products as
multiply-and-reduce over their small axes (no dot), and Adam with one step count for all members.

    python benchmarks/member_minor.py            # float32 and float64, 1024 members, 200 periods
    python benchmarks/member_minor.py --ynn      # with XLA's YNNPACK fusions on

`wmrjax.setup()` turns XLA's YNNPACK fusions off, leaving the reductions to XLA's own loop
emitter; `--ynn` keeps XLA's defaults, for both the member-minor loop and the package (the flag
is read once per process).

Not part of the package: a measurement of what the layout is worth (benchmarks/RESULTS.md,
"Ideas tested for speed").  It checks its MSE against wmrjax's for every member.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def make(p: dict, net: dict, N: int, dtype):
    """run(eta (3, M)) -> MSE (M,): the loop of `numpy_vectorised.run`, members last."""
    import jax
    import jax.numpy as jnp

    m, I_c, a, R, L = (float(p[k]) for k in ("m", "I_c", "a", "R", "L"))
    kp, kd = (np.asarray(p[k], float) for k in ("kp", "kd"))
    Ts, n = float(p["Ts"]), int(p["n"])
    dt = Ts / n
    gamma, beta = (np.asarray(p[k], float) for k in ("gamma", "beta"))
    Kmin, Kmax, lr, tau_max = p["K_min"], p["K_max"], float(p["lr"]), float(p["tau_max"])
    v, A, P = p["v"], p["A"], p["P"]
    Iw = I_c + m * a * a

    def col(x):  # a shared (k,) parameter as (k, 1), to broadcast over the members
        return jnp.asarray(np.asarray(x, float)[:, None], dtype)

    def ref(t):
        w = 2 * math.pi / P
        dy, ddy = A * w * jnp.cos(w * t), -A * w * w * jnp.sin(w * t)
        q = jnp.stack([v * t, A * jnp.sin(w * t), jnp.arctan2(dy, v)])
        return q, jnp.sqrt(v * v + dy * dy), v * ddy / (v * v + dy * dy)

    def wrap(q):
        return jnp.pi - jnp.mod(jnp.pi - q, 2 * jnp.pi)

    def field(z, tau):  # robot.dynamics_cs on z = (x, y, θ, u, ω, c, s), rows of (7, M)
        u, w, c, s = z[3], z[4], z[5], z[6]
        Fu, Fw = (tau[0] + tau[1]) / R, L * (tau[0] - tau[1]) / R
        return jnp.stack([u * c, u * s, w, a * w * w + Fu / m, (Fw - m * a * w * u) / Iw,
                          -s * w, c * w])  # fmt: skip

    def error(z, q_r):
        d0, d1 = q_r[0] - z[0], q_r[1] - z[1]
        c, s = jnp.cos(z[2]), jnp.sin(z[2])
        return jnp.stack([c * d0 + s * d1, -s * d0 + c * d1, wrap(q_r[2] - z[2])])

    def command(e, v_r, w_r, K):
        return jnp.stack([v_r * jnp.cos(e[2]) + K[0] * e[0],
                          w_r + K[1] * v_r * e[1] + K[2] * v_r * jnp.sin(e[2])])  # fmt: skip

    def matvec(W, x):  # Σ_j W[:, j] x[j]: (o, i, M), (i, M) -> (o, M), a reduce over i
        return jnp.sum(W * x[None], axis=1)

    def run(eta):
        M = eta.shape[1]

        def rep(x):
            x = jnp.asarray(np.asarray(x, float), dtype)
            return jnp.broadcast_to(x[..., None], (*x.shape, M))

        W = {k: rep(net[k]) for k in ("W1", "b1", "W2", "b2")}
        zeros = {k: jnp.zeros_like(w) for k, w in W.items()}
        s0 = rep(p["s0"])
        z0 = jnp.concatenate([s0, jnp.cos(s0[2:3]), jnp.sin(s0[2:3])])
        K0 = rep(p["K0"])
        q_r, v_r, w_r = ref(jnp.asarray(0.0, dtype))
        e_prev0 = command(error(z0, q_r), v_r, w_r, K0) - z0[3:5]

        def period(c, k):
            z, K, dK, e_prev, W, mo, ve, e2 = c
            t = k * Ts
            q_r, v_r, w_r = ref(t)
            e_p = error(z, q_r)
            v_c = command(e_p, v_r, w_r, K)
            e2 = e2 + e_p[0] ** 2 + e_p[1] ** 2
            z_old = jnp.concatenate([z[:5], jnp.cos(z[2:3]), jnp.sin(z[2:3])])

            def sub(c, _):
                z, e_prev = c
                e_c = v_c - z[3:5]
                g = col(kp) * e_c + col(kd) * (e_c - e_prev) / dt
                tau = jnp.stack([0.5 * R * (g[0] + g[1] / L), 0.5 * R * (g[0] - g[1] / L)])
                tau = jnp.clip(tau, -tau_max, tau_max)
                k1 = field(z, tau)
                k2 = field(z + 0.5 * dt * k1, tau)
                k3 = field(z + 0.5 * dt * k2, tau)
                k4 = field(z + dt * k3, tau)
                return (z + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), e_c), None

            (z, e_prev), _ = jax.lax.scan(sub, (z_old, e_prev), None, length=n)
            c0, s0 = z_old[5], z_old[6]
            d = z[:3] - z_old[:3]
            y = jnp.stack([c0 * d[0] + s0 * d[1], -s0 * d[0] + c0 * d[1], d[2]]) / Ts
            x = jnp.concatenate([v_c, z_old[3:5]])
            h = jnp.tanh(matvec(W["W1"], x) + W["b1"])
            r = matvec(W["W2"], h) + W["b2"] - y
            gz = matvec(jnp.swapaxes(W["W2"], 0, 1), r) * (1 - h * h)
            G = dict(W1=gz[:, None] * x[None], b1=gz, W2=r[:, None] * h[None], b2=r)
            kk = (k + 1).astype(dtype)
            c1, c2 = 1 - 0.9**kk, 1 - 0.999**kk
            mo = {q: (1 - 0.9) * G[q] + 0.9 * mo[q] for q in W}
            ve = {q: (1 - 0.999) * G[q] ** 2 + 0.999 * ve[q] for q in W}
            W = {q: W[q] - lr * ((mo[q] / c1) / (jnp.sqrt(ve[q] / c2) + 1e-8)) for q in W}
            h = jnp.tanh(matvec(W["W1"], x) + W["b1"])
            Ah = W["W2"] * (1 - h * h)[None]  # (3, 16, M)
            Jr = Ts * jnp.stack([matvec(Ah, W["W1"][:, i]) for i in range(2)], 1)  # (3, 2, M)
            J = jnp.stack([c0 * Jr[0] - s0 * Jr[1], s0 * Jr[0] + c0 * Jr[1], Jr[2]])
            q_r1, _, _ = ref(t + Ts)
            e1 = col(gamma) * error(z, q_r1)
            c, s = jnp.cos(z[2]), jnp.sin(z[2])
            row = jnp.stack([e1[0] * c - e1[1] * s, e1[0] * s + e1[1] * c, e1[2]])
            rJ = row[0] * J[0] + row[1] * J[1] + row[2] * J[2]  # (2, M)
            g = -jnp.stack([rJ[0] * e_p[0], rJ[1] * v_r * e_p[1], rJ[1] * v_r * jnp.sin(e_p[2])])
            dK = -eta * g + col(beta) * dK
            K = jnp.clip(K + dK, col(Kmin), col(Kmax))
            return (z, K, dK, e_prev, W, mo, ve, e2), None

        c = (z0, K0, jnp.zeros_like(K0), e_prev0, W, zeros, dict(zeros), jnp.zeros(M, dtype))
        c, _ = jax.lax.scan(period, c, jnp.arange(N, dtype=dtype))
        return c[-1] / N

    return run


def main(members: int = 1024, periods: int = 200, ynn: bool = False) -> list[dict]:
    import jax
    import jax.numpy as jnp
    from jax.sharding import NamedSharding, PartitionSpec

    import wmrjax

    wmrjax.setup(ynn=ynn, cache=False)  # cold compile times
    sys.path.insert(0, str(HERE))
    import run as bench

    rows = []
    for dtype in ("float32", "float64"):
        cfg, _, p, net = bench.numpy_problem(periods)
        etas = bench.etas_of(cfg.adaptation.eta, members)
        mesh = jax.make_mesh((len(jax.devices()),), ("members",))
        e = jax.device_put(
            jnp.asarray(etas.T, dtype), NamedSharding(mesh, PartitionSpec(None, "members"))
        )
        t0 = bench.time.perf_counter()
        minor = jax.jit(make(p, net, periods, getattr(jnp, dtype))).lower(e).compile()
        t_compile = bench.time.perf_counter() - t0
        package, e_pkg, _ = bench.compile_sweep(dtype, members, periods)
        t_minor, t_package = [], []
        for _ in range(6):  # alternated, so that the machine's load falls on both alike
            t_minor.append(bench.best_time(minor, e, repeats=2))
            t_package.append(bench.best_time(package, e_pkg, repeats=2))
        mse_minor, mse_package = np.asarray(minor(e)), np.asarray(package(e_pkg))
        rows.append(
            dict(
                dtype=dtype,
                members=members,
                devices=len(jax.devices()),
                member_minor_periods_per_s=members * periods / min(t_minor),
                package_periods_per_s=members * periods / min(t_package),
                ratio=min(t_package) / min(t_minor),
                xla_flags=os.environ.get("XLA_FLAGS", ""),
                member_minor_compile_s=t_compile,
                max_rel_mse_diff=float(np.max(np.abs(mse_minor - mse_package) / mse_package)),
            )
        )
        print(json.dumps(rows[-1]))
    return rows


if __name__ == "__main__":
    main(ynn="--ynn" in sys.argv[1:])
