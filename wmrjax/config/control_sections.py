"""The controller's sections: [controller] (the law, Eq. 27, and its gains), [dynamic_nn]
(Fig. 5), [adaptation] (Eq. 30–40) and [network] (Sec. 3.2); `LAWS` and the Jacobian sources
read off their types (`variants.Registry`)."""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp

from .. import direct_model  # noqa: F401  (defines the network's Jacobian source, "nn")
from ..jacobians import SOURCES
from ..laws import AbstractLaw
from ..variants import Registry
from .keys import (
    PER_GAIN,
    all_positive,
    key,
    nonneg,
    ordered,
    positive,
    relative_error,
    seed,
    unit_interval,
)

LAWS = Registry(AbstractLaw)  # [controller] law -> type


def _seed(v, cfg):
    return jnp.asarray(v, jnp.uint32)


def _nominal(robot_key, with_error=True):
    def convert(v, cfg):  # the dynamic-level controller's model: by default the [robot] value
        if v is not None:  # × (1 + model_error) for the mass and the inertia
            return v
        true = getattr(cfg.robot, robot_key)
        return true * (1.0 + cfg.dynamic_nn.model_error) if with_error else true

    return convert


@dataclass(frozen=True)
class ControllerConfig:
    type: str = key(
        "str",
        "backstepping",
        "backstepping: Eq. 27 through the platform's PD loop "
        "(gains adaptive or fixed); dynamic_nn: Eq. 27 with fixed gains and the "
        "dynamic-level NN torque controller of Fig. 5",
        choices=("backstepping", "dynamic_nn"),
    )
    law: str = key(
        "str",
        "kanayama",
        "the kinematic control law (`laws`): kanayama is Eq. 27; its gains set the length of "
        "gains and of [adaptation] eta, beta, gain_min and gain_max",
        choices=LAWS,
    )
    gains: tuple = key(
        "vec",
        (1.0, 120.0, 3.0),
        "the law's gains, (K_x, K_y, K_θ) of Eq. 27 (initial if adaptive)",
        all_positive,
        PER_GAIN,
        to="gains.K0",
    )
    tracked_point: str = key(
        "str",
        "axle",
        "the point whose pose the law tracks and e_tr measures: axle, the axle midpoint A (the "
        "project's reading); centre_of_mass, C at [robot] com_offset ahead of A, the paper's "
        "(x_c, y_c) of Eq. 1 and 13 (the same point where com_offset = 0)",
        choices=("axle", "centre_of_mass"),
        to="point",
    )


@dataclass(frozen=True)
class DynamicNNConfig:
    """The dynamic-level NN controller (Fig. 5, Fierro & Lewis), see `dynamic_nn`."""

    k4: tuple = key(
        "vec", (140.0, 4.4), "K_4 gains on the velocity error", nonneg, 2, to="platform.K4"
    )
    network: bool = key(
        "bool",
        True,
        "add the network's torque (false: computed torque only)",
        to="platform.network",
    )
    hidden: int = key("int", 10, "hidden tanh units", positive, to="platform.hidden")
    tuning_w: float = key(
        "float", 10.0, "F, tuning rate of the output weights", nonneg, to="platform.F"
    )
    tuning_v: float = key(
        "float", 1.0, "G, tuning rate of the input weights", nonneg, to="platform.G"
    )
    kappa: float = key("float", 0.1, "e-modification gain", nonneg, to="platform.kappa")
    robust_gain: float = key(
        "float",
        0.02,
        "K_Z of the robustifying term K_Z (‖Ẑ‖_F + Z_M) e_c (0: none)",
        nonneg,
        to="platform.K_Z",
    )
    weight_bound: float = key(
        "float", 10.0, "Z_M, the bound on the ideal weights in that term", nonneg,
        to="platform.Z_M",
    )  # fmt: skip
    model_error: float = key(
        "float",
        -0.3,
        "relative error of the controller's model of m and I_c where nominal_mass and "
        "nominal_inertia are not given: m_0 = (1 + e) m, I_0 = (1 + e) I_c (default: 30 % light)",
        relative_error,
    )
    nominal_mass: float = key(
        "float",
        None,
        "the controller's model of m (default: [robot] mass × (1 + model_error))",
        positive,
        to="platform.m0",
        convert=_nominal("mass"),
    )
    nominal_inertia: float = key(
        "float",
        None,
        "its model of I_c (default: [robot] inertia × (1 + model_error))",
        positive,
        to="platform.I0",
        convert=_nominal("inertia"),
    )
    nominal_com_offset: float = key(
        "float",
        None,
        "its model of a (default: [robot], no error)",
        to="platform.a0",
        convert=_nominal("com_offset", with_error=False),
    )


@dataclass(frozen=True)
class AdaptationConfig:
    """Online gain tuning (Eq. 30–40)."""

    enabled: bool = key("bool", False, "tune the gains online")
    jacobian: str = key(
        "str",
        "nn",
        "source of J (exact: an oracle; nominal: autodiff through a model with nominal_error)",
        choices=SOURCES,
    )
    nominal_error: float = key(
        "float",
        -0.3,
        "relative error of the nominal model's m and I_c (θ1, θ2 on velocity_input) for "
        "jacobian = nominal (default: 30 % light, as [dynamic_nn] model_error)",
        relative_error,
        to="gains.source.error",
    )
    nominal_of: str = key(
        "str",
        "robot",
        "what the nominal model is built from: robot (the simulated robot, each sweep member's "
        "own) or config (the config's robot, held while a sweep or a robustness draw varies "
        "the simulated one)",
        choices=("robot", "config"),
    )
    gamma: tuple = key(
        "vec", (1.0, 20.0, 1.0), "cost weights (γ_x, γ_y, γ_θ)", nonneg, 3, to="gains.law.gamma"
    )
    eta: tuple = key(
        "vec",
        (0.9, 0.9, 0.9),
        "learning rates (η_x, η_y, η_θ)",
        nonneg,
        PER_GAIN,
        to="gains.law.eta",
    )
    beta: tuple = key(
        "vec",
        (0.1, 0.1, 0.1),
        "momentum (β_x, β_y, β_θ)",
        unit_interval,
        PER_GAIN,
        to="gains.law.beta",
    )
    gain_min: tuple = key(
        "vec",
        (0.01, 0.01, 0.01),
        "lower gain bounds",
        all_positive,
        PER_GAIN,
        to="gains.law.K_min",
    )
    gain_max: tuple = key(
        "vec",
        (100.0, 1000.0, 100.0),
        "upper gain bounds",
        all_positive,
        PER_GAIN,
        to="gains.law.K_max",
    )


@dataclass(frozen=True)
class NetworkConfig:
    """The direct-model network (Sec. 3.2)."""

    inputs: str = key(
        "str",
        "increment",
        "increment: (u_c, ω_c, u, ω) → pose change in the "
        "robot frame; command: the paper's (u_c, ω_c) → pose",
        choices=("increment", "command"),
        to="gains.source.inputs",
    )
    hidden: int = key(
        "int", 16, "N tanh units in the hidden layer", positive, to="gains.source.hidden"
    )
    output: str = key(
        "str",
        "linear",
        "the output layer: linear (the project's reading; the targets are scaled instead), or "
        "tanh (Eq. 53), each output bounded to ±1: increments only (m/s, rad/s in the robot frame)",
        choices=("linear", "tanh"),
        to="gains.source.output",
    )
    optimizer: str = key(
        "str",
        "adam",
        "online training rule: adam, or sgd (plain gradient descent, the paper's back-propagation)",
        choices=("adam", "sgd"),
        to="gains.source.optimizer",
    )
    learning_rate: float = key(
        "float", 0.001, "learning rate of the online training", nonneg, to="gains.source.lr"
    )
    seed: int = key(
        "int", 0, "seed of the initial weights and the excitation", seed, to="seed", convert=_seed
    )
    warmup: int = key(
        "int",
        10000,
        "excitation periods before tracking (robot then reset)",
        nonneg,
        to="gains.source.warmup",
    )
    excitation_speed: tuple = key(
        "vec",
        (0.0, 0.6),
        "u_c range during warm-up [m/s]",
        ordered,
        2,
        to="gains.source.excitation.u_range",
    )
    excitation_turn_rate: float = key(
        "float",
        2.0,
        "|ω_c| bound during warm-up [rad/s]",
        nonneg,
        to="gains.source.excitation.w_max",
    )
    excitation_hold: int = key(
        "int", 1, "periods each excitation command is held", positive, to="gains.source.hold"
    )
