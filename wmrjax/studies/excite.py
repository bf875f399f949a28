"""`wmrjax excite`: a persistently exciting command sequence to play on a robot and log, for
`wmrjax identify` (docs/MODEL.md §Platforms, the velocity-input model).

The sequence is blocks of `block` seconds.  In the small-signal blocks u_ref and ω_ref are
multisines, each a sum of sines at `lines` frequencies spread logarithmically over
[f_min, f_max] with Schroeder's phases (a low crest factor), scaled to fill u_ref ∈
[u_min, u_max], |ω_ref| ≤ w_max.  The two signals use interleaved frequencies, so that their
effects on u and ω can be told apart; ω² and u ω then vary too, which θ3 and θ5 need.
A share `large` of the blocks, spread evenly, is large-signal, up to |u_ref| ≤ u_large and
|ω_ref| ≤ w_large (by default the Pioneer 3-DX's command limits), in turn: steps between
random levels, reversals (square waves from one limit to the other) and chirps over
f_min … f_max: what a tracking controller asks of the robot, where its firmware saturates.
The settings are `[excite]` of configs/identify.toml.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .. import io
from .identify_settings import ExciteSection, load_settings
from .result import Result


def load_excite(path: Path | None) -> ExciteSection:
    """[excite] of an identification file (none: the defaults); [identify] is checked too."""
    return load_settings(path)[0]


def multisine(t: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Σ_i sin(2π f_i t + φ_i) with Schroeder's phases φ_i = −π i (i − 1) / n, scaled to [−1, 1]."""
    n = len(freqs)
    phase = -math.pi * np.arange(n) * (np.arange(n) - 1) / n
    x = np.sin(2 * math.pi * freqs[None] * t[:, None] + phase[None]).sum(1)
    return x / np.max(np.abs(x))


KINDS = ("steps", "reversals", "chirp")  # the large-signal blocks, in turn


def large_signal(tau: np.ndarray, kind: str, ex: ExciteSection, seed: int) -> tuple:
    """(u_ref, ω_ref) of one large-signal block over its own time τ ∈ [0, block)."""
    B, U, W = ex.block, ex.u_large, ex.w_large
    if kind == "steps":  # eight holds at random levels, reversals among them
        rng = np.random.default_rng(seed)
        hold = np.minimum((tau / B * 8).astype(int), 7)
        u = U * rng.choice([-0.5, 0.0, 0.5, 1.0], 8)[hold]
        return u, W * rng.choice([-1.0, -0.5, 0.0, 0.5, 1.0], 8)[hold]
    if kind == "reversals":  # ω from one limit to the other every B/4, u every B/2
        return U * np.sign(np.sin(2 * np.pi * tau / B + 0.5)), W * np.sign(
            np.sin(4 * np.pi * tau / B + 0.5)
        )
    phase = ex.f_min * tau + (ex.f_max - ex.f_min) * tau**2 / (2 * B)  # f_min → f_max
    return U * np.cos(np.pi * phase), W * np.sin(2 * np.pi * phase)


def commands(ex: ExciteSection) -> dict:
    """{t, u_ref, w_ref, large} of the sequence (`large`: the sample is in a large block)."""
    t = np.arange(round(ex.duration / ex.control_period)) * ex.control_period
    f = np.geomspace(ex.f_min, ex.f_max, 2 * ex.lines)
    mid, half = (ex.u_max + ex.u_min) / 2, (ex.u_max - ex.u_min) / 2
    u, w = mid + half * multisine(t, f[0::2]), ex.w_max * multisine(t, f[1::2])
    i = np.floor(t / ex.block + 1e-9).astype(int)
    large = np.floor((i + 1) * ex.large) > np.floor(i * ex.large)  # a share `large`, spread
    for n, b in enumerate(np.unique(i[large])):
        m = i == b
        u[m], w[m] = large_signal(t[m] - t[m][0], KINDS[n % len(KINDS)], ex, seed=int(b))
    return dict(t=t, u_ref=u, w_ref=w, large=large)


def validation_commands(ex: ExciteSection) -> dict:
    """{t, u_ref, w_ref} of a sequence of another kind, for `wmrjax identify --validate`: as
    long, large-signal blocks only, in another order and at other random levels."""
    t = np.arange(round(ex.duration / ex.control_period)) * ex.control_period
    u, w = np.empty_like(t), np.empty_like(t)
    i = np.floor(t / ex.block + 1e-9).astype(int)
    for b in np.unique(i):
        m = i == b
        kind = KINDS[(len(KINDS) - 1 - b) % len(KINDS)]  # chirp, reversals, steps, …
        u[m], w[m] = large_signal(t[m] - t[m][0], kind, ex, seed=10_000 + int(b))
    return dict(t=t, u_ref=u, w_ref=w)


def _csv(c: dict, Ts: float) -> str:
    rows = np.stack([c["t"], c["u_ref"], c["w_ref"]], 1)
    d = max(6, math.ceil(-math.log10(Ts)) + 3)  # t to a thousandth of T_s
    return "t,u_ref,w_ref\n" + "".join(f"{a:.{d}f},{b:.6f},{w:.6f}\n" for a, b, w in rows)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExciteResult(Result):
    """`wmrjax excite`'s result: the sequences it wrote (CSV files, `identify.read_log`'s
    input once logged) and the settings they follow."""

    out: Path  # DIR/excitation.csv
    samples: int
    spec: ExciteSection
    validation: Path | None  # DIR/validation.csv, if asked for


def run(spec: ExciteSection, workdir: Path, validation: bool = False) -> ExciteResult:
    """Write DIR/excitation.csv (t, u_ref, w_ref), and DIR/validation.csv if asked."""
    c = commands(spec)
    out = Path(workdir) / "excitation.csv"
    io.write_text(out, _csv(c, spec.control_period))
    other = None
    if validation:
        other = Path(workdir) / "validation.csv"
        io.write_text(other, _csv(validation_commands(spec), spec.control_period))
    return ExciteResult(workdir=Path(workdir), out=out, samples=len(c["t"]), spec=spec,
                        validation=other)  # fmt: skip


def report(res: ExciteResult) -> str:
    ex = res.spec
    return (
        f"wrote {res.out}: {res.samples} commands every {ex.control_period:g} s "
        f"({ex.duration:g} s), u_ref in [{ex.u_min:g}, {ex.u_max:g}] m/s, |ω_ref| ≤ {ex.w_max:g} "
        f"rad/s, {ex.lines} sines each over {ex.f_min:g}–{ex.f_max:g} Hz, and {ex.large:.0%} of "
        f"it in large-signal blocks of {ex.block:g} s (steps, reversals, chirps) up to "
        f"{ex.u_large:g} m/s and {ex.w_large:g} rad/s; play it on the robot, log "
        "t,u_ref,w_ref,u,w and run wmrjax identify LOG"
    ) + (
        f"\nwrote {res.validation}: play and log it too, for identify LOG --validate LOG2"
        if res.validation
        else ""
    )
