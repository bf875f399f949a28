"""The plant's sections: [robot] (Eq. 25), [velocity_loop] (Eq. 28–29), [platform],
[disturbance] and [change]; `PLATFORMS`, the platform kinds read off
`platform.AbstractPlatform`'s final subclasses (`variants.Registry`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..platform import AbstractPlatform
from ..variants import Registry
from .keys import all_positive, key, nonneg, positive

PLATFORMS = Registry(AbstractPlatform, "kind")  # [platform] kind -> type


def _scrub(v):
    return None if v[0] >= 0 and v[1] > 0 else "T_t ≥ 0 and ω_t > 0 (ω_t divides ω)"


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
    scrub: tuple = key(
        "vec",
        (0.0, 1.0),
        "pi: the ground's resistance to turning, −T_t tanh(ω/ω_t) on Eq. 25's ω axis "
        "(T_t [N m], ω_t [rad/s]; the tyres' scrub)",
        _scrub,
        2,
        to="platform.scrub",
    )


@dataclass(frozen=True)
class VelocityLoopConfig:
    """The platform's built-in PD velocity loop (Eq. 28–29), in (u, ω) coordinates or per
    wheel."""

    kp: tuple = key(
        "vec",
        (140.0, 4.4),
        "K_P = (k_pu [N s/m], k_pω [N m s]); per wheel (K_Pr, K_Pl) [N m s/rad]",
        nonneg,
        2,
        to="platform.loop.kp",
    )
    kd: tuple = key(
        "vec",
        (0.2, 0.006),
        "K_D = (k_du [N s²/m], k_dω [N m s²]); per wheel (K_Dr, K_Dl) [N m s²/rad]",
        nonneg,
        2,
        to="platform.loop.kd",
    )
    coordinates: str = key(
        "str",
        "body",
        "body: K_P, K_D act on (u, ω) errors (the project's reading); wheel: on each wheel's "
        "rate error, diag(K_Pr, K_Pl) as Eq. 29 writes it (equal gains k: the body loop with "
        "K_P = (2k/R², 2kL²/R²))",
        choices=("body", "wheel"),
        to="platform.loop.coordinates",
    )
    integral: float = key(
        "float",
        0.0,
        "pi: the integral gain over the proportional one, k_i [1/s]: each wheel's rate error, "
        "summed once a period, shifts its setpoint by k_i ξ",
        nonneg,
        to="platform.integral",
    )


def _theta(v):
    return None if v[0] > 0 and v[1] > 0 else "θ1 > 0 and θ2 > 0 (they divide u_ref and ω_ref)"


@dataclass(frozen=True)
class PlatformConfig:
    """What turns the command into motion (docs/MODEL.md §Platforms); see `platform`."""

    kind: str = key(
        "str",
        "pd",
        "pd: Eq. 25 under the PD velocity loop of [robot] and [velocity_loop]; pi: the same "
        "with [velocity_loop] integral and [robot] scrub (a firmware's PI loop, the ground's "
        "resistance to turning); velocity_input: "
        "the identified model u̇ = (θ3/θ1) ω² − (θ4/θ1) u + u_ref/θ1, "
        "ω̇ = −(θ5/θ2) u ω − (θ6/θ2) ω + ω_ref/θ2 (De La Cruz & Carelli 2006)",
        choices=PLATFORMS,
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
    wheel_accel: tuple = key(
        "vec",
        (math.inf, math.inf),
        "velocity_input's torque-limited wheels: (a_u, a_ω), the largest u̇ [m/s²] and ω̇ "
        "[rad/s²] when the other is zero; each wheel's share |u̇/a_u ± ω̇/a_ω| ≤ 1 (inf: none; "
        "a sweep over it needs a finite value here)",
        all_positive,
        2,
        to="platform.wheel_accel",
        inf_ok=True,
        convert=lambda v, cfg: None if all(math.isinf(x) for x in v) else v,
    )
    envelope: tuple = key(
        "vec",
        (math.inf,) * 4,
        "the range the identification log explored, (|u| [m/s], |ω| [rad/s], |u̇| [m/s²], |ω̇| "
        "[rad/s²]), which `wmrjax identify` writes (inf: none): a run that takes the model "
        "beyond it is warned, once; no part of the run",
        nonneg,
        4,
        inf_ok=True,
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


@dataclass(frozen=True)
class ChangeConfig:
    """The robot changed during the run, from t = at on (`platform.Change`): a payload picked
    up or dropped, a drag, a weaker wheel, a retuned velocity loop.  The exact Jacobian (an
    oracle) follows it; the nominal model does not unless model_knows."""

    at: float = key(
        "float", math.inf, "when the robot changes [s] (inf: never; a sweep over the change "
        "needs a finite value here)", nonneg, to="platform.change.at", inf_ok=True,
    )  # fmt: skip
    mass_scale: float = key(
        "float", 1.0, "m and I_c (θ1 and θ2 of velocity_input) × this", positive,
        to="platform.change.mass_scale",
    )  # fmt: skip
    drag: tuple = key(
        "vec", (0.0, 0.0), "a viscous drag (b_u [N s/m], b_ω [N m s/rad]) added to Eq. 25: "
        "d = −b ⊙ (u, ω)", nonneg, 2, to="platform.change.drag",
    )  # fmt: skip
    wheel_torque_scale: tuple = key(
        "vec", (1.0, 1.0), "each wheel's (right, left) torque limit × this ([robot] "
        "torque_limit on pd, [platform] wheel_accel on velocity_input)", all_positive, 2,
        to="platform.change.wheel_torque_scale",
    )  # fmt: skip
    loop_scale: float = key(
        "float", 1.0, "the velocity loop's K_P and K_D × this (pd)", positive,
        to="platform.change.loop_scale",
    )  # fmt: skip
    model_knows: bool = key(
        "bool", False, "the nominal model changes with the robot (default: it does not)",
        to="platform.change.model_knows",
    )  # fmt: skip


@dataclass(frozen=True)
class PlantConfig:
    """An outside plant's settings (`--plant mujoco`: `mujoco_plant.MujocoRobot`, a Pioneer
    3-DX-like base; docs/PLANTS.md); no part of a simulated run."""

    mass: float = key("float", 9.0, "the base's mass [kg] (the Pioneer 3-DX's 9 kg)", positive)
    torque_limit: float = key(
        "float", 1.5, "each wheel's torque limit [N m] (an assumption: sweep it)", positive
    )
    wheel_gain: float = key(
        "float",
        0.165,
        "the firmware's per-wheel velocity loop, τ = k (ω_set − ω) [N m s/rad] (an assumption: "
        "about 0.26 s to a speed step, the identified Pioneer's θ1/θ4)",
        positive,
    )
    wheel_integral: float = key(
        "float", 1.0, "the velocity loop's integral gain over its proportional one, k_i [1/s] "
        "(an assumption: it sets how far the torque-limited loop rings at high gains)",
        positive,
    )  # fmt: skip
    u_max: float = key("float", 1.2, "the firmware's forward command clip [m/s]", positive)
    w_max: float = key("float", 5.236, "the firmware's turn-rate command clip [rad/s]", positive)
    timestep: float = key(
        "float", 0.001, "the physics and the velocity loop's period [s]", positive
    )
    noise: tuple = key("vec", (0.0, 0.0), "std of the measured (u, ω) [m/s, rad/s]", nonneg, 2)
    seed: int = key("int", 0, "seed of the measurement noise", nonneg)
