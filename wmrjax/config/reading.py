"""Reading a config: TOML files, `--set` overrides and the rules across keys, into a `Config`."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..references import PATHS, parameters
from .keys import PER_GAIN, ConfigError, preview, section
from .sections import KEYS, LAWS, SECTIONS, ChangeConfig, Config, ReferenceConfig


def _check_reference(src: str, ref: ReferenceConfig, table: dict):
    needed = parameters(ref.kind)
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


FLOAT32_MAX = float(np.finfo(np.float32).max)


def _check_float32(source: str, cfg: Config) -> None:
    """Refuse a finite number that float32 cannot hold (it would run as inf)."""
    for name in KEYS:
        section_name, key_name = name.split(".", 1)
        v = getattr(getattr(cfg, section_name), key_name)
        flat = v if isinstance(v, tuple) else (v,)
        flat = [x for row in flat for x in (row if isinstance(row, tuple) else (row,))]
        big = [
            x for x in flat if isinstance(x, float) and math.isfinite(x) and abs(x) > FLOAT32_MAX
        ]
        if big:
            raise ConfigError(
                f"{source}: [{section_name}] {key_name}: expected a number float32 can hold "
                f"(|x| ≤ {FLOAT32_MAX:.4g}, [sim] dtype = 'float32'), got {big[0]!r}"
            )


def _per_gain(source: str, cfg: Config, raw: dict) -> Config:
    """Each per-gain key as long as the law has gains: one the file leaves out takes the law's
    default (`AbstractLaw.defaults`, else Kanayama's default repeated or cut where its values
    are all one number); one the file gives must have that length."""
    law = LAWS[cfg.controller.law]
    n = len(law.gains)
    for name, meta in KEYS.items():
        if meta["length"] != PER_GAIN:
            continue
        section_name, key_name = name.split(".", 1)
        v = getattr(getattr(cfg, section_name), key_name)
        if len(v) == n:
            continue
        if key_name in raw.get(section_name, {}):
            raise ConfigError(
                f"{source}: [{section_name}] {key_name}: expected a list of {n} numbers (the "
                f"gains {', '.join(law.gains)} of [controller] law = {law.name!r}), got {list(v)}"
            )
        default = law.defaults.get(name, (v[0],) * n if len(set(v)) == 1 else None)
        if default is None:
            raise ConfigError(
                f"{source}: [{section_name}] {key_name}: missing (expected {n} numbers for the "
                f"gains {', '.join(law.gains)} of [controller] law = {law.name!r})"
            )
        part = dataclasses.replace(getattr(cfg, section_name), **{key_name: tuple(default)})
        cfg = dataclasses.replace(cfg, **{section_name: part})
    return cfg


def from_dict(raw: dict, source: str = "<dict>") -> Config:
    """Validate a raw TOML dict into a Config (raises ConfigError)."""
    unknown = sorted(set(raw) - set(SECTIONS))
    if unknown:
        name = unknown[0] if unknown[0].isprintable() else repr(unknown[0])
        raise ConfigError(
            f"{source}: [{name}]: unknown section (expected one of: {', '.join(SECTIONS)})"
        )
    if "reference" not in raw:
        raise ConfigError(f"{source}: [reference]: missing section (expected a reference path)")
    sections = {name: section(source, f"[{name}]", raw[name], SECTIONS[name]) for name in raw}
    _check_reference(source, sections["reference"], raw["reference"])
    cfg = _per_gain(source, Config(**sections, source=source), raw)
    if cfg.sim.dtype == "float32":
        _check_float32(source, cfg)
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
    _check_change(source, cfg)
    if cfg.network.output == "tanh" and cfg.network.inputs == "command":
        raise ConfigError(
            f"{source}: [network] output: expected 'linear' with inputs = 'command' (a tanh "
            "output is bounded to ±1, an absolute pose is not)"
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


def _check_change(source: str, cfg: Config) -> None:
    """Refuse a [change] that would not act: values set but no time, a kind the platform
    does not have, a torque limit scaled where there is none."""
    ch, default = cfg.change, ChangeConfig()
    values = [f for f in ("mass_scale", "drag", "wheel_torque_scale", "loop_scale")
              if getattr(ch, f) != getattr(default, f)]  # fmt: skip
    where = f"{source}: [change]"
    if math.isinf(ch.at):
        if values:
            raise ConfigError(f"{where} at: expected the time of the change [s], since "
                              f"{', '.join(values)} is set (at = inf: never)")  # fmt: skip
        return
    if cfg.controller.type == "dynamic_nn":
        raise ConfigError(f"{where} at: expected inf with [controller] type = 'dynamic_nn' "
                          "(its platform takes no change)")  # fmt: skip
    if cfg.platform.kind == "velocity_input" and ch.loop_scale != 1.0:
        raise ConfigError(f"{where} loop_scale: expected 1.0 on velocity_input (its identified "
                          "model has no loop gains to scale)")  # fmt: skip
    limited = (math.isfinite(cfg.robot.torque_limit) if cfg.platform.kind != "velocity_input"
               else all(math.isfinite(a) for a in cfg.platform.wheel_accel))  # fmt: skip
    if ch.wheel_torque_scale != default.wheel_torque_scale and not limited:
        raise ConfigError(f"{where} wheel_torque_scale: expected (1.0, 1.0) without a torque "
                          "limit ([robot] torque_limit on pd, [platform] wheel_accel on "
                          "velocity_input): there is none to scale")  # fmt: skip


def parse_override(text: str) -> tuple[str, str, Any]:
    """'section.key=value' with value in TOML syntax (bare words are taken as strings)."""
    if not text.isprintable():
        raise ConfigError(
            f"--set {preview(text)}: expected one assignment on one line, without control "
            "characters (repeat --set for each key)"
        )
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError(
            f"--set {preview(text)}: expected section.key=value, e.g. sim.duration=10"
        )
    lhs, rhs = text.split("=", 1)
    section, name = lhs.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {rhs}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    except RecursionError:
        raise ConfigError(f"--set {preview(text)}: nested too deeply") from None
    return section, name, value


PLATFORM_SECTIONS = ("platform", "robot", "velocity_loop")  # what a platform file may set


def load(path: str | Path, overrides: list[str] = (), platform: str | Path | None = None) -> Config:
    """Read, override and validate a config file (raises ConfigError).  `platform`: a file
    whose [platform] (and [robot], [velocity_loop]) keys replace the config's, before the
    overrides: the platform.toml that `wmrjax identify` writes, limits included."""
    raw = read_toml(path)
    src = str(path)
    if platform is not None:
        given = read_toml(platform)
        for sec, table in given.items():
            if sec not in PLATFORM_SECTIONS or not isinstance(table, dict):
                raise ConfigError(
                    f"{platform}: [{sec}]: not a platform section (expected "
                    f"{', '.join(f'[{s}]' for s in PLATFORM_SECTIONS)})"
                )
            base = raw.setdefault(sec, {})
            if not isinstance(base, dict):
                raise ConfigError(f"{src}: [{sec}]: expected a table of keys")
            base.update(table)
        src = f"{path} (with --platform {platform})"
    for text in overrides:
        section, name, value = parse_override(text)
        table = raw.setdefault(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{src}: [{section}]: expected a table of keys")
        if (section, name) == ("reference", "kind") and isinstance(value, str) and value in PATHS:
            # a new kind replaces the file's path: drop the keys only the old kind used
            keep = set(parameters(value)) | {"origin"}
            for k in [k for k in table if k not in keep]:
                del table[k]
        table[name] = value
    if overrides:
        src = f"{src} (with --set {' '.join(overrides)})"
    return from_dict(raw, src)


def toml_text(sections: dict) -> str:
    """{section: {key: value}} as TOML, each float at full precision (`repr`), so that a file
    read back holds the same numbers: what a platform file written by the project needs."""

    def value(v):
        if isinstance(v, (tuple, list)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return f'"{v}"' if isinstance(v, str) else repr(float(v))

    return "\n".join(f"[{sec}]\n" + "".join(f"{k} = {value(v)}\n" for k, v in keys.items())
                     for sec, keys in sections.items())  # fmt: skip


def read_toml(path: str | Path) -> dict:
    path = Path(path)
    if path.exists() and not path.is_file():  # a folder, a FIFO or a device: never read
        kind = "a folder" if path.is_dir() else "not a regular file"
        raise ConfigError(f"{path}: {kind} (expected a TOML config file)")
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
    except RecursionError:
        raise ConfigError(f"{path}: TOML nested too deeply") from None
