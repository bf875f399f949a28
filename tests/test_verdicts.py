"""The verdict words (`studies.verdicts`), each rule on hand-made inputs."""

import numpy as np
import pytest

from wmrjax.studies import verdicts as V


@pytest.mark.parametrize(
    "pis, active, word",
    [
        ([2.0, 3.0, 1.5], None, V.HELPS),
        ([0.5, 3.0, 1.5], None, V.HELPS),  # every seed positive, the median ≥ 1 point
        ([0.2, 0.9, 0.5], None, V.NO_CHANGE),  # every seed positive, the median under a point
        ([-2.0, 3.0, 1.5], None, V.NO_CHANGE),  # the seeds disagree
        ([-2.0, -3.0, -1.5], None, V.WORSENS),
        ([-0.2, -0.5, -0.4], None, V.NO_CHANGE),
        ([2.0, None, 1.5], None, V.DIVERGED),
        ([2.0, float("nan")], None, V.DIVERGED),
        ([5.0, 6.0], [False, False], V.INACTIVE),  # the gains did not move: no adaptation
        ([5.0, 6.0], [False, True], V.HELPS),  # one seed's gains moved
        ([7.0], None, V.HELPS),  # one run (a model-based source)
        ([1.0], None, V.HELPS),  # at the threshold
        ([-1.0], None, V.WORSENS),
    ],
)
def test_each_rule(pis, active, word):
    assert V.verdict(pis, active) == word


def test_moved_is_relative_to_each_gain():
    assert not V.moved([1.0, 120.0, 3.0], [1.009, 121.0, 2.98])
    assert V.moved([1.0, 120.0, 3.0], [1.011, 120.0, 3.0])
    assert V.moved([1.0, 120.0, 3.0], [1.0, 118.0, 3.0])


def test_equivalent_when_the_final_gains_held_fixed_do_as_well_as_the_worst_seed():
    assert V.equivalent([1.0e-3, 1.2e-3], [1.1e-3, 1.25e-3, 1.205e-3])  # median within 1 %
    assert not V.equivalent([1.0e-3, 1.2e-3], [1.3e-3, 1.3e-3])
    assert V.equivalent([1.0e-3], [0.9e-3])  # better held fixed than adapting


def test_effect_and_rank():
    assert V.effect([1.0, 3.0, 2.0]) == "2.0 % (1.0 … 3.0)"
    assert V.effect([1.0, None]) == "1.0 % (1.0 … 1.0; 1 of 2 diverged)"
    assert V.effect([4.25]) == "4.2 %"
    assert V.effect([None]) == "diverged"
    assert V.rank([1.0, 3.0, 2.0]) == 2.0
    assert V.rank([1.0, None]) == -np.inf


def test_chaos_is_the_pi_shift_of_the_nudged_twin():
    """PI = 100 (f − a)/f, so the twin's shift is 100 |a − b| / f points."""
    c = V.chaos(2.0e-3, dict(mse=1.0e-3, mse_nudged=1.08e-3, finite=True))
    assert c["chaos"] == pytest.approx(4.0) and not c["chaotic"]
    c = V.chaos(2.0e-3, dict(mse=1.0e-3, mse_nudged=1.2e-3, finite=True))
    assert c["chaos"] == pytest.approx(10.0) and c["chaotic"]
    assert V.chaos(2.0e-3, dict(mse=1.0e-3, mse_nudged=float("inf"), finite=True))["chaotic"]
    assert V.chaos(2.0e-3, dict(mse=1.0e-3, mse_nudged=None)) == dict(chaos=None, chaotic=False)
    assert not V.chaos(2.0e-3, dict(mse=float("nan"), mse_nudged=1.0, finite=False))["chaotic"]


def test_chaotic_seeds_never_decide_a_verdict():
    assert V.verdict([5.0, -40.0, 6.0], None, [False, True, False]) == V.HELPS
    assert V.verdict([5.0, -40.0], None, [True, True]) == V.CHAOTIC
    assert V.verdict([5.0, 6.0, 7.0, 8.0, 9.0], None, [True, True, True, False, False]) == (
        V.CHAOTIC
    )  # most seeds chaotic: the cell is, whatever the others say
    assert V.verdict([5.0, -40.0], [False, True], [False, True]) == V.INACTIVE
    assert V.effect([5.0, -40.0, 6.0], [False, True, False]) == (
        "5.5 % (5.0 … 6.0; 1 of 3 chaotic, left out)"
    )
