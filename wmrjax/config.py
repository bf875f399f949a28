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


def key(
    kind: str,
    default=REQUIRED,
    doc: str = "",
    check=None,
    length=None,
    choices=None,
    to: str | None = None,
    fixed: str | None = None,
    convert=None,
    inf_ok: bool = False,
):
    """A config key, declared once.

    kind: float | int | bool | str | vec | strs | vecs | list; `check(value) -> error or None`.
    to: the path of the `rollout.Problem` field the value lands in (None: not part of a run,
        or it selects a variant type, see `variants`); `convert(value, cfg)` makes that value.
    fixed: why it is not a sweep axis although it lands in a traced leaf (a static field is
        never one: it changes array shapes or the compiled program).
    inf_ok: the key takes inf (a torque limit, a step disturbance); every other number must be
        finite, and an int must be an integer within int64.
    """
    meta = dict(
        kind=kind,
        doc=doc,
        check=check,
        length=length,
        choices=choices,
        required=default is REQUIRED,
        to=to,
        fixed=fixed,
        convert=convert,
        inf_ok=inf_ok,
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


def relative_error(v):
    return None if v > -1 else "a relative error above −1"


def seed(v):
    return None if 0 <= v < 2**32 else "a seed in [0, 2^32)"


def _or_one(v, cfg):  # a reference key its kind does not use: any positive placeholder
    return 1.0 if v is None else v


def _kind_index(v, cfg):  # a static int: only this kind's path is compiled (`references`)
    from .references import KINDS

    return KINDS.index(v)


def _seed(v, cfg):
    import jax.numpy as jnp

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
    """What turns the command into motion (MODEL.md, "Platforms"); see `platform`."""

    kind: str = key(
        "str",
        "pd",
        "pd: Eq. 25 under the PD velocity loop of [robot] and [velocity_loop]; velocity_input: "
        "the identified model u̇ = (θ3/θ1) ω² − (θ4/θ1) u + u_ref/θ1, "
        "ω̇ = −(θ5/θ2) u ω − (θ6/θ2) ω + ω_ref/θ2 (De La Cruz & Carelli 2006)",
        choices=("pd", "velocity_input"),
    )
    theta: tuple = key(
        "vec",
        (0.2604, 0.2509, -0.0005, 0.9965, 0.0026, 1.0768),
        "(θ1 … θ6) of velocity_input [s, s, s/m, 1, s, 1] (default: a Pioneer 3-DX with a laser, "
        "Martins et al. 2008)",
        _theta,
        6,
        to="platform.theta",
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
    initial_pose: tuple = key("vec", (0.0, 0.0, 0.0), "(x, y, θ) of A at t = 0", length=3, to="q0")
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
    """A reference path; each kind takes the keys in REFERENCE_KEYS."""

    kind: str = key(
        "str",
        doc="path kind",
        choices=("linear", "sinusoid", "circle", "square", "figure8"),
        to="ref.kind",
        convert=_kind_index,
        fixed="is swept as whole references: key = 'reference' and values = config files, "
        "so that each kind brings its own keys",
    )
    origin: tuple = key("vec", (0.0, 0.0), "p0, start point or offset [m]", length=2, to="ref.p0")
    speed: float = key("float", None, "v [m/s]", positive, to="ref.speed", convert=_or_one)
    heading: float = key("float", 0.0, "φ [rad] (linear)", to="ref.heading")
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
        choices=("exact", "nominal", "analytic", "nn"),
    )
    nominal_error: float = key(
        "float",
        -0.3,
        "relative error of the nominal model's m and I_c (θ1, θ2 on velocity_input) for "
        "jacobian = nominal (default: 30 % light, as [dynamic_nn] model_error)",
        relative_error,
        to="gains.source.error",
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
    held_out_poses: tuple = key(
        "vecs", (), "initial poses to test on (default: none, only the training poses)", length=3
    )
    transient: float = key(
        "float",
        5.0,
        "first seconds reported as the transient, apart from the steady error after them "
        "(none when the run is shorter)",
        nonneg,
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
    "platform": PlatformConfig,
    "sim": SimConfig,
    "reference": ReferenceConfig,
    "controller": ControllerConfig,
    "adaptation": AdaptationConfig,
    "network": NetworkConfig,
    "disturbance": DisturbanceConfig,
    "dynamic_nn": DynamicNNConfig,
    "tune": TuneConfig,
}


INT_MAX = 2**63 - 1


def _number(x, inf_ok: bool) -> bool:
    """A real number that is finite (or ±inf where the key takes it), not a bool."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    return math.isfinite(x) or (inf_ok and not math.isnan(x))


def _value(src: str, where: str, meta: dict, v: Any):
    kind = meta["kind"]
    inf_ok = meta.get("inf_ok", False)
    finite = "a number" if inf_ok else "a finite number"

    def bad(expected):
        return ConfigError(f"{src}: {where}: expected {expected}, got {v!r}")

    if kind == "float":
        if not _number(v, inf_ok):
            raise bad(finite)
        v = float(v)
    elif kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise bad("an integer")
        if abs(v) > INT_MAX:
            raise bad(f"an integer of magnitude at most {INT_MAX}")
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
            isinstance(r, list) and len(r) == n and all(_number(x, inf_ok) for x in r) for r in v
        ):
            raise bad(f"a list of lists of {n} {finite[2:]}s")
        v = tuple(tuple(float(x) for x in r) for r in v)
    elif kind == "list":  # values of any kind, checked where they are used
        if not isinstance(v, list) or not v:
            raise bad("a non-empty list")
        v = tuple(v)
    elif kind == "vec":
        n = meta["length"]
        if not isinstance(v, list) or len(v) != n or not all(_number(x, inf_ok) for x in v):
            raise bad(f"a list of {n} {finite[2:]}s")
        v = tuple(float(x) for x in v)
    if meta["check"] is not None:
        err = meta["check"](v)
        if err:
            raise bad(err)
    return v


def _section(src: str, name: str, table: Any):
    return section(src, f"[{name}]", table, _SECTION_CLASSES[name])


def section(src: str, where: str, table: Any, cls):
    """Validate one TOML table against a dataclass of `key()` declarations: the one validator
    of every file wmrjax reads (run configs, [sweep]/[[axis]], [robustness]/[uncertainty])."""
    if not isinstance(table, dict):
        raise ConfigError(f"{src}: {where}: expected a table of keys, got {table!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{src}: {where} {unknown[0]}: unknown key (expected one of: {', '.join(fields)})"
        )
    values = {}
    for k, f in fields.items():
        if k in table:
            values[k] = _value(src, f"{where} {k}", f.metadata, table[k])
        elif f.metadata["required"]:
            raise ConfigError(f"{src}: {where} {k}: missing (expected {f.metadata['doc']})")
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
    d = cfg.disturbance
    if d.start > d.end:
        raise ConfigError(
            f"{source}: [disturbance] end: expected a window end ≥ start = {d.start} s, got {d.end}"
        )
    ad = cfg.adaptation
    if cfg.controller.type == "dynamic_nn" and cfg.platform.kind != "pd":
        raise ConfigError(
            f"{source}: [platform] kind: expected 'pd' with [controller] type = 'dynamic_nn' "
            f"(it drives the robot's torques itself), got {cfg.platform.kind!r}"
        )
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


# ---------------------------------------------------------------------------------------------
# The registry, derived from the declarations above: every key once, with where it lands.


KEYS = {
    f"{section}.{f.name}": f.metadata
    for section, cls in _SECTION_CLASSES.items()
    for f in dataclasses.fields(cls)
}


def variants(cfg: Config) -> dict:
    """The variant types of a config: {Problem path: class}.  A new platform, Jacobian source
    or sensor is one class here plus its keys (their `to` paths under its node)."""
    from .adaptation import Adaptation, Adaptive, Fixed
    from .controllers import VelocityLoop
    from .direct_model import Excitation, Network
    from .dynamic_nn import DynamicNN
    from .jacobians import Analytic, Exact, Nominal
    from .platform import Disturbance, PDLoop, Quiet, VelocityInput, VelocityNoise
    from .references import Reference
    from .robot import Robot

    platform = {
        "backstepping": {"pd": PDLoop, "velocity_input": VelocityInput}[cfg.platform.kind],
        "dynamic_nn": DynamicNN,
    }[cfg.controller.type]
    source = {"exact": Exact, "nominal": Nominal, "analytic": Analytic, "nn": Network}[
        cfg.adaptation.jacobian
    ]
    noisy = any(v > 0 for v in cfg.sim.velocity_noise)
    return {
        "platform": platform,
        "platform.robot": Robot,
        "platform.loop": VelocityLoop,
        "platform.disturbance": Disturbance,
        "ref": Reference,
        "gains": Adaptive if cfg.adaptation.enabled else Fixed,
        "gains.law": Adaptation,
        "gains.source": source,
        "gains.source.excitation": Excitation,
        "sensor": VelocityNoise if noisy else Quiet,
    }


def _placed(cfg: Config, dtype) -> dict:
    """{Problem path: value} of every key that lands in the Problem: numbers as arrays of the
    run's dtype, static fields as they are."""
    import jax.numpy as jnp

    out = {}
    for name, meta in KEYS.items():
        if meta["to"] is None:
            continue
        section, field_name = name.split(".", 1)
        v = getattr(getattr(cfg, section), field_name)
        if meta["convert"] is not None:
            v = meta["convert"](v, cfg)
        if isinstance(v, (float, tuple)):  # numbers become leaves; ints, strs, bools stay static
            v = jnp.asarray(v, dtype)
        out[meta["to"]] = v
    return out


def _build(cls, prefix: str, placed: dict, nodes: dict):
    kw = {}
    for f in dataclasses.fields(cls):
        path = f"{prefix}.{f.name}" if prefix else f.name
        if path in nodes:
            kw[f.name] = _build(nodes[path], path, placed, nodes)
        elif path in placed:
            kw[f.name] = placed[path]
    return cls(**kw)


def to_problem(cfg: Config, record_dtype: str | None = None):
    """The `rollout.Problem` of a config, built from the registry: each key's value lands at its
    `to` path, inside the variant types that `variants(cfg)` chooses."""
    from .rollout import Problem

    return _build(Problem, "", _placed(cfg, _dtype(cfg, record_dtype)), variants(cfg))


def _dtype(cfg: Config, name: str | None = None):
    """The run's array dtype (refused where float64 is asked for without x64)."""
    import jax.numpy as jnp

    from ._setup import require_dtype

    name = name or cfg.sim.dtype
    require_dtype(name, cfg.source)
    return jnp.float64 if name == "float64" else jnp.float32


def source(cfg: Config, name: str):
    """The Jacobian source `name` (exact | nominal | analytic | nn) as this config builds it,
    e.g. to record beside the gains' own (`rollout.run(pb, record=...)`)."""
    from .adaptation import Adaptive

    cfg = dataclasses.replace(
        cfg, adaptation=dataclasses.replace(cfg.adaptation, enabled=True, jacobian=name)
    )
    return _build(Adaptive, "gains", _placed(cfg, _dtype(cfg)), variants(cfg)).source


def leaf(pb, path: str):
    """The Problem field at a `to` path, or None where this Problem's variants have none."""
    x = pb
    for part in path.split("."):
        if not hasattr(x, part):
            return None
        x = getattr(x, part)
    return x


def set_leaf(pb, path: str, value):
    import equinox as eqx

    return eqx.tree_at(lambda p: leaf(p, path), pb, value)


def traced(name: str, pb) -> tuple[bool, str]:
    """(can be swept, why not): a key whose value is an array leaf of this Problem."""
    import equinox as eqx

    meta = KEYS[name]
    if meta["to"] is None:
        return False, "selects a variant or is no part of a run"
    if meta["fixed"]:
        return False, meta["fixed"]
    x = leaf(pb, meta["to"])
    if x is None:
        return False, "has no effect in this config (its variant is not in use)"
    section, field_name = name.split(".", 1)
    if section == "reference" and field_name != "origin":
        from .references import KINDS

        kind = KINDS[int(pb.ref.kind)]
        if field_name not in REFERENCE_KEYS[kind]:
            return False, f"has no effect on a '{kind}' reference"
    if not eqx.is_array(x):
        return False, "changes array shapes or the compiled program"
    return True, ""


POSITIVE = (positive, all_positive, nonneg)


def transform(name: str):
    """(to θ, from θ, the domain a start must lie in) for tuning a key: log space for a positive
    key, logit space for one in [0, 1), none for a real one."""
    import jax
    import jax.numpy as jnp

    check = KEYS[name]["check"]
    if check is unit_interval:
        return (lambda x: jnp.log(x / (1 - x))), jax.nn.sigmoid, "in (0, 1), in logit space"
    if check in POSITIVE:
        return jnp.log, jnp.exp, "positive, in log space"
    return (lambda x: x), (lambda t: t), "finite"


def tunable() -> tuple:
    """Every continuous key that lands in a traced leaf of some variant (`tune.params`)."""
    return tuple(
        k
        for k, m in KEYS.items()
        if m["to"] is not None and not m["fixed"] and m["kind"] in ("float", "vec")
    )


SELECTS = {
    "sim.dtype": "the dtype of every array leaf",
    "platform.kind": "selects the `platform` type (with `controller.type`)",
    "controller.type": "selects the `platform` type",
    "adaptation.enabled": "selects the `gains` type (`Fixed` / `Adaptive`)",
    "adaptation.jacobian": "selects the `gains.source` type",
}


def keys_markdown() -> str:
    """The README's config table: every key, its default, meaning and where it lands
    (`wmrjax keys`)."""
    import jax.numpy as jnp

    probe = from_dict({"reference": {"kind": "circle", "speed": 1.0, "radius": 1.0}})
    placed = _placed(probe, jnp.float32)
    rows = ["| key | default | meaning | lands in |", "|---|---|---|---|"]
    for name, m in KEYS.items():
        section, field_name = name.split(".", 1)
        value = getattr(
            ReferenceConfig() if section == "reference" else probe.__dict__[section], field_name
        )
        default = "required" if m["required"] else _fmt(value)
        if m["to"] is None:
            lands = SELECTS.get(name, "— (not part of a run)")
        elif m["fixed"]:
            lands = f"`{m['to']}` (not an axis: {m['fixed']})"
        elif hasattr(placed[m["to"]], "dtype"):
            lands = f"`{m['to']}` (traced)"
        else:
            lands = f"`{m['to']}` (static: changes the program)"
        doc = m["doc"].replace("|", "\\|")
        if m["choices"]:
            doc += " (" + " / ".join(f"`{c}`" for c in m["choices"]) + ")"
        rows.append(f"| `{name}` | {default} | {doc} | {lands} |")
    return "\n".join(rows) + "\n"


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, str):
        return f"`{v}`"
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt(x) if not isinstance(x, float) else f"{x:g}" for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    return f"{v:g}" if isinstance(v, float) else str(v)
