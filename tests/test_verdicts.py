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


def test_shifted_is_the_relative_move_of_the_twin():
    assert not V.shifted(1.0, 1.04) and V.shifted(1.0, 1.06) and V.shifted(2.0, float("inf"))
    assert not V.shifted(float("nan"), 1.0) and not V.shifted(1.0, None)


def test_a_family_holds_in_every_run_none_or_some():
    assert V.family([True, True])["word"] == V.HOLDS
    assert V.family([False, False])["word"] == V.FAILS
    f = V.family([True, False, True])
    assert (f["word"], f["k"], f["n"], f["chaotic"]) == (V.MIXED, 2, 3, 0)
    f = V.family([True, False, True], [False, True, False])  # the chaotic run decides nothing
    assert (f["word"], f["k"], f["n"], f["chaotic"]) == (V.HOLDS, 2, 2, 1)
    assert V.family([True, False, True], [True, True, False])["word"] == V.CHAOTIC


def test_a_family_of_pis_holds_by_the_one_threshold():
    assert V.family_of_pis([2.0, 3.0, 1.5])["word"] == V.HOLDS
    assert V.family_of_pis([0.2, 0.5, 0.3])["word"] == V.FAILS  # positive, under a point
    f = V.family_of_pis([0.2, 0.5, 0.3])
    assert (f["k"], f["n"], f["effect_word"]) == (3, 3, V.NO_CHANGE)
    assert V.family_of_pis([-2.0, 3.0, 1.5])["word"] == V.MIXED  # the seeds disagree in sign
    assert V.family_of_pis([5.0, 6.0], [False, False])["word"] == V.FAILS  # inactive
    assert V.family_of_pis([5.0, -40.0, 6.0], None, [False, True, False])["word"] == V.HOLDS


AXES = ("platform", "Jacobian source", "η")


def _fams(**words):  # {"a/b/c": [ok per run]} -> {("a", "b", "c"): family}
    return {tuple(k.split("/")): V.family(v) for k, v in words.items()}


def test_a_claim_over_its_families():
    fam = {("P", "NN", "1"): V.family([True] * 5), ("P", "nominal", "1"): V.family([True])}
    assert V.claim(fam, AXES)["verdict"] == V.HOLDS
    fam = {("P", "NN", "1"): V.family([False] * 5), ("Q", "NN", "1"): V.family([False])}
    r = V.claim(fam, AXES)
    assert (r["verdict"], r["k"], r["n"], r["holds"]) == (V.FAILS, 0, 2, False)


def test_depends_on_x_only_where_one_value_holds_and_another_does_not():
    inc, cmd = ("P", "NN J, increments", "1"), ("P", "NN J, command → pose", "1")
    r = V.claim({inc: V.family([True] * 5), cmd: V.family([False] * 5)}, AXES)
    assert r["verdict"] == "depends on Jacobian source"
    assert r["depends"] == {"Jacobian source": dict(holds=inc[1], fails=cmd[1])}
    # increments 4 of 5, command 0 of 5: it holds under neither, so no reading decides it
    r = V.claim({inc: V.family([True] * 4 + [False]), cmd: V.family([False] * 5)}, AXES)
    assert r["verdict"] == V.MIXED and not r["depends"]
    # two families that differ in two axes do not make a dependence on either
    r = V.claim({inc: V.family([True] * 5), ("Q", cmd[1], "1"): V.family([False] * 5)}, AXES)
    assert r["verdict"] == V.MIXED


def test_the_claims_labelled_wrong_before_fail_under_both_readings():
    """Fig. 19's old count (holds in 2 of 44, never in a whole family) and the 59 % size
    claim's (1 of 22): no family holds, so neither depends on the network's reading."""
    fig19 = {(p, s, e): V.family([False] * 5)
             for p in ("P", "Q") for s in ("inc", "cmd") for e in ("1", "100")}  # fmt: skip
    fig19[("P", "inc", "1")] = fig19[("Q", "inc", "1")] = V.family([True] + [False] * 4)
    assert V.claim(fig19, AXES)["verdict"] == V.MIXED
    size = {("P", s, "1"): V.family([False] * 5) for s in ("inc", "cmd")}
    size[("Q", "cmd", "1")] = V.family([True] + [False] * 4)
    size[("Q", "inc", "1")] = V.family([False] * 5)
    r = V.claim(size, AXES)
    assert r["verdict"] == V.MIXED and r["k"] == 0


def test_chaotic_families_decide_no_claim():
    chaotic = V.family([True, False], [True, True])
    r = V.claim({("P", "NN", "1"): V.family([True] * 3), ("P", "nominal", "1"): chaotic}, AXES)
    assert (r["verdict"], r["k"], r["n"]) == (V.HOLDS, 1, 1)
    assert V.claim({("P", "NN", "1"): chaotic}, AXES)["verdict"] == V.CHAOTIC
