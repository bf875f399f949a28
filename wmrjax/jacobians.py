"""Sources of J = ∂q(k+1)/∂v_c (Eq. 34), MODEL.md "Jacobian sources", as types.

A source is an `AbstractJacobian`: `init(pb, key)` gives its own state and `observe` returns J
for the period just run (and its next state).  `Problem.gains` uses one (`adaptation.Adaptive`);
`rollout.run(pb, record=(...))` logs any tuple of them beside it, for comparison.

- `Exact` (an oracle): `jax.jacfwd` of the true platform's pose one period ahead with respect to
  the held command, through the platform's loop and every substep (Sec. 3.1 without its
  approximations).  It knows the true plant and the noise that hits it: an upper bound on what
  any source can give.  Asking for it makes the period itself run in forward mode
  (`linearise`), so the step and its Jacobian cost one pass.
- `Analytic`: Eq. 52 read over one period, J ≈ (T_s S_A(θ)) diag(T_s/m, T_s/(I_c + m a²)) K_P
  (Eq. 44, 48, 50 with ∫ dt = T_s), from the true parameters of the PD platform; on the
  velocity-input model the same first-order reading gives (T_s S_A(θ)) diag(T_s/θ1, T_s/θ2).
- `Nominal`: `jax.jacfwd` of a *nominal model* of the platform, what a model-based user could
  really compute: the platform with its mass and inertia wrong by the stated
  `[adaptation] nominal_error` (by default 30 % light; θ1, θ2 on the velocity-input model), no
  disturbance and no noise, run from the measured sample with the PD memory rebuilt from the
  last command.  Realistic where `Exact` is an oracle.
- `direct_model.Network`: the input Jacobian of the direct-model network (Eq. 56–62), learnt
  online.

What each differentiates under a control delay (`[sim] control_delay = 1`, the command made at
sample k is sent at k+1): every source gives ∂q(k+1)/∂v_c of the command *sent* in period k,
which is the one made a period earlier.  `Exact` is then the exact sensitivity of the plant to
that sent command but not the gradient of F with respect to the gains of this sample (those act
one period later), so it is no longer the exact gradient of Eq. 32; the others approximate the
same sensitivity.
"""

from __future__ import annotations

import abc
from typing import ClassVar, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from . import members
from .platform import PDLoop, VelocityInput
from .robot import S_A, M_bar_diag


class Observation(NamedTuple):
    """What a source may learn from after period k: the sample s_k, its measured copy (velocity
    noise added), the command v_c(k) sent and the sample s_{k+1}."""

    s: Array
    s_meas: Array
    v_c: Array
    s1: Array
    Ts: Array


class AbstractJacobian(eqx.Module):
    name: ClassVar[str]
    forward: ClassVar[bool] = False  # needs the period run in forward mode (`linearise`)

    @classmethod
    def applies_to(cls, platform_type) -> bool:
        """Whether this source is defined for a platform of that type (all by default)."""
        return True

    def init(self, pb, key: Array):
        """The source's own state before the first period (none by default)."""
        return ()

    @abc.abstractmethod
    def observe(self, pb, state, obs: Observation, J_forward):
        """(J (3×2), next state) for the period just run; J_forward is the forward-mode
        Jacobian of the period when some source asked for it, else None."""


class Exact(AbstractJacobian):
    name: ClassVar[str] = "exact"
    forward: ClassVar[bool] = True

    def observe(self, pb, state, obs, J_forward):
        return J_forward, state


class Analytic(AbstractJacobian):
    """Eq. 52 needs the first-order response of v to v_c: M̄⁻¹ K_P for the PD loop,
    diag(1/θ1, 1/θ2) for the velocity-input model; it is not defined for the dynamic-level
    controller."""

    name: ClassVar[str] = "analytic"

    @classmethod
    def applies_to(cls, platform_type) -> bool:
        return issubclass(platform_type, (PDLoop, VelocityInput))

    def observe(self, pb, state, obs, J_forward):
        return analytic(pb.platform, obs.s[2], obs.Ts), state


class Nominal(AbstractJacobian):
    """Forward-mode autodiff through the nominal model `nominal_model(platform, error)`."""

    name: ClassVar[str] = "nominal"
    error: Array  # relative error of the model's mass and inertia (θ1, θ2)

    @classmethod
    def applies_to(cls, platform_type) -> bool:
        return issubclass(platform_type, (PDLoop, VelocityInput))

    def init(self, pb, key):
        return pb.s0[3:]  # the last command sent: as if holding the initial velocity

    def observe(self, pb, state, obs, J_forward):
        model = nominal_model(pb.platform, self.error)
        s = obs.s_meas
        memory = model.init(None, s, state)  # the PD memory from the last command

        def pose_next(vc):
            t0 = jnp.zeros_like(obs.Ts)  # the model has no disturbance: its clock is unused
            return model.period(memory, s, vc, t0, obs.Ts, pb.n, pb.integrator)[0][:3]

        return members.jacfwd(pose_next, obs.v_c), obs.v_c


def nominal_model(platform: PDLoop | VelocityInput, error: Array):
    """The platform as a model-based user would model it: mass and inertia × (1 + error) (on the
    velocity-input model its mass-like and inertia-like θ1, θ2), no disturbance."""
    dist = platform.disturbance
    model = eqx.tree_at(lambda p: p.disturbance.d, platform, jnp.zeros_like(dist.d))
    if isinstance(platform, VelocityInput):
        return eqx.tree_at(lambda p: p.theta, model, model.theta.at[:2].multiply(1.0 + error))
    r = model.robot
    return eqx.tree_at(
        lambda p: (p.robot.m, p.robot.I_c), model, (r.m * (1.0 + error), r.I_c * (1.0 + error))
    )


def label(name: str) -> str:
    """A source's name as reports print it: the exact one is always called an oracle."""
    return "exact (an oracle)" if name == "exact" else name


def linearise(sources, period_fn, v_c):
    """((s_next, platform state, τ), J_forward): the period under v_c, in forward mode with the
    Jacobian of the next pose when a source asks for it (J_forward is None otherwise)."""
    if not any(src.forward for src in sources):
        return period_fn(v_c), None

    def pose_next(vc):
        out = period_fn(vc)
        return out[0][:3], out

    J, out = members.jacfwd(pose_next, v_c, has_aux=True)
    return out, J


def exact(platform: PDLoop, s, e_c_prev, v_c, t0, Ts, n: int, integrator: str, noise=None):
    """(J (3×2), (s_next, e_c_prev_next, τ)) of the PD platform from one forward-mode pass."""
    out, J = linearise(
        (Exact(),), lambda vc: platform.period(e_c_prev, s, vc, t0, Ts, n, integrator, noise), v_c
    )
    return J, out


def analytic(platform: PDLoop | VelocityInput, theta: Array, Ts: Array) -> Array:
    """Eq. 52 over one period, J ≈ (T_s S_A(θ)) T_s ∂v̇/∂v_c: the PD loop's
    diag(T_s/m, T_s/(I_c + m a²)) K_P, or, on the velocity-input model, whose u̇ and ω̇ take
    u_ref/θ1 and ω_ref/θ2, diag(T_s/θ1, T_s/θ2)."""
    if isinstance(platform, VelocityInput):
        return (Ts * S_A(theta)) * (Ts / platform.theta[:2])[None]  # columns × the diagonal
    dv_dtau = Ts / M_bar_diag(platform.robot)
    return (Ts * S_A(theta)) * dv_dtau[None] * platform.loop.kp[None]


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
    for name in [k[2:] for k in log if k.startswith("J_") and k != "J_exact"]:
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
