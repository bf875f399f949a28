"""The settings of `wmrjax excite` and `wmrjax identify`: `[excite]` and `[identify]` of an
identification file (configs/identify.toml), read and checked together, so that a file either
command is given is valid for both."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..config import ConfigError, all_positive, key, positive, read_toml, section

MAX_SAMPLES = 10**7  # an excitation of at most this many commands (a CSV of about 300 MB)
MAX_SINES = 10**8  # samples × sines of the two multisines (8 bytes each, and their sum)
MAX_SUBSTEPS = 10**4  # RK4 substeps of a period in identify's simulation


@dataclass(frozen=True)
class ExciteSection:
    duration: float = key("float", 120.0, "length of the sequence [s]", positive)
    control_period: float = key("float", 0.05, "T_s, the period of the commands [s]", positive)
    u_min: float = key("float", 0.0, "least forward command [m/s]")
    u_max: float = key("float", 0.8, "largest forward command [m/s]")
    w_max: float = key("float", 2.5, "largest |turn-rate command| [rad/s]", positive)
    f_min: float = key("float", 0.02, "lowest frequency [Hz]", positive)
    f_max: float = key("float", 2.0, "highest frequency [Hz], below 1/(2 T_s)", positive)
    lines: int = key("int", 12, "sines per signal", positive)
    large: float = key(
        "float", 0.5, "share of the sequence in large-signal blocks (steps, reversals, chirps)",
        lambda v: None if 0 <= v < 1 else "in [0, 1)",
    )  # fmt: skip
    block: float = key("float", 10.0, "length of each block, multisine or large-signal [s]",
                       positive)  # fmt: skip
    u_large: float = key("float", 1.2, "largest |u_ref| of the large-signal blocks [m/s] "
                         "(the Pioneer 3-DX's limit)", positive)  # fmt: skip
    w_large: float = key("float", 5.236, "largest |ω_ref| of the large-signal blocks [rad/s] "
                         "(the Pioneer 3-DX's limit)", positive)  # fmt: skip


def load_settings(path: Path | None) -> tuple:
    """(ExciteSection, IdentifySection) of an identification file (none: the defaults), both
    checked whichever command reads it."""
    if path is None:
        return ExciteSection(), IdentifySection()
    raw = read_toml(Path(path))
    for sec in raw:
        if sec not in ("excite", "identify"):
            raise ConfigError(f"{path}: [{sec}]: unknown section (expected [excite], [identify])")
    ex = section(str(path), "[excite]", raw.get("excite", {}), ExciteSection)
    idf = section(str(path), "[identify]", raw.get("identify", {}), IdentifySection)
    if idf.substeps > MAX_SUBSTEPS:
        raise ConfigError(
            f"{path}: [identify] substeps: expected at most {MAX_SUBSTEPS} a period, got "
            f"{idf.substeps}"
        )
    _check_excite(path, ex)
    return ex, idf


def _check_excite(path, ex: ExciteSection) -> None:
    if ex.u_max <= ex.u_min:
        raise ConfigError(f"{path}: [excite] u_max: expected more than u_min = {ex.u_min}")
    if ex.f_max >= 0.5 / ex.control_period or ex.f_min >= ex.f_max:
        raise ConfigError(
            f"{path}: [excite] f_max: expected f_min < f_max < 1/(2 T_s) = "
            f"{0.5 / ex.control_period:g} Hz"
        )
    if ex.duration < 2 / ex.f_min:
        raise ConfigError(
            f"{path}: [excite] duration: expected at least two periods of f_min "
            f"({2 / ex.f_min:g} s)"
        )
    if ex.block < 10 * ex.control_period or ex.block > ex.duration:
        raise ConfigError(
            f"{path}: [excite] block: expected at least ten control periods "
            f"({10 * ex.control_period:g} s) and at most the duration ({ex.duration:g} s)"
        )
    samples = ex.duration / ex.control_period
    if samples > MAX_SAMPLES or samples * 2 * ex.lines > MAX_SINES:
        raise ConfigError(
            f"{path}: [excite] duration: {samples:.3g} commands of {2 * ex.lines} sines "
            f"(expected at most {MAX_SAMPLES:.0e} commands and {MAX_SINES:.0e} samples of sines: "
            "a shorter sequence, a longer control period or fewer lines)"
        )


@dataclass(frozen=True)
class IdentifySection:
    smooth: int = key("int", 3, "Savitzky–Golay half-window of step 1 [samples]", positive)
    window: float = key("float", 2.0, "length of step 2's simulated windows [s]", positive)
    steps: int = key("int", 600, "Adam steps of step 2 and of the pi fit", positive)
    learning_rate: float = key("float", 0.01, "Adam's step, relative to each θ's scale", positive)
    substeps: int = key("int", 10, "RK4 substeps per period of the simulation", positive)
    model: str = key(
        "str", "velocity_input", "the model platform.toml holds: velocity_input (θ1 … θ6) or "
        "pi (the pi platform: Eq. 25 under a torque-limited PI wheel loop, with the floor's "
        "scrub; θ is fitted too, as its start)", choices=("velocity_input", "pi"),
    )  # fmt: skip
    robot: tuple = key(
        "vec", (9.0, 0.0975, 0.165), "pi: the body's m [kg], R [m] and L [m], given (a log of "
        "velocities shows the forces only over m)", all_positive, 3,
    )  # fmt: skip


@dataclass(frozen=True)
class IdentifySpec:
    """What `wmrjax identify` fits: the log (`identify.read_log`), the settings and the log's
    name, and a second log of another kind to validate on (`--validate`)."""

    log: dict
    settings: IdentifySection
    source: str
    validate: dict | None = None
    validate_source: str | None = None
