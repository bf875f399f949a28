"""Where the NN-adaptive loop spends its time: each part on its own for 1024 members, scanned over
200 periods, in ns per member-period (float32 unless asked, one device).  Run by hand:

    python benchmarks/profile_parts.py           # members last, as `rollout.sweep` runs them
    python benchmarks/profile_parts.py --vmap    # vmapped, member axis first (before members last)
    python benchmarks/profile_parts.py --float64 # in float64 (either layout)
    python benchmarks/profile_parts.py --ops     # single elementwise ops, both dtypes

Parts: one control period of the plant with cos θ, sin θ as states (`platform.period`, as used)
and with θ alone (`robot.dynamics`, 8 transcendental calls per substep); the reference; one
online training step of the direct-model network with the package's Adam and with SGD; its
input Jacobian.  Members last, every part is the package's function called on arrays with a
trailing member axis (`wmrjax.members`), the shared parameters with a member axis of 1.
"""

from __future__ import annotations

import sys
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import optax

import wmrjax
from wmrjax import direct_model, references
from wmrjax.controllers import pd_torque
from wmrjax.integrators import rk4
from wmrjax.platform import period
from wmrjax.robot import dynamics

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import best_time  # noqa: E402

wmrjax.setup(cache=False)

B, N = 1024, 200


def bench(name, body, carry):
    f = jax.jit(lambda c: jax.lax.scan(lambda c, k: (body(c, k), None), c, jnp.arange(N))[0])
    print(f"{name:28s} {best_time(f, carry, 3) / N / B * 1e9:8.1f} ns per member-period")


def period_theta(pl, s, e_prev, v_c, Ts, n):
    """The same period integrated in θ form (robot.dynamics): the pre-optimisation plant."""
    dt = Ts / n

    def sub(c, j):
        s, e_prev = c
        e_c = v_c - s[3:]
        tau = pd_torque(e_c, e_prev, dt, pl.loop, pl.robot)
        d = jnp.zeros_like(e_prev)
        return (rk4(lambda z, t: dynamics(z, tau, d, pl.robot))(s, j * dt, dt), e_c), None

    return jax.lax.scan(sub, (s, e_prev), jnp.arange(n, dtype=s.dtype))[0][0]


def main(vmap: bool = False, dtype: str = "float32"):
    cfg = wmrjax.load(
        Path(__file__).resolve().parents[1] / "configs/table1.toml",
        [f"sim.dtype='{dtype}'", "network.warmup=0"],
    )
    pb = wmrjax.to_problem(cfg)
    dt = jnp.dtype(dtype)
    s0 = jnp.broadcast_to(pb.s0, (B, 5)) + jnp.linspace(0, 1, B, dtype=dt)[:, None] * 0.01
    vc = jnp.array([0.3, 0.1], dt)
    e0 = jnp.zeros(2, dt)
    model = direct_model.init(jax.random.key(0), "increment", 16, dt)
    params, static = eqx.partition(model, eqx.is_array)
    P = jax.tree.map(lambda x: jnp.broadcast_to(x, (B, *x.shape)), params)
    opts = (("adam", direct_model.adam(1e-3)), ("sgd", optax.sgd(1e-3)))
    if vmap:

        def over(f):  # f over the members' leading axis
            return jax.vmap(f)

        def first(x):  # each member's first component, kept as an axis
            return x[:, :1]

        def shared(x):
            return x

    else:  # members last: each member's arrays (..., B), the shared ones (..., 1)

        def over(f):
            return f

        def first(x):
            return x[:1]

        def shared(x):
            return jax.tree.map(lambda a: a[..., None] if eqx.is_array(a) else a, x)

        s0 = s0.T
        P = jax.tree.map(lambda x: jnp.moveaxis(x, 0, -1), P)
        pb = shared(pb)  # the reference kind, a static int, stays one kind
        vc, e0 = shared(vc), jnp.zeros((2, B), dt)  # e0: a scan carry, each member's own
    pl, Ts = pb.platform, pb.Ts
    bench(
        "plant period (cos/sin states)",
        lambda c, k: over(lambda s: period(pl, s, e0, vc, k * Ts, Ts, pb.n)[0])(c),
        s0,
    )
    bench(
        "plant period (θ form)",
        lambda c, k: over(lambda s: period_theta(pl, s, e0, vc, Ts, pb.n))(c),
        s0,
    )

    def reference(c, k):
        q_r = over(lambda s: references.evaluate(k * Ts + s[0], pb.ref)[0])(c)
        return c + 0 * first(q_r)

    bench("reference", reference, s0)
    for name, opt in opts:

        def train(c, k, opt=opt):
            P, O, s = c

            def one(p, o, s):
                x = direct_model.features("increment", vc, s)
                m, o = direct_model.train_step(eqx.combine(p, static), o, x, s[:3], opt)
                return eqx.filter(m, eqx.is_array), o

            P, O = over(one)(P, O, s)
            return P, O, s

        bench(f"network training ({name})", train, (P, over(opt.init)(P), s0))

    def jac(c, k):
        P, s = c

        def one(p, s):
            J = direct_model.jacobian(eqx.combine(p, static), "increment", vc, s, Ts)
            return s + 1e-9 * jnp.sum(J[:, 0], axis=0)  # keeps J live

        return P, over(one)(P, s)

    bench("network input Jacobian", jac, (P, s0))


def ops():
    """ns per element of single elementwise ops on a (16, 512) array, one device, each applied
    200 times in a loop (x ← f(x)/2 + 0.1, so that nothing folds), less the loop's own cost (the
    identity's): the C library's cos and sin as XLA calls them, `wmrjax.trig.cos_sin`, and the
    arithmetic around them."""
    from wmrjax import trig

    reps = 200
    for dtype in (jnp.float32, jnp.float64):
        x = jnp.linspace(-2, 2, 16 * 512, dtype=dtype).reshape(16, 512)

        def per_element(f):
            g = jax.jit(lambda x: jax.lax.fori_loop(0, reps, lambda i, x: f(x) * 0.5 + 0.1, x))
            return best_time(g, x, 5) / reps / x.size * 1e9

        base = per_element(lambda x: x)
        for name, f in (
            ("jnp.sin", jnp.sin),
            ("jnp.cos", jnp.cos),
            ("trig.cos_sin (both)", lambda x: sum(trig.cos_sin(x))),
            ("division", lambda x: 1 / (x + 3)),
            ("square root", lambda x: jnp.sqrt(x + 3)),
            ("tanh", jnp.tanh),
            ("multiply-add", lambda x: x * 0.3 + x),
        ):
            cost = per_element(f) - base
            print(f"{jnp.dtype(dtype).name:8s} {name:20s} {cost:6.2f} ns per element")


if __name__ == "__main__":
    if "--ops" in sys.argv[1:]:
        raise SystemExit(ops())
    main(
        vmap="--vmap" in sys.argv[1:], dtype="float64" if "--float64" in sys.argv[1:] else "float32"
    )
