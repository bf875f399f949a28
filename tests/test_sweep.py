"""Sweeps: equal to single runs, on 4 devices, resumable, divergence, one compilation, bad input."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest
from helpers import CONFIGS, ROOT, problem, run_metrics, tables_agree

from wmrjax import ConfigError, to_problem
from wmrjax.cli import main
from wmrjax.studies import sweep
from wmrjax.studies.study import source_of

BASE_SETS = {"sim": {"duration": 4.0}, "network": {"warmup": 300}}


def write_base(tmp_path):
    text = (CONFIGS / "table1.toml").read_text()
    text = text.replace("duration = 60.0", "duration = 4.0").replace(
        "warmup = 10000", "warmup = 300"
    )
    (tmp_path / "base.toml").write_text(text)
    (tmp_path / "circle.toml").write_text((CONFIGS / "circle.toml").read_text())
    return tmp_path / "base.toml"


def write_sweep(tmp_path, body, name="sweep.toml", header=None):
    write_base(tmp_path)
    header = header or '[sweep]\nbase = "base.toml"\nmode = "grid"\nchunk = 4\n'
    p = tmp_path / name
    p.write_text(header + textwrap.dedent(body))
    return p


GRID = """
[[axis]]
key = "adaptation.eta"
values = [0.9, 90.0, 900.0]

[[axis]]
key = "adaptation.gamma[1]"
values = [5.0, 20.0]

[[axis]]
key = "robot.mass"
values = [0.8, 1.2]
relative = true
"""


@pytest.mark.slow
def test_grid_equals_members_run_one_by_one(tmp_path):
    sw = sweep.load_sweep(write_sweep(tmp_path, GRID))
    table = sweep.run_sweep(sw, tmp_path / "out", quiet=True)
    assert len(table["member"]) == 12 and np.all(table["status"] == "ok")
    for i in [0, 5, 11]:
        eta, g1, mass = (
            table[k][i] for k in ("adaptation.eta", "adaptation.gamma[1]", "robot.mass")
        )
        pb = problem(
            "table1",
            "sim.duration=4.0",
            "network.warmup=300",
            f"adaptation.eta=[{eta}, {eta}, {eta}]",
            f"adaptation.gamma=[1.0, {g1}, 1.0]",
            f"robot.mass={mass}",
        )
        m = run_metrics(pb)
        np.testing.assert_allclose(table["mse"][i], float(m.metrics.mse), rtol=1e-10)
        np.testing.assert_allclose(table["final_K_theta"][i], float(m.final.K[2]), rtol=1e-10)
    assert len(set(np.round(table["mse"], 12))) == 12
    assert set(table["robot.mass"]) == {0.8 * 14.0, 1.2 * 14.0}  # relative axes show the value
    csv = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(csv) == 13 and csv[0].startswith("member,adaptation.eta,adaptation.gamma[1]")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["best"][0]["mse"] == pytest.approx(np.min(table["mse"]))


def test_interrupted_sweep_resumes_to_the_same_table(tmp_path):
    sw = sweep.load_sweep(write_sweep(tmp_path, GRID))
    assert sweep.run_sweep(sw, tmp_path / "a", quiet=True, stop_after=1) is None
    assert sorted(os.listdir(tmp_path / "a" / "chunks")) == ["chunk_00000.npz"]
    resumed = sweep.run_sweep(sw, tmp_path / "a", quiet=True)
    whole = sweep.run_sweep(sw, tmp_path / "b", quiet=True)
    for k in whole:
        if k != "seconds":
            np.testing.assert_array_equal(resumed[k], whole[k])


def test_a_diverging_member_is_flagged_and_spares_the_others(tmp_path):
    header = '[sweep]\nbase = "base.toml"\nmode = "zip"\nchunk = 4\n'
    body = """
    [[axis]]
    key = "robot.mass"
    values = [14.0, {bad}, 10.0, 18.0]

    [[axis]]
    key = "adaptation.eta"
    values = [0.9, 0.9, 9.0, 90.0]
    """
    bad = sweep.run_sweep(
        sweep.load_sweep(write_sweep(tmp_path, body.format(bad=1e-4), "a.toml", header)),
        tmp_path / "a",
        quiet=True,
    )
    good = sweep.run_sweep(
        sweep.load_sweep(write_sweep(tmp_path, body.format(bad=12.0), "b.toml", header)),
        tmp_path / "b",
        quiet=True,
    )
    assert bad["status"][1].startswith("diverged") and np.isnan(bad["mse"][1])
    assert list(bad["status"][[0, 2, 3]]) == ["ok"] * 3
    for k in ("mse", "smc_w", "final_K_y"):
        np.testing.assert_array_equal(bad[k][[0, 2, 3]], good[k][[0, 2, 3]])


def test_error_bound_flags_a_member(tmp_path):
    header = '[sweep]\nbase = "base.toml"\nmode = "grid"\nchunk = 2\nerror_bound = 0.4\n'
    body = '[[axis]]\nkey = "sim.initial_pose"\nvalues = [[0.0, -0.3, 0.0], [0.0, -0.5, 0.0]]\n'
    t = sweep.run_sweep(
        sweep.load_sweep(write_sweep(tmp_path, body, header=header)), tmp_path / "o", quiet=True
    )
    assert list(t["status"]) == ["ok", "diverged: error above bound"]


def test_changing_values_does_not_recompile(tmp_path):
    a = sweep.load_sweep(write_sweep(tmp_path, GRID, "a.toml"))
    sweep.run_sweep(a, tmp_path / "a", quiet=True)
    before = sweep.TRACES["count"]
    b = sweep.load_sweep(
        write_sweep(
            tmp_path, GRID.replace("900.0", "5.0").replace("5.0, 20.0", "2.0, 40.0"), "b.toml"
        )
    )
    tb = sweep.run_sweep(b, tmp_path / "b", quiet=True)
    assert sweep.TRACES["count"] == before
    assert 5.0 in set(tb["adaptation.eta"])


@pytest.mark.slow
def test_reference_axis_runs_other_paths(tmp_path):
    body = '[[axis]]\nkey = "reference"\nvalues = ["base.toml", "circle.toml"]\n'
    t = sweep.run_sweep(sweep.load_sweep(write_sweep(tmp_path, body)), tmp_path / "o", quiet=True)
    pb = problem(
        "table1",
        "sim.duration=4.0",
        "network.warmup=300",
        "reference.kind=circle",
        "reference.speed=0.3",
        "reference.radius=1.5",
    )
    np.testing.assert_allclose(t["mse"][1], float(run_metrics(pb).metrics.mse), rtol=1e-10)


@pytest.mark.slow
def test_sharded_over_four_cpu_devices_equals_one_device(tmp_path):
    path = write_sweep(tmp_path, GRID)
    one = sweep.run_sweep(sweep.load_sweep(path), tmp_path / "one", quiet=True)
    code = (
        "import jax, wmrjax, sys; wmrjax.setup(cpu_tuning=True); "
        "from wmrjax.studies import sweep; assert jax.device_count() == 4; "
        f"sweep.run_sweep(sweep.load_sweep({str(path)!r}), {str(tmp_path / 'four')!r}, "
        "quiet=True)"
    )
    env = dict(
        os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT
    )
    assert p.returncode == 0, p.stderr[-2000:]
    four = dict(np.load(tmp_path / "four" / "results.npz"))
    tables_agree(four, one, sweep.RESUME_RTOL)  # every metric, to the tolerance resumes state
    assert json.loads((tmp_path / "four" / "summary.json").read_text())["devices"] == 4


@pytest.mark.parametrize(
    "body,message",
    [
        (
            '[[axis]]\nkey = "adaptation.etta"\nvalues = [1.0]\n',
            "unknown sweep axis 'adaptation.etta'",
        ),
        ('[[axis]]\nkey = "sim.duration"\nvalues = [1.0, 2.0]\n', "changes array shapes"),
        ('[[axis]]\nkey = "network.hidden"\nvalues = [8, 16]\n', "changes array shapes"),
        ('[[axis]]\nkey = "adaptation.eta"\nvalues = []\n', "expected a non-empty list"),
        (
            '[[axis]]\nkey = "robot.mass"\nvalues = [1.0, -2.0]\n',
            "(robot.mass): expected a positive",
        ),
        ('[[axis]]\nkey = "adaptation.gamma[3]"\nvalues = [1.0]\n', "has no element 3"),
    ],
)
def test_bad_sweep_configs(tmp_path, capsys, body, message):
    path = write_sweep(tmp_path, body)
    with pytest.raises(ConfigError) as e:
        sweep.load_sweep(path)
    assert message in str(e.value) and str(path) in str(e.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_mismatched_zip_lengths(tmp_path):
    header = '[sweep]\nbase = "base.toml"\nmode = "zip"\n'
    body = (
        '[[axis]]\nkey = "robot.mass"\nvalues = [1.0, 2.0]\n\n'
        '[[axis]]\nkey = "robot.inertia"\nvalues = [1.0]\n'
    )
    with pytest.raises(ConfigError, match="zip mode needs axes of equal length"):
        sweep.load_sweep(write_sweep(tmp_path, body, header=header))


def test_a_different_sweep_in_a_used_folder_is_refused(tmp_path):
    a = sweep.load_sweep(write_sweep(tmp_path, GRID, "a.toml"))
    sweep.run_sweep(a, tmp_path / "out", quiet=True)
    before = (tmp_path / "out" / "results.npz").read_bytes()
    b = sweep.load_sweep(write_sweep(tmp_path, GRID.replace("0.9, ", "0.5, "), "b.toml"))
    with pytest.raises(ConfigError, match="holds the results of a different sweep"):
        sweep.run_sweep(b, tmp_path / "out", quiet=True)
    assert (tmp_path / "out" / "results.npz").read_bytes() == before


def test_a_sweep_sets_its_base_and_says_which_jacobian_its_members_use(tmp_path):
    """`[sweep] set` and `wmrjax sweep --set` change the base before the axes (a static key
    such as the network's reading too); the digest follows, so a resume under another reading
    is refused, and the report names the source."""
    plain = sweep.load_sweep(write_sweep(tmp_path, GRID))
    header = (
        '[sweep]\nbase = "base.toml"\nmode = "grid"\nchunk = 4\nset = ["network.inputs=command"]\n'
    )
    in_file = sweep.load_sweep(write_sweep(tmp_path, GRID, "c.toml", header))
    on_cli = sweep.load_sweep(tmp_path / "sweep.toml", ["network.inputs=command"])
    assert plain.base.network.inputs == "increment"
    assert in_file.base.network.inputs == on_cli.base.network.inputs == "command"
    assert in_file.digest() == on_cli.digest() != plain.digest()
    table = dict(member=np.arange(1), status=np.array(["ok"]), seconds=1.0, mse=np.ones(1))
    text = sweep.report(sweep.SweepResult(table=table, source="s", workdir=tmp_path,
                                          source_of_J="NN J, command → pose"))  # fmt: skip
    assert "the adaptive law's Jacobian: NN J, command → pose" in text
    labels = {  # each source by its own name, the exact one an oracle
        s: source_of(dataclasses.replace(plain.base, adaptation=dataclasses.replace(
            plain.base.adaptation, jacobian=s)))
        for s in ("nn", "nominal", "analytic", "exact")
    }  # fmt: skip
    assert labels == {"nn": "NN J, increments", "nominal": "nominal J",
                      "analytic": "analytic J", "exact": "exact J (an oracle)"}  # fmt: skip
    assert source_of(in_file.base) == "NN J, command → pose"
    with pytest.raises(ConfigError, match="network.nope"):
        sweep.load_sweep(tmp_path / "sweep.toml", ["network.nope=1"])


def test_random_latin_hypercube(tmp_path):
    header = (
        '[sweep]\nbase = "base.toml"\nmode = "random"\nsamples = 8\nmethod = "lhs"\n'
        "seed = 3\nchunk = 4\n"  # the chunk of the other sweeps of η and mass: one program
    )
    body = (
        '[[axis]]\nkey = "robot.mass"\nrange = [0.7, 1.3]\nrelative = true\n\n'
        '[[axis]]\nkey = "adaptation.eta[1]"\nrange = [0.0, 9.0]\n'
    )
    sw = sweep.load_sweep(write_sweep(tmp_path, body, header=header))
    v = sweep.members(sw)
    # one member in each eighth of every range
    assert sorted(np.floor((v["robot.mass"] - 0.7) / 0.6 * 8).astype(int)) == list(range(8))
    assert sorted(np.floor(v["adaptation.eta[1]"] / 9.0 * 8).astype(int)) == list(range(8))
    t = sweep.run_sweep(sw, tmp_path / "o", quiet=True)
    pb = problem(
        "table1",
        "sim.duration=4.0",
        "network.warmup=300",
        f"robot.mass={v['robot.mass'][2] * 14.0}",
        f"adaptation.eta=[0.9, {v['adaptation.eta[1]'][2]}, 0.9]",
    )
    np.testing.assert_allclose(t["mse"][2], float(run_metrics(pb).metrics.mse), rtol=1e-10)


def test_an_eta_axis_with_zero_gives_each_member_its_fixed_gain_pi(tmp_path):
    """η = 0 is the fixed-gain run of the same member, so PI_<metric> of a member is Eq. 67
    against it; checked against two single runs."""
    body = (
        '[[axis]]\nkey = "robot.mass"\nvalues = [12.0, 16.0]\n\n'
        '[[axis]]\nkey = "adaptation.eta"\nvalues = [0.0, 90.0]\n'
    )
    t = sweep.run_sweep(sweep.load_sweep(write_sweep(tmp_path, body)), tmp_path / "o", quiet=True)
    sets = ("sim.duration=4.0", "network.warmup=300", "robot.mass=16.0")
    fixed = run_metrics(problem("table1", *sets, "adaptation.enabled=false")).metrics
    adaptive = run_metrics(problem("table1", *sets, "adaptation.eta=[90.0, 90.0, 90.0]")).metrics
    i = int(np.flatnonzero((t["robot.mass"] == 16.0) & (t["adaptation.eta"] == 90.0))[0])
    for k in ("mse", "smc_u", "smc_w"):
        f, a = float(getattr(fixed, k)), float(getattr(adaptive, k))
        np.testing.assert_allclose(t[f"PI_{k}"][i], (f - a) / f * 100, rtol=1e-9)
    assert np.all(t["PI_mse"][t["adaptation.eta"] == 0.0] == 0.0)
    assert "PI against the same member with η = 0" in sweep.report(
        sweep.SweepResult(table=t, source="s", workdir=tmp_path)
    )


def test_the_pi_table_gives_the_median_and_range_over_seeds():
    from wmrjax.studies.sweep.tables import pi_table

    nan = float("nan")
    pis = [0.0] * 3 + [1.0, 5.0, 2.0] + [nan, nan, nan] + [nan, 4.0, 3.0]
    table = {
        "reference.speed": [0.1] * 6 + [0.2] * 6,
        "adaptation.eta": ([0.0] * 3 + [0.9] * 3) * 2,
        "network.seed": [0.0, 1.0, 2.0] * 4,
        "status": ["ok"] * 6 + ["ok"] * 3 + ["diverged: non-finite state", "ok", "ok"],
        "PI_mse": pis,
        "PI_mse_transient": pis,
        "PI_mse_steady": pis,
        "PI_smc_u": pis,
        "PI_smc_w": [0.0] * 3 + [nan] * 9,  # speed 0.1: its members ran, so their twins did not
    }
    rows = [r for r in pi_table(table).splitlines() if r.startswith("| 0.")]
    assert len(rows) == 2  # the adaptive members only, one row per setting across the seeds
    assert rows[0] == "| 0.1 | 0.9 | " + "2.0 % (1.0 … 5.0) | " * 4 + "fixed-gain twin diverged |"
    assert rows[1] == (
        "| 0.2 | 0.9 | " + "3.5 % (3.0 … 4.0; 1 of 3 not finite) | " * 4 + "diverged, or its twin |"
    )


def test_a_figure_of_a_vector_axis_and_overlapping_axes_are_refused(tmp_path):
    vector = '[[axis]]\nkey = "adaptation.eta"\nvalues = [[0.9, 0.9, 0.9], [9.0, 9.0, 9.0]]\n'
    other = '[[axis]]\nkey = "robot.mass"\nvalues = [10.0, 14.0]\n'
    header = (
        '[sweep]\nbase = "base.toml"\nmode = "grid"\nheatmap = ["adaptation.eta", "robot.mass"]\n'
    )
    with pytest.raises(ConfigError, match="is a vector axis, one column per element"):
        sweep.load_sweep(write_sweep(tmp_path, vector + other, header=header))
    part = '[[axis]]\nkey = "adaptation.eta[1]"\nvalues = [1.0, 2.0]\n'
    with pytest.raises(ConfigError, match=r"adaptation.eta\[1\] overlaps"):
        sweep.load_sweep(write_sweep(tmp_path, vector + part))


VARIANTS = (  # GRID's axes and chunk, so its one compiled program; η = 0 for the PI
    GRID.replace("[0.9, 90.0, 900.0]", "[0.0, 90.0]").replace("[0.8, 1.2]", "[1.0]")
    + """
[[variant]]
name = "slow"

[[variant]]
name = "fast, 2"
set = ["reference.speed=0.45"]
"""
)


def test_variants_run_the_whole_sweep_each_and_compare_side_by_side(tmp_path, capsys):
    """Each [[variant]] is the sweep with its `set`, in its own folder, equal to the sweep
    run with that --set; comparison.md puts each setting's variants in adjacent rows, with
    whether they agree; a rerun resumes; every folder is checked before anything runs."""
    path = write_sweep(tmp_path, VARIANTS)  # the axes' leaves and chunk of GRID: one program
    sw = sweep.load_sweep(path)
    assert [n for n, _ in sw.variants] == ["slow", "fast, 2"]
    assert sweep.variants.differing(sw) == ["reference.speed"]
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    said = capsys.readouterr().out
    plain = sweep.run_sweep(sweep.load_sweep(path), tmp_path / "p", quiet=True)  # no variants
    fast = sweep.load_sweep(path, ["reference.speed=0.45"])
    alone = sweep.run_sweep(dataclasses.replace(fast, variants=()), tmp_path / "f", quiet=True)
    for folder, want in (("slow", plain), ("fast_2", alone)):
        got = dict(np.load(tmp_path / "o" / folder / "results.npz"))
        tables_agree(got, {k: v for k, v in want.items() if k != "seconds"}, rtol=0)
        back = sweep.SweepResult.read(tmp_path / "o" / folder)  # the folder read back
        tables_agree({k: v for k, v in back.table.items() if k != "seconds"}, got, rtol=0)
        best = [ln for ln in sweep.report(back).splitlines() if "best MSE" in ln]
        assert len(best) == 1 and best[0] in said  # what the command printed of it
    text = (tmp_path / "o" / "comparison.md").read_text()
    rows = [r for r in text.splitlines() if r.startswith("| 90 |")]
    assert [r.split(" | ")[3] for r in rows] == ["slow", "fast, 2"] * 2  # side by side
    first = [  # the first setting (γ_y 5): each variant's PI(MSE), one seed
        [float(t["PI_mse"][(t["adaptation.eta"] == 90.0) & (t["adaptation.gamma[1]"] == 5.0)][0])]
        for t in (plain, alone)
    ]
    assert rows[0].endswith(f"| {sweep.variants.agreement(sw)(first)} |")
    assert rows[1].endswith("|  |")  # the verdict once per setting
    assert text.split("\n", 2)[2] in said and "wrote" in said and "fast_2/" in said
    chunk = tmp_path / "o" / "fast_2" / "chunks" / "chunk_00000.npz"
    stamp = chunk.stat().st_mtime_ns
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert text.split("\n", 2)[2] in capsys.readouterr().out  # resumed: the same table
    assert (
        chunk.stat().st_mtime_ns == stamp and (tmp_path / "o" / "comparison.md").read_text() == text
    )
    (tmp_path / "o" / "x.txt").write_text("mine")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "holds 'x.txt', which this sweep's variants do not write" in capsys.readouterr().err
    (tmp_path / "o" / "x.txt").unlink()
    (tmp_path / "q").mkdir()  # a variant's folder holding another sweep: refused before any runs
    shutil.copytree(tmp_path / "o" / "slow", tmp_path / "q" / "fast_2")
    assert main(["sweep", str(path), "--out", str(tmp_path / "q"), "--quiet"]) == 2
    assert "holds the results of a different sweep" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path / "q")) == ["fast_2"]
    plain_into = sweep.load_sweep(path)
    with pytest.raises(ConfigError, match="holds no sweep manifest"):
        sweep.run_sweep(dataclasses.replace(plain_into, variants=()), tmp_path / "o", quiet=True)


@pytest.mark.parametrize(
    "variant,message",
    [
        ('[[variant]]\nname = "b"\nset = ["network.nope=1"]\n', "[[variant]] #2 set"),
        ('[[variant]]\nname = "a?"\n', "'a?' gives the same folder as 'a'"),
        ('[[variant]]\nname = "//"\n', "'//' has a path separator"),
        ('[[variant]]\nname = "b"\nsett = []\n', "[[variant]] #2 sett: unknown key"),
    ],
)
def test_bad_variants_are_refused_before_anything_runs(tmp_path, capsys, variant, message):
    path = write_sweep(tmp_path, GRID + '\n[[variant]]\nname = "a"\n\n' + variant)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and str(path) in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_variants_of_the_network_reading_are_said_to_depend_on_it(tmp_path):
    body = GRID + '\n[[variant]]\nname = "inc"\n\n[[variant]]\nname = "cmd"\n'
    sw = sweep.load_sweep(write_sweep(tmp_path, body + 'set = ["network.inputs=command"]\n'))
    assert sweep.variants.differing(sw) == ["network.inputs"]
    agree = sweep.variants.agreement(sw)
    assert agree([[1.0, 2.0], [-1.0, 3.0]]).startswith("depends on the network's reading (")
    other = sweep.load_sweep(write_sweep(tmp_path, body + 'set = ["reference.speed=0.2"]\n'))
    assert sweep.variants.agreement(other)([[1.0, 2.0], [1.5, 2.5]]).startswith("the variants")


def test_a_reference_key_axis_listed_before_a_whole_reference_axis_sets_it_in_each(tmp_path):
    """A `reference.period` axis before a `reference` axis: the whole reference is applied
    first, whatever the order, and the period axis then sets each member's period (it used to
    end in a traceback: the reference's other leaves had a member axis the partition missed)."""
    write_base(tmp_path)
    wide = (tmp_path / "base.toml").read_text().replace("amplitude = 1.0", "amplitude = 2.0")
    (tmp_path / "wide.toml").write_text(wide)
    body = """
    [[axis]]
    key = "reference.period"
    values = [10.0, 30.0]

    [[axis]]
    key = "reference"
    values = ["base.toml", "wide.toml"]
    """
    sw = sweep.load_sweep(write_sweep(tmp_path, body))
    values = sweep.members(sw)
    batch, varies = sweep.chunk_problem(to_problem(sw.base), sw, values, np.arange(4))
    np.testing.assert_array_equal(batch.ref.period, values["reference.period"])
    assert set(np.asarray(batch.ref.amplitude).tolist()) == {1.0, 2.0}
    assert all(jax.tree.leaves(varies.ref)) and batch.ref.p0.shape == (4, 2)
