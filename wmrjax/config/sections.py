"""The config's sections: one frozen dataclass of `keys.key` declarations per TOML table,
declared by family in `plant_sections`, `control_sections` and `run_sections`; [tune], whose
params are any traced key of the others (`tunable`), here.

Each key names the `rollout.Problem` field it lands in (`to`).  The choices of a key that selects
a variant are read off the types: platform kinds off `platform.AbstractPlatform`'s subclasses,
Jacobian sources off `jacobians.AbstractJacobian`'s, reference kinds off `references.PATHS`,
control laws off `laws.AbstractLaw`'s (`variants.Registry`: a class defined later is offered too).
`KEYS` is every key once, `tunable()` those a gradient can tune.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .control_sections import (
    LAWS,
    SOURCES,
    AdaptationConfig,
    ControllerConfig,
    DynamicNNConfig,
    NetworkConfig,
)
from .keys import key, nonneg, positive
from .plant_sections import (
    PLATFORMS,
    ChangeConfig,
    DisturbanceConfig,
    PlantConfig,
    PlatformConfig,
    RobotConfig,
    VelocityLoopConfig,
)
from .run_sections import MetricsConfig, ReferenceConfig, SimConfig, exact_heading

__all__ = [
    "KEYS", "LAWS", "PLATFORMS", "SECTIONS", "SOURCES", "AdaptationConfig", "ChangeConfig",
    "Config", "ControllerConfig", "DisturbanceConfig", "DynamicNNConfig", "MetricsConfig",
    "NetworkConfig", "PlatformConfig", "ReferenceConfig", "RobotConfig", "SimConfig", "TuneConfig",
    "VelocityLoopConfig", "exact_heading", "tunable",
]  # fmt: skip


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


def periods(duration: float, control_period: float) -> int:
    """N, the control periods of a run of `duration` seconds."""
    return int(round(duration / control_period))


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
    change: ChangeConfig = ChangeConfig()
    dynamic_nn: DynamicNNConfig = DynamicNNConfig()
    tune: TuneConfig = TuneConfig()
    metrics: MetricsConfig = MetricsConfig()
    plant: PlantConfig = PlantConfig()
    source: str = "<dict>"

    @property
    def N(self) -> int:
        return periods(self.sim.duration, self.sim.control_period)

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
    "change": ChangeConfig,
    "dynamic_nn": DynamicNNConfig,
    "tune": TuneConfig,
    "metrics": MetricsConfig,
    "plant": PlantConfig,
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
