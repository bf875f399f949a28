"""Eq. 63–67 and the Welch PSD."""

import numpy as np
from scipy.signal import welch as scipy_welch

from wmrjax import metrics


def test_welch_matches_scipy():
    rng = np.random.default_rng(1)
    t = np.arange(1000) * 0.1
    x = np.sin(2 * np.pi * 0.7 * t) + 0.3 * rng.normal(size=t.size) + 0.5
    f, P = metrics.welch(x, fs=10.0, nperseg=256)
    f2, P2 = scipy_welch(x, fs=10.0, nperseg=256)
    np.testing.assert_allclose(f, f2)
    np.testing.assert_allclose(P, P2, rtol=1e-10)
    assert abs(f[np.argmax(P)] - 0.7) < 10.0 / 256


def test_summary_and_PI_by_hand():
    s = np.zeros((4, 5))
    s[:, 0] = [0.0, 1.0, 2.0, 3.0]
    s[:, 3] = [0.5, -0.5, 1.0, 0.0]
    q_r = np.zeros((4, 3))
    q_r[:, 0] = [0.0, 1.0, 2.0, 3.0]
    q_r[:, 1] = [0.3, 0.0, -0.4, 0.0]
    log = dict(
        s=s, q_r=q_r, v_c=np.array([[1.0, -2.0], [-1.0, 0.5], [0, 0], [2, 1]]), K=np.ones((4, 3))
    )
    m = metrics.summary(log)
    np.testing.assert_allclose(m["mse"], (0.09 + 0.16) / 4)
    np.testing.assert_allclose(m["max_error"], 0.4)
    np.testing.assert_allclose([m["smc_u"], m["smc_w"], m["smc_u_measured"]], [4.0, 3.5, 2.0])
    # Table 1 of the paper: PI of MSE 59.18 %, of SMC_u 8.64 %, of SMC_ω −6.28 %
    np.testing.assert_allclose(metrics.PI(0.1335, 0.0545), 59.18, atol=0.01)
    np.testing.assert_allclose(metrics.PI(465.034, 424.847), 8.64, atol=0.01)
    np.testing.assert_allclose(metrics.PI(1872.5, 1990.1), -6.28, atol=0.01)


def test_limit_use_counts_the_commands_beyond_the_limits_and_the_torques_at_theirs():
    log = dict(
        v_c=np.array([[0.5, 1.0], [-1.5, 0.2], [1.0, -6.0], [0.1, 0.0]]),
        tau=np.array([[[1.0, -2.0]], [[2.0, 0.5]], [[0.0, 0.0]], [[-1.0, 1.0]]]),
    )
    u = metrics.limit_use(log, 1.2, 5.0, 2.0)
    assert (u["peak_u_c"], u["peak_w_c"], u["u_max"], u["w_max"]) == (1.5, 6.0, 1.2, 5.0)
    assert (u["share_u_over"], u["share_w_over"]) == (0.25, 0.25)
    assert (u["peak_torque"], u["torque_limit"], u["share_at_torque_limit"]) == (2.0, 2.0, 0.5)
    none = metrics.limit_use(dict(log, tau=np.zeros((4, 1, 2))), np.inf, np.inf, np.inf)
    assert (none["u_max"], none["share_u_over"], none["share_w_over"]) == (None, 0.0, 0.0)
    assert none["peak_torque"] is None and none["share_at_torque_limit"] is None
