"""Sources of J = ∂q(k+1)/∂v_c (Eq. 34) as types (docs/MODEL.md §Jacobian sources).

An `AbstractJacobian` has its `name` (`[adaptation] jacobian`), `label` and plot `style`;
`init(pb, key)` gives its state, `observe` J for the period just run.  `Problem.gains` uses one,
`rollout.run(pb, record=(...))` logs others; `SOURCES` lists them, from any module.

- `Exact`, an oracle: `jax.jacfwd` of the true platform's next pose with respect to the held
  command, through its loop, limits and substeps; asking for it runs the period in forward mode
  (`linearise`), so the step and J cost one pass.
- `Nominal` (base `AbstractModelBased`): the same through the platform with its mass and
  inertia (θ1, θ2) off by `[adaptation] nominal_error`, no disturbance or noise: what a
  model-based user computes; of the simulated platform, or of the config's (`nominal_of`).
- `Analytic`: Eq. 52 over one period (`AbstractPlatform.first_order`).
- `direct_model.Network`: the network's input Jacobian (Eq. 56–62), learnt online.
Under a control delay every source gives the sensitivity to the command sent in period k.
"""

from __future__ import annotations

import abc
from typing import ClassVar, NamedTuple

import equinox as eqx
import jax.numpy as jnp
from jax import Array
from jaxtyping import Float

from . import members
from .platform import AbstractPlatform
from .robot import S_A, S_C
from .variants import Registry


class Observation(NamedTuple):
    """What a source may learn from after period k: the sample s_k, its measured copy (velocity
    noise added), the command v_c(k) sent and the sample s_{k+1}."""

    s: Array
    s_meas: Array
    v_c: Array
    s1: Array
    Ts: Array
    t: Array  # t_k, when the period began


class AbstractJacobian(eqx.Module):
    name: ClassVar[str]
    label: ClassVar[str]  # as reports print it
    style: ClassVar[tuple[str, str]] = ("C4", "-.")  # (colour, line style) in the plots
    forward: ClassVar[bool] = False  # needs the period run in forward mode (`linearise`)

    @classmethod
    def describe(cls, reading: str | None = None) -> str:
        """The label, with the network's reading where it has one (`direct_model.Network`)."""
        return cls.label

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
    label: ClassVar[str] = "exact J (an oracle)"
    style: ClassVar[tuple[str, str]] = ("k", "-")
    forward: ClassVar[bool] = True

    def observe(self, pb, state, obs, J_forward):
        return J_forward, state


class AbstractModelBased(AbstractJacobian):
    """A source computed from the nominal model `platform.nominal(error)`: `model_jacobian`
    is that model's J by forward-mode autodiff; a final subclass's `observe` reads it."""

    error: eqx.AbstractVar[Array]  # relative error of the model's mass and inertia (θ1, θ2)
    model: eqx.AbstractVar[AbstractPlatform | None]  # the platform it models; None: simulated

    @classmethod
    def applies_to(cls, platform_type) -> bool:
        return platform_type.defines("nominal")

    def init(self, pb, key):
        return pb.s0[3:]  # the setpoint last acted on: the initial velocity, as the platform's

    def model_jacobian(self, pb, state, obs):
        """(J of the model, the setpoint it models the robot at) for the period just run."""
        model = (pb.platform if self.model is None else self.model).nominal(self.error)
        s = obs.s_meas
        memory = model.init(None, s, model.limit(state), acted=state)  # from the last setpoint

        known = getattr(model, "change", None) is not None  # `platform.Change.model_knows`

        def pose_next(vc):
            # the model has no disturbance: its clock is unused unless it knows of a change
            t0 = obs.t if known else jnp.zeros_like(obs.Ts)
            return pb.tracked(model.period(memory, s, vc, t0, obs.Ts, pb.n, pb.integrator)[0][:3])

        acted = model.ramp(memory[0], obs.v_c, obs.Ts)  # the setpoint it models the robot at
        return members.jacfwd(pose_next, obs.v_c), acted


class Nominal(AbstractModelBased):
    """Forward-mode autodiff through the nominal model `platform.nominal(error)`."""

    name: ClassVar[str] = "nominal"
    label: ClassVar[str] = "nominal J"
    style: ClassVar[tuple[str, str]] = ("C2", ":")
    error: Float[Array, ""]
    model: AbstractPlatform | None = None

    def observe(self, pb, state, obs, J_forward):
        return self.model_jacobian(pb, state, obs)


class Analytic(AbstractJacobian):
    """Eq. 52 needs the first-order response of v to v_c (`AbstractPlatform.first_order`): it
    is not defined for the dynamic-level controller."""

    name: ClassVar[str] = "analytic"
    label: ClassVar[str] = "analytic J"
    style: ClassVar[tuple[str, str]] = ("C3", "--")

    @classmethod
    def applies_to(cls, platform_type) -> bool:
        return platform_type.defines("first_order")

    def observe(self, pb, state, obs, J_forward):
        robot = pb.platform.robot if pb.point == "centre_of_mass" else None
        return analytic(pb.platform, obs.s[2], obs.Ts, robot), state


SOURCES = Registry(AbstractJacobian)  # [adaptation] jacobian -> its final class


def label(name: str, reading: str | None = None) -> str:
    """A source's name as every report prints it ('NN J, increments', 'nominal J'), the
    network's with its reading where one is given (the others have none: it is ignored); the
    exact one is always called an oracle."""
    return SOURCES[name].describe(reading)


def linearise(sources, period_fn, v_c, pose=None):
    """((s_next, platform state, τ), J_forward): the period under v_c, in forward mode with the
    Jacobian of the next pose (its tracked pose, `pose`, where given) when a source asks for it
    (J_forward is None otherwise)."""
    if not any(src.forward for src in sources):
        return period_fn(v_c), None

    def pose_next(vc):
        out = period_fn(vc)
        return (out[0][:3] if pose is None else pose(out[0][:3])), out

    J, out = members.jacfwd(pose_next, v_c, has_aux=True)
    return out, J


def exact(platform, s, state, v_c, t0, Ts, n: int, integrator: str, noise=None):
    """(J (3×2), (s_next, state_next, τ)) of a platform in `state` (`AbstractPlatform.init`)
    from one forward-mode pass."""
    out, J = linearise(
        (Exact(),), lambda vc: platform.period(state, s, vc, t0, Ts, n, integrator, noise), v_c
    )
    return J, out


def analytic(platform, theta: Array, Ts: Array, robot=None) -> Array:
    """Eq. 52 over one period, J ≈ (T_s S_A(θ)) diag(T_s ∂v̇/∂v_c) (`first_order`); with a
    `robot`, at its centre of mass C: S_C(θ) (`robot.S_C`)."""
    A = S_A(theta) if robot is None else S_C(theta, robot)
    return platform.first_order(Ts * A, Ts)
