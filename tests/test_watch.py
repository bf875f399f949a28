"""Watching and overlaying run folders: `wmrjax animate` and `wmrjax compare`; and the progress
bar of the long commands."""

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from helpers import CONFIGS
from PIL import Image

from wmrjax.cli import main
from wmrjax.studies import animate

SINUSOID = str(CONFIGS / "table1.toml")
SHORT = ["--set", "sim.duration=3.0", "--set", "network.warmup=100"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three short run folders on the Table 1 sinusoid (adaptive, fixed, η × 100) and one on a
    circle."""
    root = tmp_path_factory.mktemp("runs")
    sets = {
        "adaptive": [],
        "fixed": ["--set", "adaptation.enabled=false"],
        "fast": ["--set", "adaptation.eta=[90.0, 90.0, 90.0]"],
        "circle": ["--set", "reference.kind=circle", "--set", "reference.radius=1.5"],
        "longer": ["--set", "sim.duration=4.0"],
    }
    for name, extra in sets.items():
        argv = ["run", SINUSOID, "--out", str(root / name), "--no-figure", *SHORT, *extra]
        assert main(argv) == 0
    return root


@pytest.mark.slow
def test_animation_has_one_frame_per_period_of_playback_and_the_robot_moves(runs, tmp_path):
    out = tmp_path / "a.gif"
    assert main(["animate", str(runs / "adaptive"), "--out", str(out), "--fps", "5"]) == 0
    gif = Image.open(out)
    # 60 periods of 0.05 s: t = 0 … 2.95 s, a frame every 0.2 s at 5 fps and 1× speed
    assert gif.n_frames == 15
    np.testing.assert_array_equal(
        animate.frame_samples(np.arange(60) * 0.05, 5, 1.0), np.arange(0, 60, 4)
    )
    frames = []
    for i in (0, gif.n_frames - 1):
        gif.seek(i)
        frames.append(np.asarray(gif.convert("RGB"), float))
    assert np.abs(frames[0] - frames[1]).mean() > 1.0  # the picture changes
    from wmrjax.studies.run import RunResult

    res = animate.render(RunResult.read(runs / "adaptive"), tmp_path / "b.gif", fps=5)
    (x0, y0, _), (x1, y1, _) = res["poses"][0], res["poses"][-1]
    assert np.hypot(x1 - x0, y1 - y0) > 0.5  # about 0.3 m/s for 2.8 s, and the offset closes
    log = np.load(runs / "adaptive" / "log.npz")
    np.testing.assert_allclose(res["poses"][-1], log["s"][res["samples"][-1], :3])


@pytest.mark.slow
def test_an_mp4_is_an_mp4_of_the_same_frames(runs, tmp_path):
    """The `video` extra's ffmpeg writes an MP4 (an ISO base media file: an `ftyp` box first)
    whose frame count ffmpeg reads back."""
    out = tmp_path / "a.mp4"
    assert main(["animate", str(runs / "adaptive"), "--out", str(out), "--fps", "5"]) == 0
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp", head
    probe = subprocess.run(
        [animate.ffmpeg(), "-i", str(out), "-map", "0:v:0", "-c", "copy", "-f", "null", "-"],
        capture_output=True, text=True,
    )  # fmt: skip
    frames = re.findall(r"frame=\s*(\d+)", probe.stderr)
    assert frames and int(frames[-1]) == 15, probe.stderr[-500:]


def test_speed_and_fps_set_the_frames():
    t = np.arange(1200) * 0.05  # 60 s
    assert len(animate.frame_samples(t, 10, 1.0)) == 600
    assert len(animate.frame_samples(t, 10, 4.0)) == 150
    assert len(animate.frame_samples(t, 20, 1.0)) == 1200  # 59.95 s: every sample once
    assert animate.frame_samples(t, 10, 0.25)[:4].tolist() == [0, 0, 1, 1]  # the last sample


def test_the_body_outline_is_to_scale():
    o = animate.outline((1.0, 2.0, np.pi / 2), L=0.165, R=0.0746)
    wheel_centres = [w.mean(axis=0) for w in o["wheels"]]
    # at θ = π/2 the axle lies along x: the wheels sit at x = 1 ∓ L
    np.testing.assert_allclose(sorted(c[0] for c in wheel_centres), [1 - 0.165, 1 + 0.165])
    np.testing.assert_allclose(o["heading"][1], [1.0, 2.0 + 1.4 * 0.165], atol=1e-12)
    lengths = [np.ptp(w[:, 1]) for w in o["wheels"]]  # along the heading, 2R
    np.testing.assert_allclose(lengths, 2 * 0.0746)


def _refused(argv, capsys, expect, written=None):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("wmrjax: error: ") and err.count("\n") == 1, err
    assert expect in err, err
    if written is not None:
        assert not written.exists()


@pytest.mark.slow
def test_animate_refusals(runs, tmp_path, capsys, monkeypatch):
    run = str(runs / "adaptive")
    _refused(["animate", run, "--out", str(tmp_path / "a.avi")], capsys, "unsupported format")
    _refused(["animate", run, "--fps", "0", "--out", str(tmp_path / "a.gif")], capsys, "--fps 0")
    _refused(["animate", run, "--speed", "-1", "--out", str(tmp_path / "a.gif")], capsys, "--speed")
    with monkeypatch.context() as m:
        m.setattr(animate, "ffmpeg", lambda: None)
        out = tmp_path / "a.mp4"
        _refused(["animate", run, "--out", str(out)], capsys, "pip install 'wmrjax[video]'", out)
    empty = tmp_path / "empty"
    empty.mkdir()
    _refused(["animate", str(empty), "--out", str(tmp_path / "e.gif")], capsys, "no log.npz")
    # a movie of millions of frames is refused before any is drawn
    _refused(["animate", run, "--speed", "1e-4", "--out", str(tmp_path / "s.gif")], capsys,
             "frames")  # fmt: skip
    # damaged run folders: a truncated log, and arrays of different lengths
    for name, damage in (("truncated", _truncate), ("uneven", _uneven)):
        bad = tmp_path / name
        shutil.copytree(runs / "adaptive", bad)
        damage(bad / "log.npz")
        _refused(["animate", str(bad), "--out", str(tmp_path / "d.gif")], capsys, "cannot read")
        _refused(["compare", run, str(bad), "--out", str(tmp_path / "d.png")], capsys,
                 "cannot read")  # fmt: skip
    assert list(tmp_path.glob("*.gif")) == [] and list(tmp_path.glob("*.png")) == []


def _truncate(path):
    path.write_bytes(path.read_bytes()[:1000])


def _uneven(path):
    with np.load(path) as z:
        log = {k: z[k] for k in z.files}
    log["e_tr"] = log["e_tr"][:-3]
    np.savez(path, **log)


@pytest.mark.slow
def test_compare_overlays_runs_and_writes_the_table(runs, tmp_path, capsys):
    out = tmp_path / "c.png"
    dirs = [str(runs / n) for n in ("fixed", "adaptive", "fast")]
    assert main(["compare", *dirs, "--out", str(out), "--labels", "fixed", "paper η", "η×100"]) == 0
    printed = capsys.readouterr().out
    md = (tmp_path / "c.md").read_text()
    assert out.stat().st_size > 20_000 and md in printed
    rows = [line for line in md.splitlines() if line.startswith("| ")][1:]
    assert [r.split(" | ")[0] for r in rows] == ["| fixed", "| paper η", "| η×100"]
    m = {n: json.loads((runs / n / "metrics.json").read_text()) for n in ("fixed", "fast")}
    pi = (m["fixed"]["mse"] - m["fast"]["mse"]) / m["fixed"]["mse"] * 100
    assert f"{pi:.2f} %" in rows[2]
    assert "| 0.00 % | 0.00 % | 0.00 % |" in rows[0]  # the first against itself


@pytest.mark.slow
def test_compare_refuses_runs_on_another_reference_or_horizon(runs, tmp_path, capsys):
    out = tmp_path / "c.png"
    base = str(runs / "adaptive")
    _refused(["compare", base, str(runs / "circle"), "--out", str(out)], capsys,
             "[reference] kind is 'circle'", out)  # fmt: skip
    _refused(["compare", base, str(runs / "longer"), "--out", str(out)], capsys,
             "[sim] duration is 4.0", out)  # fmt: skip
    _refused(["compare", base, base, "--labels", "one", "--out", str(out)], capsys,
             "--labels: 1 given for 2 folders", out)  # fmt: skip
    _refused(["compare", base, str(tmp_path / "none"), "--out", str(out)], capsys,
             "not a folder", out)  # fmt: skip


@pytest.mark.slow
def test_a_long_command_draws_one_bar_on_stderr_and_none_with_quiet(tmp_path, capsys):
    argv = ["tune", str(CONFIGS / "tune.toml"), "--out", str(tmp_path / "t")]
    argv += ["--set", "tune.steps=3", "--set", "sim.duration=2.0"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "tune: 100%" in err and "12/12" in err  # 3 steps, the final loss, 4 sets × 2
    assert "%|" not in out  # stdout is the report only
    assert main([*argv, "--quiet"]) == 0
    out_quiet, err = capsys.readouterr()
    assert err == "" and out_quiet == out
    argv = ["table1", SINUSOID, "--out", str(tmp_path / "t1"), "--no-study", *SHORT]
    assert main(argv) == 0
    assert "table1: 100%" in capsys.readouterr().err


@pytest.mark.slow
def test_a_diverged_run_is_animated_up_to_where_it_went(tmp_path):
    run = tmp_path / "bad"
    argv = ["run", SINUSOID, "--out", str(run), "--no-figure", *SHORT, "--set", "robot.mass=1e-4"]
    assert main(argv) == 3  # the run diverged and says so
    assert not np.isfinite(np.load(run / "log.npz")["s"]).all()
    assert main(["animate", str(run), "--out", str(tmp_path / "bad.gif"), "--fps", "2"]) == 0
    assert Image.open(tmp_path / "bad.gif").n_frames == 6
