"""The Problem builder: a `Config` into the `rollout.Problem` pytree it describes.

Each key's value lands at its `to` path (numbers as array leaves of the run's dtype, ints,
strings and bools as static fields), inside the variant types the config selects (`variants`).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp

from ..adaptation import Adaptation, Adaptive, Fixed
from ..controllers import VelocityLoop
from ..direct_model import Excitation
from ..dynamic_nn import DynamicNN
from ..jacobians import AbstractModelBased
from ..platform import Change, Disturbance, Quiet, VelocityNoise
from ..references import Reference
from ..robot import Robot
from ..rollout import Problem
from .keys import ConfigError
from .sections import KEYS, LAWS, PLATFORMS, SOURCES, Config


def variants(cfg: Config) -> dict:
    """The variant types of a config: {Problem path: class}.  The platform and the Jacobian
    source are the types named by `[platform] kind` and `[adaptation] jacobian`."""
    platform = DynamicNN if cfg.controller.type == "dynamic_nn" else PLATFORMS[cfg.platform.kind]
    noisy = any(v > 0 for v in cfg.sim.velocity_noise)
    change = {"platform.change": Change} if math.isfinite(cfg.change.at) else {}
    return {
        "platform": platform,
        "platform.robot": Robot,
        "platform.loop": VelocityLoop,
        "platform.disturbance": Disturbance,
        **change,  # none: the platform's change stays None (the robot stays as it is)
        "ref": Reference,
        "law": LAWS[cfg.controller.law],
        "gains": Adaptive if cfg.adaptation.enabled else Fixed,
        "gains.law": Adaptation,
        "gains.source": SOURCES[cfg.adaptation.jacobian],
        "gains.source.excitation": Excitation,
        "sensor": VelocityNoise if noisy else Quiet,
    }


def placed(cfg: Config, dtype) -> dict:
    """{Problem path: value} of every key that lands in the Problem: numbers as arrays of the
    run's dtype, static fields as they are."""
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


def _build(cls, prefix: str, values: dict, nodes: dict):
    kw = {}
    for f in dataclasses.fields(cls):
        path = f"{prefix}.{f.name}" if prefix else f.name
        if path in nodes:
            kw[f.name] = _build(nodes[path], path, values, nodes)
        elif path in values:
            kw[f.name] = values[path]
    return cls(**kw)


def to_problem(cfg: Config, record_dtype: str | None = None) -> Problem:
    """The `rollout.Problem` of a config, built from the registry: each key's value lands at its
    `to` path, inside the variant types that `variants(cfg)` chooses."""
    pb = _build(Problem, "", placed(cfg, dtype(cfg, record_dtype)), variants(cfg))
    held = cfg.adaptation.nominal_of == "config"
    if held and isinstance(getattr(pb.gains, "source", None), AbstractModelBased):
        # the model holds the config's platform: a sweep axis of the robot leaves it as it is
        pb = eqx.tree_at(lambda p: p.gains.source.model, pb, pb.platform, is_leaf=_is_none)
    return pb


def _is_none(x) -> bool:
    return x is None


def require_dtype(name: str, source: str) -> None:
    """Refuse a float64 run when x64 is off (JAX would silently compute in float32)."""
    if name == "float64" and not jax.config.jax_enable_x64:
        raise ConfigError(
            f"{source}: [sim] dtype: 'float64' needs JAX's x64 mode: call wmrjax.setup() "
            "(or set JAX_ENABLE_X64=1) before running, or choose dtype = 'float32'"
        )


def dtype(cfg: Config, name: str | None = None):
    """The run's array dtype (refused where float64 is asked for without x64)."""
    name = name or cfg.sim.dtype
    require_dtype(name, cfg.source)
    return jnp.float64 if name == "float64" else jnp.float32


def source(cfg: Config, name: str):
    """The Jacobian source `name` (exact | nominal | analytic | nn) as this config builds it,
    e.g. to record beside the gains' own (`rollout.run(pb, record=...)`)."""
    cfg = dataclasses.replace(
        cfg, adaptation=dataclasses.replace(cfg.adaptation, enabled=True, jacobian=name)
    )
    return _build(Adaptive, "gains", placed(cfg, dtype(cfg)), variants(cfg)).source
