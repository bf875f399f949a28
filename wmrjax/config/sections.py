"""The config's sections: one frozen dataclass of `keys.key` declarations per TOML table.

Each key names the `rollout.Problem` field it lands in (`to`).  The choices of a key that selects
a variant are read off the types: platform kinds off `platform.AbstractPlatform`'s subclasses,
Jacobian sources off `jacobians.AbstractJacobian`'s, reference kinds off `references.PARAMETERS`.
`KEYS` is every key once, `tunable()` those a gradient can tune.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax.numpy as jnp

from .. import direct_model  # noqa: F401  (defines the network's Jacobian source, "nn")
from ..jacobians import AbstractJacobian
from ..platform import AbstractPlatform
from ..references import KINDS
from ..trig import LIMIT
from .keys import (
    all_positive,
    key,
    nonneg,
    ordered,
    positive,
    relative_error,
    seed,
    unit_interval,
)


def exact_heading(v):
    """A heading, or the θ of a pose or of poses, where `trig.cos_sin` is exact."""
    if not isinstance(v, tuple):
        thetas = [v]
    else:
        thetas = [p[2] for p in v] if v and isinstance(v[0], tuple) else [v[2]]
    ok = all(abs(x) < LIMIT for x in thetas)
    return None if ok else f"a heading within ±{LIMIT:.7g} rad (where cos and sin are exact)"


def named_subclasses(base: type, attr: str) -> dict:
    """{cls.<attr>: cls} for every subclass of `base` (at any depth) that sets `attr`, in the
    order they were defined: a new platform or source is one class, and its choice follows."""
    out, todo = {}, list(base.__subclasses__())
    while todo:
        cls = todo.pop(0)
        name = getattr(cls, attr, None)
        if isinstance(name, str) and name not in out:
            out[name] = cls
        todo[:0] = cls.__subclasses__()
    return out


PLATFORMS = named_subclasses(AbstractPlatform, "kind")  # [platform] kind -> type
SOURCES = named_subclasses(AbstractJacobian, "name")  # [adaptation] jacobian -> type


def _or_one(v, cfg):  # a reference key its kind does not use: any positive placeholder
    return 1.0 if v is None else v


def _kind_index(v, cfg):  # a static int: only this kind's path is compiled (`references`)
    return KINDS.index(v)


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
class RobotConfig:
    """The simulated platform (Eq. 25)."""

    mass: float = key("float", 14.0, "m [kg]", positive, to="platform.robot.m")
    inertia: float = key(
        "float", 0.4, "I_c about the centre of mass [kg m^2]", positive, to="platform.robot.I_c"
    )
    com_offset: float = key(
        "float", 0.05, "a, centre of mass ahead of the axle midpoint [m]", to="platform.robot.a"
    )
    wheel_radius: float = key("float", 0.0746, "R [m]", positive, to="platform.robot.R")
    half_axle: float = key(
        "float",
        0.165,
        "L, half the distance between the wheels [m]",
        positive,
        to="platform.robot.L",
    )
    torque_limit: float = key(
        "float",
        math.inf,
        "per-wheel torque limit [N m] (inf: none)",
        positive,
        to="platform.robot.tau_max",
        inf_ok=True,
    )


@dataclass(frozen=True)
class VelocityLoopConfig:
    """The platform's built-in PD velocity loop (Eq. 28–29) in (u, ω) coordinates."""

    kp: tuple = key(
        "vec", (140.0, 4.4), "K_P = (k_pu [N s/m], k_pω [N m s])", nonneg, 2, to="platform.loop.kp"
    )
    kd: tuple = key(
        "vec",
        (0.2, 0.006),
        "K_D = (k_du [N s²/m], k_dω [N m s²])",
        nonneg,
        2,
        to="platform.loop.kd",
    )


def _theta(v):
    return None if v[0] > 0 and v[1] > 0 else "θ1 > 0 and θ2 > 0 (they divide u_ref and ω_ref)"


@dataclass(frozen=True)
class PlatformConfig:
    """What turns the command into motion (docs/MODEL.md §Platforms); see `platform`."""

    kind: str = key(
        "str",
        "pd",
        "pd: Eq. 25 under the PD velocity loop of [robot] and [velocity_loop]; velocity_input: "
        "the identified model u̇ = (θ3/θ1) ω² − (θ4/θ1) u + u_ref/θ1, "
        "ω̇ = −(θ5/θ2) u ω − (θ6/θ2) ω + ω_ref/θ2 (De La Cruz & Carelli 2006)",
        choices=tuple(PLATFORMS),
    )
    theta: tuple = key(
        "vec",
        (0.2604, 0.2509, -0.0005, 0.9965, 0.0026, 1.0768),
        "(θ1 … θ6) of velocity_input [s, s, m s, 1, s/m, 1] (default: a Pioneer 3-DX with a laser, "
        "Martins et al. 2008)",
        _theta,
        6,
        to="platform.theta",
    )
    u_max: float = key(
        "float",
        math.inf,
        "limit on |u_ref|, the forward command the platform acts on [m/s] (inf: none); the "
        "controller's own command is what SMC_u sums",
        positive,
        to="platform.robot.u_max",
        inf_ok=True,
    )
    w_max: float = key(
        "float",
        math.inf,
        "limit on |ω_ref|, the turn-rate command the platform acts on [rad/s] (inf: none)",
        positive,
        to="platform.robot.w_max",
        inf_ok=True,
    )
    du_max: float = key(
        "float",
        math.inf,
        "acceleration limit of the platform's forward setpoint [m/s²] (inf: none): each period "
        "it moves toward the clipped command by at most du_max T_s",
        positive,
        to="platform.robot.du_max",
        inf_ok=True,
    )
    dw_max: float = key(
        "float",
        math.inf,
        "acceleration limit of the platform's turn-rate setpoint [rad/s²] (inf: none)",
        positive,
        to="platform.robot.dw_max",
        inf_ok=True,
    )


@dataclass(frozen=True)
class SimConfig:
    control_period: float = key(
        "float",
        0.1,
        "T_s [s]",
        positive,
        to="Ts",
        fixed="changes array shapes (N = T / T_s periods)",
    )
    substeps: int = key("int", 10, "n plant/velocity-loop substeps per period", positive, to="n")
    duration: float = key(
        "float",
        30.0,
        "T [s]; N = T / T_s periods",
        positive,
        to="N",
        convert=lambda v, cfg: cfg.N,
        fixed="changes array shapes (N = T / T_s periods)",
    )
    initial_pose: tuple = key(
        "vec", (0.0, 0.0, 0.0), "(x, y, θ) of A at t = 0", exact_heading, length=3, to="q0"
    )
    initial_velocity: tuple = key("vec", (0.0, 0.0), "(u, ω) at t = 0", length=2, to="v0")
    integrator: str = key(
        "str", "rk4", "plant integrator", choices=("rk4", "euler"), to="integrator"
    )
    velocity_noise: tuple = key(
        "vec",
        (0.0, 0.0),
        "std of the (u, ω) measurement noise seen by the velocity loop and the network "
        "(drawn from network.seed)",
        nonneg,
        2,
        to="sensor.std",
    )
    control_delay: int = key(
        "int",
        0,
        "periods the command waits before it is applied (0 or 1)",
        lambda v: None if v in (0, 1) else "0 or 1",
        to="delay",
        convert=lambda v, cfg: float(v),
    )
    dtype: str = key("str", "float64", "array dtype", choices=("float64", "float32"))


@dataclass(frozen=True)
class ReferenceConfig:
    """A reference path; each kind takes the keys `references.PARAMETERS` names."""

    kind: str = key(
        "str",
        doc="path kind",
        choices=KINDS,
        to="ref.kind",
        convert=_kind_index,
        fixed="is swept as whole references: key = 'reference' and values = config files, "
        "so that each kind brings its own keys",
    )
    origin: tuple = key("vec", (0.0, 0.0), "p0, start point or offset [m]", length=2, to="ref.p0")
    speed: float = key("float", None, "v [m/s]", positive, to="ref.speed", convert=_or_one)
    heading: float = key("float", 0.0, "φ [rad] (linear)", exact_heading, to="ref.heading")
    amplitude: float = key(
        "float", None, "A [m] (sinusoid, figure8)", positive, to="ref.amplitude", convert=_or_one
    )
    period: float = key(
        "float", None, "P [s] (sinusoid, figure8)", positive, to="ref.period", convert=_or_one
    )
    radius: float = key("float", None, "r [m] (circle)", positive, to="ref.radius", convert=_or_one)
    side: float = key(
        "float", None, "ℓ, straight side [m] (square)", positive, to="ref.side", convert=_or_one
    )
    corner_radius: float = key(
        "float",
        None,
        "ρ, corner arc radius [m] (square)",
        positive,
        to="ref.corner_radius",
        convert=_or_one,
    )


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
    gains: tuple = key(
        "vec",
        (1.0, 120.0, 3.0),
        "(K_x, K_y, K_θ) of Eq. 27 (initial if adaptive)",
        all_positive,
        3,
        to="gains.K0",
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
        choices=tuple(SOURCES),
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
        "vec", (0.9, 0.9, 0.9), "learning rates (η_x, η_y, η_θ)", nonneg, 3, to="gains.law.eta"
    )
    beta: tuple = key(
        "vec", (0.1, 0.1, 0.1), "momentum (β_x, β_y, β_θ)", unit_interval, 3, to="gains.law.beta"
    )
    gain_min: tuple = key(
        "vec", (0.01, 0.01, 0.01), "lower gain bounds", all_positive, 3, to="gains.law.K_min"
    )
    gain_max: tuple = key(
        "vec", (100.0, 1000.0, 100.0), "upper gain bounds", all_positive, 3, to="gains.law.K_max"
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


@dataclass(frozen=True)
class DisturbanceConfig:
    """A bounded disturbance (d_u [N], d_ω [N m]) on Eq. 25 while start ≤ t < end."""

    start: float = key("float", 0.0, "window start [s]", nonneg, to="platform.disturbance.start")
    end: float = key(
        "float",
        0.0,
        "window end [s] (inf: a step)",
        nonneg,
        to="platform.disturbance.end",
        inf_ok=True,
    )
    torque: tuple = key("vec", (0.0, 0.0), "(d_u, d_ω)", length=2, to="platform.disturbance.d")


def _tunable(v):
    bad = [p for p in v if p not in tunable()]
    if bad or not v:
        return "a non-empty list out of " + ", ".join(tunable())
    return None


def _transient_periods(v, cfg):  # N_tr: the samples k with t_k = k T_s < T_tr, at most N
    if v >= cfg.sim.duration:  # inf too: the whole run is transient
        return cfg.N
    return min(cfg.N, math.ceil(round(v / cfg.sim.control_period, 9)))


@dataclass(frozen=True)
class MetricsConfig:
    """How the indices of Sec. 5 (Eq. 63–67) are split: the transient part, the samples with
    t_k < T_tr, and the steady part, the rest."""

    transient: float = key(
        "float",
        5.0,
        "T_tr [s]: the samples with t_k < T_tr are the transient part of every index, the rest "
        "the steady part (default 5 s: five time constants 1/K_x of the paper's fixed law, "
        "K_x = 1/s, by which the Table 1 run's starting error has decayed into its steady "
        "oscillation)",
        nonneg,
        to="N_tr",
        convert=_transient_periods,
        fixed="splits the metrics, not the run (N_tr = ⌈T_tr / T_s⌉ samples, a static count)",
        inf_ok=True,
    )


@dataclass(frozen=True)
class TuneConfig:
    """Differentiable tuning through the whole closed loop (`wmrjax tune`, see `tune`)."""

    params: tuple = key("strs", ("controller.gains",), "the traced values to tune", _tunable)
    steps: int = key("int", 50, "Adam steps", positive)
    learning_rate: float = key("float", 0.05, "Adam learning rate (in log space)", positive)
    weight_smc_u: float = key("float", 0.0, "loss weight of SMC_u / N", nonneg)
    weight_smc_w: float = key("float", 0.0, "loss weight of SMC_ω / N", nonneg)
    weight_smoothness: float = key("float", 0.0, "loss weight of Σ|Δv_c|² / N", nonneg)
    checkpoint: bool = key("bool", True, "jax.checkpoint on the period step (bounded memory)")
    train_references: tuple = key(
        "strs",
        (),
        "config files whose [reference] to tune on, relative to this file (default: this config's)",
    )
    held_out_references: tuple = key("strs", (), "config files whose [reference] to test on")
    initial_poses: tuple = key(
        "vecs",
        (),
        "initial poses to tune on (default: [sim] initial_pose)",
        exact_heading,
        length=3,
    )
    held_out_poses: tuple = key(
        "vecs",
        (),
        "initial poses to test on (default: none, only the training poses)",
        exact_heading,
        length=3,
    )


@dataclass(frozen=True)
class Config:
    robot: RobotConfig = RobotConfig()
    velocity_loop: VelocityLoopConfig = VelocityLoopConfig()
    platform: PlatformConfig = PlatformConfig()
    sim: SimConfig = SimConfig()
    reference: ReferenceConfig = None
    controller: ControllerConfig = ControllerConfig()
    adaptation: AdaptationConfig = AdaptationConfig()
    network: NetworkConfig = NetworkConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    dynamic_nn: DynamicNNConfig = DynamicNNConfig()
    tune: TuneConfig = TuneConfig()
    metrics: MetricsConfig = MetricsConfig()
    source: str = "<dict>"

    @property
    def N(self) -> int:
        return int(round(self.sim.duration / self.sim.control_period))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("source")
        return d


SECTIONS = {
    "robot": RobotConfig,
    "velocity_loop": VelocityLoopConfig,
    "platform": PlatformConfig,
    "sim": SimConfig,
    "reference": ReferenceConfig,
    "controller": ControllerConfig,
    "adaptation": AdaptationConfig,
    "network": NetworkConfig,
    "disturbance": DisturbanceConfig,
    "dynamic_nn": DynamicNNConfig,
    "tune": TuneConfig,
    "metrics": MetricsConfig,
}


KEYS = {
    f"{section}.{f.name}": f.metadata
    for section, cls in SECTIONS.items()
    for f in dataclasses.fields(cls)
}


def tunable() -> tuple:
    """Every continuous key that lands in a traced leaf of some variant (`tune.params`)."""
    return tuple(
        k
        for k, m in KEYS.items()
        if m["to"] is not None and not m["fixed"] and m["kind"] in ("float", "vec")
    )
