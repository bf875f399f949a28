"""A sweep across processes (issue 13, item 5): two local processes on the loopback address,
joined by `--coordinator --num-processes --process-id`, give a single process's results."""

import os
import socket
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT
from test_sweep import GRID, write_sweep

from wmrjax.cli import main


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_processes_on_loopback_equal_one(tmp_path, capsys):
    path = write_sweep(tmp_path, GRID)  # 12 members in chunks of 4
    assert main(["sweep", str(path), "--out", str(tmp_path / "one"), "--quiet"]) == 0
    capsys.readouterr()
    port, out = _free_port(), tmp_path / "two"
    env = dict(os.environ, WMRJAX_CPU_DEVICES="1", JAX_PLATFORMS="cpu")  # 1 device each: 2 in all
    env.pop("XLA_FLAGS", None)
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "wmrjax.cli",
                "sweep",
                str(path),
                "--out",
                str(out),
                "--quiet",
                "--distributed",
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                "2",
                "--process-id",
                str(i),
            ],  # fmt: skip
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-3000:]
    one = dict(np.load(tmp_path / "one" / "results.npz"))
    two = dict(np.load(out / "results.npz"))
    assert set(one) == set(two)
    # the same members on the same number of devices (2), partitioned across processes instead
    # of within one: equal to the last bits (tolerance 1e-12 relative, measured: equal)
    for k, v in one.items():
        if v.dtype.kind in "fc":
            np.testing.assert_allclose(two[k], v, rtol=1e-12, atol=0, err_msg=k)
        else:
            np.testing.assert_array_equal(two[k], v, err_msg=k)


def test_explicit_options_come_all_three_or_none(tmp_path, capsys):
    path = write_sweep(tmp_path, GRID)
    rc = main(["sweep", str(path), "--out", str(tmp_path / "o"), "--coordinator", "h:1"])
    err = capsys.readouterr().err
    assert rc == 2 and "expected all three, with --distributed" in err and err.count("\n") == 1
    argv = ["sweep", str(path), "--out", str(tmp_path / "o"), "--distributed"]
    argv += ["--coordinator", "h:1", "--num-processes", "2", "--process-id", "2"]
    assert main(argv) == 2
    assert "--process-id 2: expected 0 … 1" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_missing_peer_ends_process_0_in_one_line_at_the_timeout(tmp_path):
    """Process 0 of two, its peer never started: one line and exit 2 at --timeout, not XLA's
    abort at its own."""
    path = write_sweep(tmp_path, GRID)
    env = dict(os.environ, WMRJAX_CPU_DEVICES="1", JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)
    argv = [sys.executable, "-m", "wmrjax.cli", "sweep", str(path), "--out", str(tmp_path / "o")]
    argv += ["--quiet", "--distributed", "--coordinator", f"127.0.0.1:{_free_port()}"]
    argv += ["--num-processes", "2", "--process-id", "0", "--timeout", "3"]
    p = subprocess.run(argv, env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr[-2000:]
    assert p.stderr.startswith("wmrjax: error: --distributed: could not join 127.0.0.1:")
    assert p.stderr.count("\n") == 1 and "within 3 s" in p.stderr, p.stderr[-2000:]
    assert not (tmp_path / "o").exists()
