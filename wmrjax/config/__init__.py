"""Experiment configs: TOML files loaded into frozen, validated dataclasses, and the Problem
they describe.

- `keys`: the key DSL (`key`, the value checks, `section`, `ConfigError`);
- `sections`: the sections' declarations, `Config`, `KEYS`;
- `reading`: files, `--set` overrides and the rules across keys;
- `problem`: `to_problem`, the `rollout.Problem` of a config;
- `registry`: where a key lands, whether it can be swept or tuned, the table of keys;
- `shipped`: the configs installed with the package.
"""

from . import shipped
from .keys import (
    PER_GAIN,
    ConfigError,
    all_positive,
    key,
    nonneg,
    ordered,
    positive,
    section,
    seed,
    value,
)
from .problem import dtype, placed, require_dtype, source, to_problem, variants
from .reading import PLATFORM_SECTIONS, from_dict, load, parse_override, read_toml, toml_text
from .registry import acts, config_markdown, keys_markdown, leaf, set_leaf, traced, transform
from .sections import KEYS, LAWS, PLATFORMS, SECTIONS, SOURCES, Config, TuneConfig, periods, tunable

__all__ = [
    "Config", "ConfigError", "KEYS", "LAWS", "PER_GAIN", "PLATFORMS", "PLATFORM_SECTIONS",
    "SECTIONS", "SOURCES", "TuneConfig", "acts", "all_positive", "config_markdown", "dtype",
    "from_dict", "key", "keys_markdown", "leaf", "load", "nonneg", "ordered", "parse_override",
    "periods", "placed", "positive", "read_toml", "require_dtype", "section", "seed", "set_leaf",
    "shipped", "source", "to_problem", "toml_text", "traced", "transform", "tunable", "value",
    "variants"
]  # fmt: skip
