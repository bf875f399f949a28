"""`wmrjax transfer`: the conditions change what they name, and each cell's PI, verdict and
fixed-gain twin are what they say, recomputed here from plain runs."""

import dataclasses
import math

import numpy as np
import pytest
from helpers import cfg

from wmrjax.metrics import PI
from wmrjax.studies import transfer as TR
from wmrjax.studies import verdicts as V
from wmrjax.studies.run import simulate


def test_each_condition_changes_what_it_names():
    base = cfg("table1")
    by = {c.name: c.apply(base) for c in TR.conditions(base)}
    assert by["as tuned"] == base
    assert by["circle"].reference.kind == "circle"
    assert by["mass and inertia × 1.5"].robot.mass == pytest.approx(21.0)
    assert by["payload × 1.5 at T/2"].change.at == base.sim.duration / 2
    assert by["payload × 1.5 at T/2"].change.mass_scale == 1.5
    weak = by["right wheel's limit 1 → 0.01 N m at T/2"]
    assert weak.robot.torque_limit == 1.0 and weak.change.wheel_torque_scale == (0.01, 1.0)
    assert by["torque limit 3 N m"].robot.torque_limit == 3.0
    pio = cfg("table1_pioneer3dx")
    names = [c.name for c in TR.conditions(pio)]
    assert "loop gains × 0.5 at T/2" not in names  # the identified model has no loop gains
    lim = {c.name: c.apply(pio) for c in TR.conditions(pio)}["torque limit 1 N m"]
    r = pio.robot
    np.testing.assert_allclose(
        lim.platform.wheel_accel,
        (2 / (r.mass * r.wheel_radius), 2 * r.half_axle / (r.inertia * r.wheel_radius)),
    )


@pytest.fixture(scope="module")
def small():
    c = cfg("table1", "sim.duration=6.0", "network.warmup=200")
    res = TR.transfer(c, scales=(1.0, 1000.0), seeds=(0, 1), gains=(11.25, 106.9, 49.17),
                      names=("as tuned", "torque limit 3 N m"))  # fmt: skip
    return c, res


def test_each_cell_is_pi_against_the_transferred_gains_held_fixed(small):
    c, res = small
    K = tuple(res["tuned_gains"]["gains"])
    cond = res["conditions"][1]
    held = dataclasses.replace(
        c, adaptation=dataclasses.replace(c.adaptation, enabled=False),
        controller=dataclasses.replace(c.controller, gains=K),
        robot=dataclasses.replace(c.robot, torque_limit=3.0),
    )  # fmt: skip
    mse_f = simulate(held)["metrics"]["mse"]
    assert cond["fixed"]["mse"] == pytest.approx(mse_f, rel=1e-12)
    assert cond["fixed"]["limits"]["torque_limit"] == 3.0
    for r in cond["rows"]:
        for p in r["per_seed"]:
            if p["finite"]:
                assert p["PI"] == pytest.approx(PI(mse_f, p["mse"]), rel=1e-12)
        assert r["verdict"] == V.verdict([p["PI"] for p in r["per_seed"]],
                                         [p["moved"] for p in r["per_seed"]])  # fmt: skip


def test_final_gains_held_fixed_are_rerun_from_t0(small):
    c, res = small
    r = next(r for r in res["conditions"][0]["rows"] if r["source"] == "exact"
             and r["eta_scale"] == 1000.0)  # fmt: skip
    p = r["per_seed"][0]
    held = dataclasses.replace(
        c, adaptation=dataclasses.replace(c.adaptation, enabled=False),
        controller=dataclasses.replace(c.controller, gains=tuple(p["final_gains"])),
    )  # fmt: skip
    assert p["fixed_final_mse"] == pytest.approx(simulate(held)["metrics"]["mse"], rel=1e-9)


def test_at_the_papers_eta_from_the_tuned_gains_adaptation_is_inactive(small):
    _, res = small
    rows = [r for r in res["conditions"][0]["rows"] if r["eta_scale"] == 1.0]
    assert rows and all(r["verdict"] == V.INACTIVE for r in rows)


def test_the_answer_names_only_conditions_where_a_source_without_an_oracle_helps(small):
    _, res = small
    wins = [
        c["name"] for c in res["conditions"]
        for r in TR.best(c["rows"]).values()
        if r["source"] != "exact" and r["verdict"] == V.HELPS and not r["equivalent"]
    ]  # fmt: skip
    assert res["answer"].startswith(
        f"Adaptation beats the tuned fixed gains in {len(wins)} of 2 conditions"
    )
    for name in wins:
        assert name in res["answer"]
    assert math.isinf(res["torque_limit"])
    assert "unlimited" in TR.markdown(res).split("\n")[0]
