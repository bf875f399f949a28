"""The README's contract on the newer commands, tried as a hostile but realistic user would:
nothing written where another command's files are, one line and exit 2 where input is bad,
and no silently wrong result."""

import os
from pathlib import Path

import numpy as np
import pytest
from helpers import CONFIGS, refused

from wmrjax import io

LINEAR = str(CONFIGS / "linear.toml")
SWEEP = str(CONFIGS / "sweep_eta_gamma.toml")


def _holding(folder, *names):
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_text("x")
    return folder


RUN = (*io.RUN_FILES, io.RUN_FIGURE)


@pytest.mark.parametrize(
    "argv, holds, owner",
    [
        (["identify", "LOG", "--out", "d"], RUN, "run"),
        (["identify", "LOG", "--out", "d"], ("table1.json", "table1.md"), "table1"),
        (["excite", "--out", "d"], RUN, "run"),
        (["excite", "--out", "d"], ("platform.toml", "identify.json"), "identify"),
        (["table1", "--out", "d"], RUN, "run"),
        (["report", "--out", "d"], RUN, "run"),
        (["sweep", SWEEP, "--out", "d"], ("claims.json",), "claims"),
    ],
)  # fmt: skip
def test_a_command_refuses_a_folder_of_another_commands_files(
    argv, holds, owner, tmp_path, monkeypatch, capsys
):
    _holding(tmp_path / "d", *holds)
    argv = [str(tmp_path / "log.csv") if a == "LOG" else a for a in argv]
    refused(argv, tmp_path, monkeypatch, capsys, f"which `wmrjax {owner}` writes")


def test_a_run_folder_may_hold_its_own_animation(tmp_path):
    """`wmrjax animate RUN` writes RUN/animation.gif by default; a rerun into RUN replaces the
    folder whole (the stale animation with it) instead of refusing it."""
    run = _holding(tmp_path / "r", *RUN, "animation.gif")
    io.check_run_folder(run)  # no ConfigError


def _sweep_file(tmp_path, extra="", sweep_set="", heatmap=True):
    (tmp_path / "table1.toml").write_text((CONFIGS / "table1.toml").read_text())
    head = '[sweep]\nbase = "table1.toml"\nmode = "grid"\nchunk = 4\n'
    head += 'heatmap = ["adaptation.eta", "network.seed"]\n' if heatmap else ""
    head += sweep_set
    axes = '[[axis]]\nkey = "adaptation.eta"\nvalues = [0.9, 9.0]\n\n'
    axes += '[[axis]]\nkey = "network.seed"\nvalues = [0, 1]\n'
    p = tmp_path / "sw.toml"
    p.write_text(head + "\n" + axes + extra)
    return str(p)


def _variant(name, *sets):
    return f'\n[[variant]]\nname = "{name}"\nset = [{", ".join(repr(s) for s in sets)}]\n'


@pytest.mark.parametrize(
    "extra, sweep_set, flags, expect",
    [
        (_variant("a", "adaptation.eta=[5.0, 5.0, 5.0]"), "", [],
         "adaptation.eta is an axis of this sweep"),
        ("", 'set = ["adaptation.eta=[5.0, 5.0, 5.0]"]\n', [],
         "[sweep] set: adaptation.eta is an axis"),
        ("", "", ["--set", "network.seed=3"], "--set: network.seed is an axis"),
        (_variant("a", "adaptation.jacobian=nn") + _variant("b", "adaptation.jacobian=exact"), "",
         ["--set", 'adaptation.jacobian="analytic"'], "is set by --set"),
        (_variant("comparison.md", "network.inputs=command"), "", [], "the sweep's own output"),
        (_variant("a/b", "network.inputs=command"), "", [], "a path separator"),
        (_variant("x" * 300, "network.inputs=command"), "", [], "a folder name over"),
    ],
)  # fmt: skip
def test_a_key_set_twice_or_a_bad_variant_name_is_refused_before_anything_runs(
    extra, sweep_set, flags, expect, tmp_path, monkeypatch, capsys
):
    path = _sweep_file(tmp_path, extra, sweep_set)
    refused(["sweep", path, "--out", "o", *flags], tmp_path, monkeypatch, capsys, expect)


def test_a_figure_of_a_sweep_that_draws_none_is_refused(tmp_path, monkeypatch, capsys):
    path = _sweep_file(tmp_path, heatmap=False)
    refused(["sweep", path, "--figure", "f.png"], tmp_path, monkeypatch, capsys, "draws no figure")


def test_a_single_variant_is_not_said_to_agree_with_itself():
    """A [[variant]] sweep of one variant: its comparison has no 'agree' column to fill."""
    from types import SimpleNamespace

    from wmrjax.studies.sweep import variants
    from wmrjax.studies.sweep.store import PI_METRICS

    table = {"member": np.arange(2), "adaptation.eta": np.asarray([0.0, 0.9]),
             "variant": np.asarray(["only", "only"]),
             **{f"PI_{m}": np.asarray([np.nan, 5.0]) for m in PI_METRICS}}  # fmt: skip
    one = variants.comparison(SimpleNamespace(variants=(("only", None),)), table)
    assert "5.0" in one and "agree" not in one and "depends" not in one


# identify and excite: degenerate logs, spreadsheet logs, sizes that cannot fit

THETA = (0.2604, 0.2509, -0.0005, 0.9965, 0.0026, 1.0768)  # the Pioneer 3-DX's (Martins 2008)


def _log(tmp_path, change=None, name="log.csv", columns=("t", "u_ref", "w_ref", "u", "w")):
    from wmrjax.studies import excite, identify

    log = identify.synthetic_log(THETA, excite.commands(excite.ExciteSection()), noise=(0.01, 0.02))
    if change:
        change(log)
    rows = np.stack([log[c] for c in ("t", "u_ref", "w_ref", "u", "w")], 1)
    text = ",".join(columns) + "\n" + "\n".join(",".join(f"{x:.9g}" for x in r) for r in rows)
    (tmp_path / name).write_text(text + "\n")
    return str(tmp_path / name)


def _set(col, k, v):
    def change(log):
        log[col] = log[col].copy()
        log[col][k] = v

    return change


def _fast(tmp_path):
    (tmp_path / "fast.toml").write_text("[identify]\nsteps = 5\n")
    return ["--settings", str(tmp_path / "fast.toml")]


@pytest.mark.parametrize(
    "change, expect",
    [
        (lambda log: log.update({k: v[:120] for k, v in log.items()}, t=log["t"][:120] / 5),
         "shorter than one window"),  # 120 samples of 0.01 s: the 2 s window is 200
        (lambda log: log.update(u=np.zeros_like(log["u"]), w=np.zeros_like(log["w"])),
         "u is constant: the robot did not respond"),
        (lambda log: log.update(u_ref=np.where(np.arange(len(log["t"])) == 7, 1.0, 0.5)),
         "u_ref changes 2 times"),
        (_set("u", 40, 1e5), "sample 41: u = 100000"),
        (_set("w", 40, 3.4e38), "sample 41: w = 3.4e+38"),
        (_set("w", 40, 1e308), "sample 41: w = 1e+308"),
        (lambda log: log.update(u=log["u"] * 1e150), "u = "),
    ],
)  # fmt: skip
def test_a_degenerate_log_is_refused_in_one_line(change, expect, tmp_path, monkeypatch, capsys):
    path = _log(tmp_path, change)
    refused(["identify", path, "--out", "o", *_fast(tmp_path)], tmp_path, monkeypatch, capsys,
            expect)  # fmt: skip


@pytest.mark.parametrize(
    "make, expect",
    [
        (lambda p: os.mkfifo(p), "not a regular file"),
        (lambda p: os.symlink("/dev/zero", p), "not a regular file"),
        (lambda p: p.write_text("t,u_ref,w_ref,u,w\n" + "1" * 200_000 + ",1,1,1,1\n"),
         "not a CSV log"),
    ],
)  # fmt: skip
def test_a_log_that_is_not_a_csv_file_is_refused_without_reading_it(
    make, expect, tmp_path, monkeypatch, capsys
):
    make(tmp_path / "log.csv")
    refused(["identify", str(tmp_path / "log.csv"), "--out", "o"], tmp_path, monkeypatch, capsys,
            expect)  # fmt: skip


def test_a_spreadsheets_log_with_a_bom_and_a_blank_last_line_is_read(tmp_path):
    from wmrjax.studies import identify

    path = Path(_log(tmp_path))
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes() + b"\n\n")
    log = identify.read_log(path)
    assert len(log["t"]) == 2400 and log["Ts"] == pytest.approx(0.05)


@pytest.mark.parametrize(
    "change, expect",
    [
        (lambda log: log.update(u=-log["u"]), "θ1 = "),  # u logged with the wrong sign
        (lambda log: log.update(u=log["w"], w=log["u"]), "no velocity-controlled robot"),
    ],
)  # fmt: skip
def test_a_fit_no_robot_gives_is_refused_and_nothing_written(change, expect, tmp_path, capsys):
    from wmrjax.cli import main

    path = _log(tmp_path, change)
    assert main(["identify", path, "--out", str(tmp_path / "o"), *_fast(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert expect in err and err.count("\n") == 1 and not (tmp_path / "o").exists(), err


def test_each_parameter_no_robot_gives_is_named():
    """check_model by hand: θ1, θ2 not positive (a time constant) and θ4, θ6 negative (a
    damping) are each refused naming that θ; θ3, θ5 of either sign, and a zero damping, pass."""
    from wmrjax.config import ConfigError
    from wmrjax.studies import identify

    good = [0.26, 0.25, -0.01, 0.0, -0.9, 1.07]
    identify.check_model("log", good)
    for i, what in ((0, "time constant"), (1, "time constant"), (3, "negative damping"),
                    (5, "negative damping")):  # fmt: skip
        theta = list(good)
        theta[i] = -0.5
        with pytest.raises(ConfigError, match=f"θ{i + 1} = -0.5 .*{what}"):
            identify.check_model("log", theta)


@pytest.mark.parametrize(
    "settings, expect",
    [
        ("[excite]\nduration = 1e9\n", "[excite] duration"),
        ("[excite]\nlines = 100000000\n", "[excite] duration"),
        ("[excite]\ncontrol_period = 1e-9\nf_max = 1.0\n", "[excite] duration"),
        ("[identify]\nsubsteps = 1000000000\n", "[identify] substeps"),
        ("[identify]\nsteps = -1\n", "[identify] steps"),  # excite checks [identify] too
    ],
)  # fmt: skip
def test_sizes_that_cannot_fit_are_refused_before_allocating(
    settings, expect, tmp_path, monkeypatch, capsys
):
    (tmp_path / "s.toml").write_text(settings)
    refused(["excite", "--settings", str(tmp_path / "s.toml"), "--out", "o"], tmp_path,
            monkeypatch, capsys, expect)  # fmt: skip


def test_excite_writes_t_to_the_precision_its_period_needs(tmp_path):
    from wmrjax.cli import main

    (tmp_path / "s.toml").write_text(
        "[excite]\ncontrol_period = 1e-7\nduration = 0.002\nf_min = 1000.0\nf_max = 2000.0\n"
        "block = 0.0001\n"
    )
    assert (
        main(["excite", "--settings", str(tmp_path / "s.toml"), "--out", str(tmp_path / "e")]) == 0
    )
    t = np.loadtxt(tmp_path / "e" / "excitation.csv", delimiter=",", skiprows=1)[:, 0]
    np.testing.assert_allclose(np.diff(t), 1e-7, rtol=1e-6)


def test_platform_toml_says_how_to_use_it_with_its_limits(tmp_path):
    from wmrjax.studies import identify

    text = identify.platform_toml(THETA, "log.csv", dict(u_max=1.2, w_max=None), "me/platform.toml")
    assert "wmrjax table1 --platform me/platform.toml" in text and "u_max = 1.2" in text


# the rest of the contract: setup, report, configs --copy, Ctrl-C, the common flags


def test_a_second_setup_that_would_not_take_effect_is_refused(tmp_path):
    """In a fresh process: another cache folder, or another device count once the backend is
    up, would not apply, so setup() refuses it instead of reporting it in force."""
    code = (
        "import wmrjax, jax.numpy as jnp\n"
        "s = wmrjax.setup(cache='C1')\n"
        "jnp.ones(2).sum()\n"
        "for kw in (dict(cache='C2'), dict(cache='C1', cpu_devices=5)):\n"
        "    try:\n"
        "        wmrjax.setup(**kw); print('applied')\n"
        "    except ValueError as e:\n"
        "        print('refused', e)\n"
        "print(wmrjax.setup(cache='C1') == s)\n"
    )
    import subprocess
    import sys

    p = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    lines = p.stdout.strip().splitlines()
    assert p.returncode == 0 and len(lines) == 3, p.stderr[-2000:]
    assert lines[0].startswith("refused setup(cache='C2')") and "at C1" in lines[0]
    assert lines[1].startswith("refused setup(cpu_devices=5)") and lines[2] == "True"


def test_a_quick_report_says_so_in_the_readme_block_too():
    from wmrjax.studies import report

    row = dict(finding="f", verdict="v", effect="e")
    assert report.main_table(dict(main=[row], quick=True)).startswith("_A --quick run")
    assert report.main_table(dict(main=[row], quick=False)).startswith("| finding")


def test_report_readme_a_fifo_is_refused_without_opening_it(tmp_path, monkeypatch, capsys):
    os.mkfifo(tmp_path / "R.md")
    refused(["report", "--out", "o", "--readme", str(tmp_path / "R.md")], tmp_path, monkeypatch,
            capsys, "not a regular file")  # fmt: skip


@pytest.mark.parametrize(
    "make, expect",
    [
        (lambda t: "", "--copy '': expected a folder name"),
        (lambda t: (t / "f").write_text("x") and str(t / "f" / "sub"), "which is a file"),
        (lambda t: (t / "gone").symlink_to(t / "nowhere") or str(t / "gone"),
         "a symbolic link to nothing"),
    ],
)  # fmt: skip
def test_configs_copy_refuses_where_it_cannot_copy(make, expect, tmp_path, monkeypatch, capsys):
    dest = make(tmp_path)
    refused(["configs", "--copy", dest], tmp_path, monkeypatch, capsys, expect)


def test_ctrl_c_prints_one_line(monkeypatch, capsys):
    from wmrjax import cli

    def interrupted(argv=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "main", interrupted)
    assert cli.entry() == cli.INTERRUPTED
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted" in err and "Traceback" not in err


def test_every_command_takes_the_common_flags():
    from wmrjax import cli

    sub = cli._parser()._subparsers._group_actions[0].choices
    assert set(sub) == set(cli.COMMANDS)
    for name, p in sub.items():
        assert "--quiet" in p.format_help(), name


def test_the_reproduces_band_is_a_factor_of_two_at_its_edges():
    from wmrjax.studies.verdicts import reaches, reproduces

    paper = 59.18
    assert reproduces(paper / 2, paper) and reproduces(2 * paper, paper)
    assert not reproduces(paper / 2 - 1e-9, paper) and not reproduces(2 * paper + 1e-9, paper)
    assert not reproduces(0.0, paper) and not reproduces(-paper, paper)
    # a search's largest value reaches the paper's from half of it on, however far above
    assert reaches(paper / 2, paper) and reaches(10 * paper, paper)
    assert not reaches(paper / 2 - 1e-9, paper)
