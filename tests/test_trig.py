"""`trig.cos_sin` against the C library (numpy's cos and sin): its stated accuracy, its
derivative, its non-finite inputs, and float32 left to XLA."""

import re
from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrjax.trig import LIMIT, P1, P2, P3, cos_sin

f = jax.jit(cos_sin)


def ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


@pytest.mark.parametrize("limit", [1.0, 10.0, 1e3, 1.6e6, LIMIT])
def test_within_two_ulp_of_the_c_library(limit):
    x = np.random.default_rng(0).uniform(-limit, limit, 200_000)
    c, s = map(np.asarray, f(jnp.asarray(x)))
    assert ulps(c, np.cos(x)).max() <= 2 and ulps(s, np.sin(x)).max() <= 2
    # and most arguments give the library's bits exactly (the docstring's "two thirds")
    assert np.mean((c == np.cos(x)) & (s == np.sin(x))) > 0.6


def test_the_split_of_pi_over_2():
    # P1 and P2 carry at most 33 significant bits (20 trailing zeros of the 52 stored), so
    # n P1 and n P2 are exact for |n| < 2^20: checked in exact rational arithmetic too
    for p in (P1, P2):
        mantissa = int(float.hex(p).split(".")[1].split("p")[0], 16)
        assert mantissa % 2**20 == 0
        ns = [2**20 - 1, -(2**20 - 1), *np.random.default_rng(1).integers(-(2**20), 2**20, 2000)]
        assert all(Fraction(int(n) * p) == int(n) * Fraction(p) for n in ns)
    assert abs((P1 + P2 + P3) - np.pi / 2) < 1e-16


def test_near_multiples_of_a_quarter_turn():
    # where x mod π/2 is small the value is tiny: its absolute error stays at the split's
    k = np.arange(1, 200_000, 7.0)
    x = k * (np.pi / 2)
    x = np.concatenate([x, np.nextafter(x, 0), np.nextafter(x, np.inf)])
    c, s = map(np.asarray, f(jnp.asarray(x)))
    assert np.abs(c - np.cos(x)).max() < 1e-15 and np.abs(s - np.sin(x)).max() < 1e-15
    big = np.abs(np.cos(x)) > 0.5
    assert ulps(c[big], np.cos(x)[big]).max() <= 2 and ulps(s[~big], np.sin(x)[~big]).max() <= 2


def test_the_derivative_is_minus_sin_and_cos_of_the_same_values():
    @jax.jit
    def derivatives(x):
        c, s = cos_sin(x)
        d = [jax.vmap(jax.grad(lambda x, i=i: cos_sin(x)[i]))(x) for i in (0, 1)]
        d2s = jax.vmap(jax.grad(jax.grad(lambda x: cos_sin(x)[1])))(x)  # tuning's second order
        return c, s, *d, d2s

    c, s, dc, ds, d2s = derivatives(jnp.linspace(-20.0, 20.0, 101))
    # to the last bits: XLA may contract a multiply-add into an FMA in one kernel, not another
    np.testing.assert_allclose(dc, -s, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ds, c, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d2s, -s, rtol=0, atol=1e-15)


def test_beyond_the_exact_reduction_the_value_is_nan_not_a_wrong_number():
    # the series alone gave |cos| > 1 at 1e18 and was off by 1.3e-10 at 1e17
    below = np.nextafter(LIMIT, 0)
    x = np.array([below, -below, LIMIT, -LIMIT, 1e7, 1e17, 1e18, 1e300, 1.7e308, 0.5])
    c, s = map(np.asarray, f(jnp.asarray(x)))
    assert ulps(c[:2], np.cos(x[:2])).max() <= 2 and ulps(s[:2], np.sin(x[:2])).max() <= 2
    assert np.isnan(c[2:-1]).all() and np.isnan(s[2:-1]).all()
    assert c[-1] == f(jnp.asarray([0.5]))[0][0]  # a near element beside them keeps its bits


def test_non_finite_arguments_give_nan_and_zero_gives_the_identity():
    c, s = map(np.asarray, f(jnp.asarray([np.inf, -np.inf, np.nan, 0.0])))
    assert np.isnan(c[:3]).all() and np.isnan(s[:3]).all()
    assert c[3] == 1.0 and s[3] == 0.0


def test_float32_is_xla_s_own():
    x = jnp.linspace(-50, 50, 1001, dtype=jnp.float32)
    c, s = f(x)
    assert c.dtype == jnp.float32
    assert np.array_equal(c, jnp.cos(x)) and np.array_equal(s, jnp.sin(x))


def test_the_series_is_lowered_once_per_shape_and_called():
    # ten calls on two shapes lower the series twice (`_series`, `_series_1`) and call it
    # ten times, and each call gives what a call alone gives
    rng = np.random.default_rng(2)
    vs = [jnp.asarray(rng.uniform(-10, 10, 7 if i % 2 else 9)) for i in range(10)]
    many = jax.jit(lambda *vs: [cos_sin(v) for v in vs])
    text = many.lower(*vs).as_text()
    assert len(re.findall(r"func\.func private @_series\w*\(", text)) == 2
    assert text.count("call @_series") == 10
    for (c, s), v in zip(many(*vs), vs):
        c1, s1 = f(v)
        assert np.array_equal(c, c1) and np.array_equal(s, s1)
