"""Experiment configs: TOML files (stdlib `tomllib`) loaded into frozen, validated dataclasses.

Each section is a dataclass whose fields carry their spec (kind, default, check, doc) in the
field metadata; `load` checks every key against it and raises `ConfigError` naming the file, the
key and what was expected.  `to_problem` turns a `Config` into the `rollout.Problem` pytree
(values as array leaves of the chosen dtype).  Symbols: see `robot`, `controllers`,
`adaptation`, `direct_model` for the equations each key enters.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REQUIRED = object()


class ConfigError(Exception):
    """Bad input: one line naming the file, the key and what was expected."""


def key(kind: str, default=REQUIRED, doc: str = "", check=None, length=None, choices=None):
    """A config key: kind is float | int | bool | str | vec; `check(value) -> error or None`."""
    meta = dict(
        kind=kind,
        doc=doc,
        check=check,
        length=length,
        choices=choices,
        required=default is REQUIRED,
    )
    return field(default=None if default is REQUIRED else default, metadata=meta)


def positive(v):
    return None if v > 0 else "a positive number"


def nonneg(v):
    vals = v if isinstance(v, tuple) else (v,)
    return None if all(x >= 0 for x in vals) else "non-negative values"


def all_positive(v):
    return None if all(x > 0 for x in v) else "positive values"


def unit_interval(v):
    return None if all(0 <= x < 1 for x in v) else "values in [0, 1)"


def ordered(v):
    return None if v[0] <= v[1] else "[low, high] with low <= high"


def finite_vec(v):
    return None if all(math.isfinite(x) for x in v) else "finite values"


@dataclass(frozen=True)
class RobotConfig:
    """The simulated platform (Eq. 25)."""

    mass: float = key("float", 14.0, "m [kg]", positive)
    inertia: float = key("float", 0.4, "I_c about the centre of mass [kg m^2]", positive)
    com_offset: float = key("float", 0.05, "a, centre of mass ahead of the axle midpoint [m]")
    wheel_radius: float = key("float", 0.075, "R [m]", positive)
    half_axle: float = key("float", 0.19, "L, half the distance between the wheels [m]", positive)
    torque_limit: float = key(
        "float", math.inf, "per-wheel torque limit [N m] (inf: none)", positive
    )


@dataclass(frozen=True)
class VelocityLoopConfig:
    """The platform's built-in PD velocity loop (Eq. 28–29) in (u, ω) coordinates."""

    kp: tuple = key("vec", (140.0, 4.4), "K_P = (k_pu [N s/m], k_pω [N m s])", nonneg, 2)
    kd: tuple = key("vec", (0.2, 0.006), "K_D = (k_du [N s²/m], k_dω [N m s²])", nonneg, 2)


@dataclass(frozen=True)
class SimConfig:
    control_period: float = key("float", 0.1, "T_s [s]", positive)
    substeps: int = key("int", 10, "n plant/velocity-loop substeps per period", positive)
    duration: float = key("float", 30.0, "T [s]; N = T / T_s periods", positive)
    initial_pose: tuple = key("vec", (0.0, 0.0, 0.0), "(x, y, θ) of A at t = 0", finite_vec, 3)
    initial_velocity: tuple = key("vec", (0.0, 0.0), "(u, ω) at t = 0", finite_vec, 2)
    integrator: str = key("str", "rk4", "plant integrator", choices=("rk4", "euler"))
    velocity_noise: tuple = key(
        "vec",
        (0.0, 0.0),
        "std of the (u, ω) measurement noise seen by the velocity loop and the network "
        "(drawn from network.seed)",
        nonneg,
        2,
    )
    control_delay: int = key(
        "int",
        0,
        "periods the command waits before it is applied (0 or 1)",
        lambda v: None if v in (0, 1) else "0 or 1",
    )
    dtype: str = key("str", "float64", "array dtype", choices=("float64", "float32"))


@dataclass(frozen=True)
class ReferenceConfig:
    """A reference path; each kind takes the keys in REFERENCE_KEYS."""

    kind: str = key(
        "str", doc="path kind", choices=("linear", "sinusoid", "circle", "square", "figure8")
    )
    origin: tuple = key("vec", (0.0, 0.0), "p0, start point or offset [m]", finite_vec, 2)
    speed: float = key("float", None, "v [m/s]", positive)
    heading: float = key("float", 0.0, "φ [rad] (linear)")
    amplitude: float = key("float", None, "A [m] (sinusoid, figure8)", positive)
    period: float = key("float", None, "P [s] (sinusoid, figure8)", positive)
    radius: float = key("float", None, "r [m] (circle)", positive)
    side: float = key("float", None, "ℓ, straight side [m] (square)", positive)
    corner_radius: float = key("float", None, "ρ, corner arc radius [m] (square)", positive)


REFERENCE_KEYS = {
    "linear": ("speed", "heading"),
    "sinusoid": ("speed", "amplitude", "period"),
    "circle": ("speed", "radius"),
    "square": ("speed", "side", "corner_radius"),
    "figure8": ("amplitude", "period"),
}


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
        "vec", (1.0, 120.0, 3.0), "(K_x, K_y, K_θ) of Eq. 27 (initial if adaptive)", all_positive, 3
    )


@dataclass(frozen=True)
class DynamicNNConfig:
    """The dynamic-level NN controller (Fig. 5, Fierro & Lewis), see `dynamic_nn`."""

    k4: tuple = key("vec", (140.0, 4.4), "K_4 gains on the velocity error", nonneg, 2)
    network: bool = key("bool", True, "add the network's torque (false: computed torque only)")
    hidden: int = key("int", 10, "hidden tanh units", positive)
    tuning_w: float = key("float", 10.0, "F, tuning rate of the output weights", nonneg)
    tuning_v: float = key("float", 1.0, "G, tuning rate of the input weights", nonneg)
    kappa: float = key("float", 0.1, "e-modification gain", nonneg)
    nominal_mass: float = key(
        "float", None, "the controller's model of m (default: [robot])", positive
    )
    nominal_inertia: float = key("float", None, "its model of I_c (default: [robot])", positive)
    nominal_com_offset: float = key("float", None, "its model of a (default: [robot])")


@dataclass(frozen=True)
class AdaptationConfig:
    """Online gain tuning (Eq. 30–40)."""

    enabled: bool = key("bool", False, "tune the gains online")
    jacobian: str = key("str", "nn", "source of J", choices=("exact", "analytic", "nn"))
    gamma: tuple = key("vec", (1.0, 20.0, 1.0), "cost weights (γ_x, γ_y, γ_θ)", nonneg, 3)
    eta: tuple = key("vec", (0.9, 0.9, 0.9), "learning rates (η_x, η_y, η_θ)", nonneg, 3)
    beta: tuple = key("vec", (0.1, 0.1, 0.1), "momentum (β_x, β_y, β_θ)", unit_interval, 3)
    gain_min: tuple = key("vec", (0.01, 0.01, 0.01), "lower gain bounds", all_positive, 3)
    gain_max: tuple = key("vec", (100.0, 1000.0, 100.0), "upper gain bounds", all_positive, 3)


@dataclass(frozen=True)
class NetworkConfig:
    """The direct-model network (Sec. 3.2)."""

    inputs: str = key(
        "str",
        "increment",
        "increment: (u_c, ω_c, u, ω) → pose change in the "
        "robot frame; command: the paper's (u_c, ω_c) → pose",
        choices=("increment", "command"),
    )
    hidden: int = key("int", 16, "N tanh units in the hidden layer", positive)
    optimizer: str = key(
        "str",
        "adam",
        "online training rule: adam, or sgd (plain gradient descent, the paper's back-propagation)",
        choices=("adam", "sgd"),
    )
    learning_rate: float = key("float", 0.001, "learning rate of the online training", nonneg)
    seed: int = key("int", 0, "seed of the initial weights and the excitation", nonneg)
    warmup: int = key("int", 10000, "excitation periods before tracking (robot then reset)", nonneg)
    excitation_speed: tuple = key("vec", (0.0, 0.6), "u_c range during warm-up [m/s]", ordered, 2)
    excitation_turn_rate: float = key("float", 2.0, "|ω_c| bound during warm-up [rad/s]", nonneg)
    excitation_hold: int = key("int", 1, "periods each excitation command is held", positive)


@dataclass(frozen=True)
class DisturbanceConfig:
    """A bounded disturbance (d_u [N], d_ω [N m]) on Eq. 25 while start ≤ t < end."""

    start: float = key("float", 0.0, "window start [s]", nonneg)
    end: float = key("float", 0.0, "window end [s] (inf: a step)", nonneg)
    torque: tuple = key("vec", (0.0, 0.0), "(d_u, d_ω)", finite_vec, 2)


TUNABLE = (
    "controller.gains",
    "adaptation.eta",
    "adaptation.gamma",
    "adaptation.beta",
    "velocity_loop.kp",
    "velocity_loop.kd",
)


def _tunable(v):
    bad = [p for p in v if p not in TUNABLE]
    if bad or not v:
        return "a non-empty list out of " + ", ".join(TUNABLE)
    return None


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
        "vecs", (), "initial poses to tune on (default: [sim] initial_pose)", length=3
    )


@dataclass(frozen=True)
class Config:
    robot: RobotConfig = RobotConfig()
    velocity_loop: VelocityLoopConfig = VelocityLoopConfig()
    sim: SimConfig = SimConfig()
    reference: ReferenceConfig = None
    controller: ControllerConfig = ControllerConfig()
    adaptation: AdaptationConfig = AdaptationConfig()
    network: NetworkConfig = NetworkConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    dynamic_nn: DynamicNNConfig = DynamicNNConfig()
    tune: TuneConfig = TuneConfig()
    source: str = "<dict>"

    @property
    def N(self) -> int:
        return int(round(self.sim.duration / self.sim.control_period))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("source")
        return d


_SECTION_CLASSES = {
    "robot": RobotConfig,
    "velocity_loop": VelocityLoopConfig,
    "sim": SimConfig,
    "reference": ReferenceConfig,
    "controller": ControllerConfig,
    "adaptation": AdaptationConfig,
    "network": NetworkConfig,
    "disturbance": DisturbanceConfig,
    "dynamic_nn": DynamicNNConfig,
    "tune": TuneConfig,
}


def _value(src: str, where: str, meta: dict, v: Any):
    kind = meta["kind"]

    def bad(expected):
        return ConfigError(f"{src}: {where}: expected {expected}, got {v!r}")

    if kind == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise bad("a number")
        v = float(v)
        if math.isnan(v):
            raise bad("a number")
    elif kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise bad("an integer")
    elif kind == "bool":
        if not isinstance(v, bool):
            raise bad("true or false")
    elif kind == "str":
        if not isinstance(v, str):
            raise bad("a string")
        if meta["choices"] and v not in meta["choices"]:
            raise bad("one of " + ", ".join(repr(c) for c in meta["choices"]))
    elif kind == "strs":
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise bad("a list of strings")
        v = tuple(v)
    elif kind == "vecs":
        n = meta["length"]
        if not isinstance(v, list) or not all(
            isinstance(r, list)
            and len(r) == n
            and all(not isinstance(x, bool) and isinstance(x, (int, float)) for x in r)
            for r in v
        ):
            raise bad(f"a list of lists of {n} numbers")
        v = tuple(tuple(float(x) for x in r) for r in v)
    elif kind == "vec":
        n = meta["length"]
        if not isinstance(v, list) or len(v) != n:
            raise bad(f"a list of {n} numbers")
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) or math.isnan(x) for x in v):
            raise bad(f"a list of {n} numbers")
        v = tuple(float(x) for x in v)
    if meta["check"] is not None:
        err = meta["check"](v)
        if err:
            raise bad(err)
    return v


def _section(src: str, name: str, table: Any):
    cls = _SECTION_CLASSES[name]
    if not isinstance(table, dict):
        raise ConfigError(f"{src}: [{name}]: expected a table of keys, got {table!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{src}: [{name}] {unknown[0]}: unknown key (expected one of: {', '.join(fields)})"
        )
    values = {}
    for k, f in fields.items():
        if k in table:
            values[k] = _value(src, f"[{name}] {k}", f.metadata, table[k])
        elif f.metadata["required"]:
            raise ConfigError(f"{src}: [{name}] {k}: missing (expected {f.metadata['doc']})")
    return cls(**values)


def _check_reference(src: str, ref: ReferenceConfig, table: dict):
    needed = REFERENCE_KEYS[ref.kind]
    allowed = set(needed) | {"kind", "origin"}
    for k in table:
        if k not in allowed:
            raise ConfigError(
                f"{src}: [reference] {k}: not a key of kind '{ref.kind}' "
                f"(expected: {', '.join(sorted(allowed))})"
            )
    for k in needed:
        if getattr(ref, k) is None:
            doc = dataclasses.fields(ReferenceConfig)
            doc = next(f.metadata["doc"] for f in doc if f.name == k)
            raise ConfigError(
                f"{src}: [reference] {k}: missing for kind '{ref.kind}' (expected {doc})"
            )


def from_dict(raw: dict, source: str = "<dict>") -> Config:
    """Validate a raw TOML dict into a Config (raises ConfigError)."""
    unknown = sorted(set(raw) - set(_SECTION_CLASSES))
    if unknown:
        raise ConfigError(
            f"{source}: [{unknown[0]}]: unknown section (expected one of: "
            f"{', '.join(_SECTION_CLASSES)})"
        )
    if "reference" not in raw:
        raise ConfigError(f"{source}: [reference]: missing section (expected a reference path)")
    sections = {name: _section(source, name, raw[name]) for name in raw}
    _check_reference(source, sections["reference"], raw["reference"])
    cfg = Config(**sections, source=source)
    sim = cfg.sim
    N = sim.duration / sim.control_period
    if abs(N - round(N)) > 1e-9 * max(1.0, N) or round(N) < 1:
        raise ConfigError(
            f"{source}: [sim] duration: expected a whole number (≥ 1) of control "
            f"periods of {sim.control_period} s, got {sim.duration}"
        )
    ad = cfg.adaptation
    if cfg.controller.type == "dynamic_nn" and ad.enabled:
        raise ConfigError(
            f"{source}: [adaptation] enabled: expected false with [controller] "
            "type = 'dynamic_nn' (its kinematic gains are held fixed)"
        )
    if any(lo > hi for lo, hi in zip(ad.gain_min, ad.gain_max)):
        raise ConfigError(
            f"{source}: [adaptation] gain_max: expected values ≥ gain_min "
            f"{list(ad.gain_min)}, got {list(ad.gain_max)}"
        )
    if ad.enabled and not all(
        lo <= k <= hi for lo, k, hi in zip(ad.gain_min, cfg.controller.gains, ad.gain_max)
    ):
        raise ConfigError(
            f"{source}: [controller] gains: expected values within [gain_min, "
            f"gain_max] of [adaptation], got {list(cfg.controller.gains)}"
        )
    return cfg


def parse_override(text: str) -> tuple[str, str, Any]:
    """'section.key=value' with value in TOML syntax (bare words are taken as strings)."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError(f"--set {text}: expected section.key=value, e.g. sim.duration=10")
    lhs, rhs = text.split("=", 1)
    section, name = lhs.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {rhs}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return section, name, value


def load(path: str | Path, overrides: list[str] = ()) -> Config:
    """Read, override and validate a config file (raises ConfigError)."""
    raw = read_toml(path)
    src = str(path)
    for text in overrides:
        section, name, value = parse_override(text)
        table = raw.setdefault(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{src}: [{section}]: expected a table of keys")
        if (section, name) == ("reference", "kind") and value in REFERENCE_KEYS:
            # a new kind replaces the file's path: drop the keys only the old kind used
            keep = set(REFERENCE_KEYS[value]) | {"origin"}
            for k in [k for k in table if k not in keep]:
                del table[k]
        table[name] = value
    if overrides:
        src = f"{path} (with --set {' '.join(overrides)})"
    return from_dict(raw, src)


def read_toml(path: str | Path) -> dict:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file (expected a TOML config)") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as e:
        raise ConfigError(
            f"{path}: cannot read it ({e.__class__.__name__}; expected a UTF-8 TOML file)"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: TOML syntax error: {e}") from None


def to_problem(cfg: Config, record_dtype: str | None = None):
    """The `rollout.Problem` of a config."""
    import jax.numpy as jnp

    from .adaptation import Adaptation
    from .controllers import VelocityLoop
    from .dynamic_nn import DynamicNN
    from .platform import Disturbance, Platform
    from .references import KINDS, Reference
    from .robot import Robot
    from .rollout import Excitation, Problem

    dt = jnp.float64 if (record_dtype or cfg.sim.dtype) == "float64" else jnp.float32

    def a(x):
        return jnp.asarray(x, dt)

    r, ref, ad, net, dist = (cfg.robot, cfg.reference, cfg.adaptation, cfg.network, cfg.disturbance)
    robot = Robot(
        m=a(r.mass),
        I_c=a(r.inertia),
        a=a(r.com_offset),
        R=a(r.wheel_radius),
        L=a(r.half_axle),
        tau_max=a(r.torque_limit),
    )
    loop = VelocityLoop(kp=a(cfg.velocity_loop.kp), kd=a(cfg.velocity_loop.kd))
    platform = Platform(robot, loop, Disturbance(a(dist.start), a(dist.end), a(dist.torque)))

    def opt(v, default=1.0):
        return a(default if v is None else v)

    reference = Reference(
        kind=jnp.asarray(KINDS.index(ref.kind), jnp.int32),
        p0=a(ref.origin),
        speed=opt(ref.speed),
        heading=a(ref.heading),
        amplitude=opt(ref.amplitude),
        period=opt(ref.period),
        radius=opt(ref.radius),
        side=opt(ref.side),
        corner_radius=opt(ref.corner_radius),
    )
    adapt = Adaptation(
        gamma=a(ad.gamma),
        eta=a(ad.eta),
        beta=a(ad.beta),
        K_min=a(ad.gain_min),
        K_max=a(ad.gain_max),
    )
    excitation = Excitation(
        u_lo=a(net.excitation_speed[0]),
        u_hi=a(net.excitation_speed[1]),
        w_max=a(net.excitation_turn_rate),
    )
    dn = cfg.dynamic_nn

    def nom(v, robot_value):
        return a(robot_value if v is None else v)

    dyn = DynamicNN(
        K4=a(dn.k4),
        F=a(dn.tuning_w),
        G=a(dn.tuning_v),
        kappa=a(dn.kappa),
        m0=nom(dn.nominal_mass, r.mass),
        I0=nom(dn.nominal_inertia, r.inertia),
        a0=nom(dn.nominal_com_offset, r.com_offset),
        network=dn.network,
        hidden=dn.hidden,
    )
    return Problem(
        platform=platform,
        dyn=dyn,
        controller=cfg.controller.type,
        delay=a(float(cfg.sim.control_delay)),
        noise_v=a(cfg.sim.velocity_noise),
        noisy=any(v > 0 for v in cfg.sim.velocity_noise),
        ref=reference,
        K0=a(cfg.controller.gains),
        adapt=adapt,
        net_lr=a(net.learning_rate),
        net_seed=jnp.asarray(net.seed, jnp.uint32),
        excitation=excitation,
        s0=a(cfg.sim.initial_pose + cfg.sim.initial_velocity),
        Ts=a(cfg.sim.control_period),
        n=cfg.sim.substeps,
        N=cfg.N,
        integrator=cfg.sim.integrator,
        jacobian=ad.jacobian if ad.enabled else "none",
        net_inputs=net.inputs,
        net_optimizer=net.optimizer,
        hidden=net.hidden,
        warmup=net.warmup,
        hold=net.excitation_hold,
    )
