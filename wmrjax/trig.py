"""cos θ and sin θ of the robot's heading, in one vectorised evaluation.

The closed loop takes the cosine and sine of θ and of e_θ about a dozen times a period: T_e
(Eq. 26), Kanayama's law (Eq. 27), ∂v_c/∂K (Eq. 35), the plant's lifted state
(`platform.period`) and the kinematic matrices of `robot`.  XLA's CPU backend computes
`jnp.cos` and `jnp.sin` by calling the C library once per element (8–11 ns each in float64
on this machine, against 0.5–0.7 ns for a division: `python benchmarks/profile_parts.py
--ops`), and its fusion pass counts them as cheap, so it recomputes them in every kernel that
reads them: 11 calls per member-period for 3 angles (`python benchmarks/trace_kernels.py
--float64 --libm-trig`).  With `cos_sin` the float64 loop runs 1.14–1.19× faster
(`python benchmarks/experiments.py libm-trig`; benchmarks/RESULTS.md).

In float64 `cos_sin` computes both from one reduction, with multiplies and adds that XLA
vectorises:

    n = round(x · 2/π),  r = x − n (P₁ + P₂ + P₃) ∈ [−π/4, π/4]          (Cody & Waite 1980)

with π/2 split into P₁ and P₂ of 31 and 32 significant bits, so that n P₁ and n P₂ are exact
for |n| < 2²⁰ (|x| < 1.6e6 rad), and P₃ the rest; then sin r and cos r by their Taylor series to
r¹⁷ and r¹⁸ (the first omitted terms are below 1e-19 on |r| ≤ π/4), and the quadrant n mod 4
picks ±sin r or ±cos r.  Within 2 ulp of the C library's values for |x| ≤ 1e7, and bit for bit
equal to them for about two thirds of arguments (`tests/test_trig.py`); ±∞ and NaN give NaN.
The derivative is d(cos, sin) = (−sin x, cos x) dx, with these values (custom JVP).  The series
is its own `jax.jit`, so that a program traces and lowers it once per argument shape and calls
it (XLA inlines the calls): a control period calls `cos_sin` ten times, and written out at each
call the series was a third of the float64 sweep's lowered program (4098 lines of StableHLO, 3242
with it called; `python benchmarks/cold_compile.py c7eea98`: a fresh process's compile 2.09 s
against 2.25 s, medians of 8, benchmarks/RESULTS.md).

In float32 (the speed mode) it is `jnp.cos` and `jnp.sin`, unchanged.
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
    return cos, sin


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
