"""cos θ and sin θ of the robot's heading, in one vectorised evaluation.

The closed loop takes cos and sin of θ and e_θ about ten times a period (Eq. 26, 27, 35, the
plant's lifted state).  XLA's CPU backend calls the C library once per element for `jnp.cos`
and `jnp.sin` and recomputes them in every kernel that reads them; in float64 `cos_sin`
instead computes both from one Cody & Waite reduction (1980),
    n = round(x · 2/π),  r = x − n (P₁ + P₂ + P₃) ∈ [−π/4, π/4],
with π/2 split so that n P₁ and n P₂ are exact for |n| < 2²⁰ (|x| < 1.6e6 rad), then Taylor
series of sin r and cos r to r¹⁷ and r¹⁸, and the quadrant n mod 4: within 2 ulp of the C
library below `LIMIT` (tests/test_trig.py).  At and beyond it (260 000 turns) the reduction is
not exact and the value is NaN, so a run that gets there is non-finite and flagged as diverged,
not given a wrong number (a fallback to the library's values, selected or branched to, made the
closed loop several times slower).  ±∞ and NaN give NaN; the derivative is a custom JVP; the
series is its own `jax.jit`, so a program lowers it once per shape.  The speed it gives is
measured in benchmarks/RESULTS.md.  In float32 it is `jnp.cos` and `jnp.sin`.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jax import Array

# π/2 = P1 + P2 + P3: P1 and P2 with 31 and 32 significant bits, P3 the remainder (to 1e-37)
P1 = float.fromhex("0x1.921fb54400000p+0")
P2 = float.fromhex("0x1.0b4611a600000p-34")
P3 = 2.0222662487959506e-21
TWO_OVER_PI = 0.6366197723675814
LIMIT = (2.0**20 - 1) * (P1 + P2)  # |n| < 2²⁰ below it: the reduction is exact

SIN = [(-1) ** k / math.factorial(2 * k + 1) for k in range(1, 9)]  # of r³ … r¹⁷
COS = [(-1) ** k / math.factorial(2 * k) for k in range(1, 10)]  # of r² … r¹⁸


def _horner(coefficients: list, z: Array) -> Array:
    acc = jnp.full_like(z, coefficients[-1])
    for c in coefficients[-2::-1]:
        acc = acc * z + c
    return acc


@jax.custom_jvp
def _cos_sin64(x: Array) -> tuple[Array, Array]:
    return _series(x)


@jax.jit  # traced and lowered once per shape, not at each of a period's ten calls
def _series(x: Array) -> tuple[Array, Array]:
    n = jnp.round(x * TWO_OVER_PI)
    r = ((x - n * P1) - n * P2) - n * P3
    z = r * r
    s = r + r * z * _horner(SIN, z)
    c = 1 + z * _horner(COS, z)
    q = n - 4 * jnp.floor(n * 0.25)  # the quadrant, n mod 4: x = r + q π/2 (mod 2π)
    odd = (q == 1) | (q == 3)
    sin = jnp.where(odd, c, s) * jnp.where(q >= 2, -1.0, 1.0)
    cos = jnp.where(odd, s, c) * jnp.where((q == 1) | (q == 2), -1.0, 1.0)
    near = jnp.abs(x) < LIMIT  # beyond, the reduction is not exact: NaN, not a wrong value
    return jnp.where(near, cos, jnp.nan), jnp.where(near, sin, jnp.nan)


@_cos_sin64.defjvp
def _cos_sin64_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    c, s = _cos_sin64(x)
    return (c, s), (-s * dx, c * dx)


def cos_sin(x: Array) -> tuple[Array, Array]:
    """(cos x, sin x): in float64 by the vectorised reduction and series above, otherwise
    `jnp.cos` and `jnp.sin`."""
    x = jnp.asarray(x)
    if x.dtype == jnp.float64:
        return _cos_sin64(x)
    return jnp.cos(x), jnp.sin(x)
