"""The three sources of J = ∂q(k+1)/∂v_c (Eq. 34), MODEL.md "Jacobian sources".

- exact: `jax.jacfwd` of the true platform's pose one period ahead with respect to the held
  command, through the PD loop and every substep (Sec. 3.1 without its approximations).  The
  primal comes out as `aux`, so the step and its Jacobian cost one forward-mode pass.
- analytic: Eq. 52 read over one period, J ≈ (T_s S_A(θ)) diag(T_s/m, T_s/(I_c + m a²)) K_P
  (Eq. 44, 48, 50 with ∫ dt = T_s), from the true parameters.
- nn: the input Jacobian of the direct-model network (Eq. 56–62), `direct_model.jacobian`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from .platform import Platform, period
from .robot import S_A, M_bar_diag

SOURCES = ("exact", "analytic", "nn")


def exact(platform: Platform, s, e_c_prev, v_c, t0, Ts, n: int, integrator: str, noise=None):
    """(J (3×2), (s_next, e_c_prev_next, τ)) from one forward-mode pass over the period."""

    def pose_next(vc):
        out = period(platform, s, e_c_prev, vc, t0, Ts, n, integrator, noise)
        return out[0][:3], out

    return jax.jacfwd(pose_next, has_aux=True)(v_c)


def analytic(platform: Platform, theta: Array, Ts: Array) -> Array:
    """Eq. 52 over one period."""
    dv_dtau = jnp.diag(Ts / M_bar_diag(platform.robot))
    return (Ts * S_A(theta)) @ dv_dtau @ jnp.diag(platform.loop.kp)


def compare(log: dict, gamma) -> dict:
    """How `analytic` and `nn` compare with `exact` along a run logged with every source.

    Per period: the relative Frobenius error ‖J − J_exact‖/‖J_exact‖; the gain gradient each J
    would give (Eq. 37, with the run's own e_p(k), e_p(k+1), θ(k+1)); the cosine between that
    gradient and the exact one; and, per gain, whether the update has the exact one's sign.
    """
    import numpy as np

    from .adaptation import gain_gradient

    Je = np.asarray(log["J_exact"])
    e_p, s, v_r = (np.asarray(log[k]) for k in ("e_p", "s", "v_r"))
    grad = jax.vmap(gain_gradient, in_axes=(0, 0, 0, 0, 0, None))

    def g(J):
        return np.asarray(grad(e_p[1:], s[1:, 2], J[:-1], e_p[:-1], v_r[:-1], jnp.asarray(gamma)))

    ge = g(Je)
    out = {}
    for name in ("analytic", "nn"):
        J = np.asarray(log[f"J_{name}"])
        rel = np.linalg.norm(J - Je, axis=(1, 2)) / np.linalg.norm(Je, axis=(1, 2))
        gs = g(J)
        cos = np.sum(gs * ge, 1) / (np.linalg.norm(gs, axis=1) * np.linalg.norm(ge, axis=1))
        live = np.linalg.norm(ge, axis=1) > 0
        same = np.sign(gs) == np.sign(ge)
        out[name] = dict(
            rel_frobenius_median=float(np.median(rel)),
            rel_frobenius_mean=float(np.mean(rel)),
            rel_frobenius_p90=float(np.percentile(rel, 90)),
            gradient_cosine_median=float(np.median(cos[live])),
            gradient_cosine_mean=float(np.mean(cos[live])),
            same_sign_share=dict(
                zip(("K_x", "K_y", "K_theta"), np.mean(same[live], 0).round(6).tolist())
            ),
            gradient_norm_ratio_median=float(
                np.median(np.linalg.norm(gs[live], axis=1) / np.linalg.norm(ge[live], axis=1))
            ),
        )
    return out
