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
from .robot import M_bar_diag, S_A

SOURCES = ("exact", "analytic", "nn")


def exact(platform: Platform, s, e_c_prev, v_c, t0, Ts, n: int, integrator: str):
    """(J (3×2), (s_next, e_c_prev_next, τ)) from one forward-mode pass over the period."""

    def pose_next(vc):
        out = period(platform, s, e_c_prev, vc, t0, Ts, n, integrator)
        return out[0][:3], out

    return jax.jacfwd(pose_next, has_aux=True)(v_c)


def analytic(platform: Platform, theta: Array, Ts: Array) -> Array:
    """Eq. 52 over one period."""
    dv_dtau = jnp.diag(Ts / M_bar_diag(platform.robot))
    return (Ts * S_A(theta)) @ dv_dtau @ jnp.diag(platform.loop.kp)
