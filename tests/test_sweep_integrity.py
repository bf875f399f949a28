"""A resume never mixes up members (issue 10, section 1): chunking independent of the device
count, chunks that are damaged, foreign or stale found and recomputed, a digest of resolved
content rather than path text, a damaged manifest refused in one line."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from helpers import tables_agree
from test_sweep import GRID, write_sweep

from wmrjax import ConfigError
from wmrjax.cli import main
from wmrjax.studies import sweep

HEADER = '[sweep]\nbase = "base.toml"\nmode = "grid"\nchunk = 5\n'  # 12 members: 5 + 5 + 2


def _same(a, b):
    for k in a:
        if k != "seconds":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The uninterrupted sweep on this process's devices, and its folder."""
    tmp = tmp_path_factory.mktemp("whole")
    path = write_sweep(tmp, GRID, header=HEADER)
    return path, sweep.run_sweep(sweep.load_sweep(path), tmp / "out", quiet=True)


def _on_devices(n, path, out, stop_after=None):
    code = (
        "import jax, wmrjax; wmrjax.setup(cpu_tuning=True); from wmrjax.studies import sweep; "
        f"assert jax.device_count() == {n}; "
        f"sweep.run_sweep(sweep.load_sweep({str(path)!r}), {str(out)!r}, quiet=True, "
        f"stop_after={stop_after})"
    )
    env = dict(
        os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n}", JAX_PLATFORMS="cpu"
    )
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]


@pytest.mark.slow
def test_resumed_on_another_device_count_is_the_same_table(whole, tmp_path):
    """Begun on 1 device, resumed on 3 (the chunk of 5 is padded to 6 there), against one run
    on this process's 2: the chunk files are the same members, and every number agrees to
    1e-12 relative (`RESUME_RTOL`).  XLA compiles the one-device program and the sharded one
    with other fusions, so the roundings differ in the members whose gains adapt most."""
    path, table = whole
    out = tmp_path / "out"
    _on_devices(1, path, out, stop_after=1)
    assert sorted(os.listdir(out / "chunks")) == ["chunk_00000.npz"]
    _on_devices(3, path, out)
    resumed = dict(np.load(out / "results.npz"))
    assert len(resumed["member"]) == 12
    tables_agree(resumed, table, sweep.RESUME_RTOL)


def _copy_run(whole, tmp_path):
    path, table = whole
    out = tmp_path / "out"
    shutil.copytree(path.parent / "out", out)
    return sweep.load_sweep(path), out, table


def test_a_foreign_chunk_is_recomputed(whole, tmp_path, capsys):
    sw, out, table = _copy_run(whole, tmp_path)
    c = out / "chunks"
    shutil.copy(c / "chunk_00000.npz", c / "chunk_00001.npz")  # members 0-4 posing as 5-9
    _same(table, sweep.run_sweep(sw, out, quiet=True))
    assert (
        "chunk_00001.npz: holds other members' results; recomputing it" in capsys.readouterr().err
    )


def test_a_stale_chunk_is_recomputed(whole, tmp_path, capsys):
    sw, out, table = _copy_run(whole, tmp_path)
    p = out / "chunks" / "chunk_00002.npz"
    res = dict(np.load(p))
    res["inputs"] = np.asarray("0123456789abcdef")  # computed from other axis values
    res["mse"] = res["mse"] * 0
    np.savez(p, **res)
    _same(table, sweep.run_sweep(sw, out, quiet=True))
    assert "chunk_00002.npz: was computed from other inputs" in capsys.readouterr().err


@pytest.mark.parametrize(
    "damage", ["truncated", "empty", "rows missing", "one gain", "status 7", "metric as text"]
)
def test_a_damaged_chunk_is_recomputed(whole, tmp_path, capsys, damage):
    sw, out, table = _copy_run(whole, tmp_path)
    p = out / "chunks" / "chunk_00001.npz"
    res = dict(np.load(p))
    if damage == "truncated":
        p.write_bytes(p.read_bytes()[:300])
    elif damage == "empty":
        p.write_bytes(b"")
    elif damage == "rows missing":
        np.savez(p, **{k: v if k == "inputs" else v[:3] for k, v in res.items()})
    else:
        if damage == "one gain":
            res["final_gains"] = res["final_gains"][:, :1]
        elif damage == "status 7":
            res["status"] = np.full_like(res["status"], 7)
        else:
            res["mse"] = res["mse"].astype(str)
        np.savez(p, **res)
    _same(table, sweep.run_sweep(sw, out, quiet=True))
    err = capsys.readouterr().err
    assert "chunk_00001.npz:" in err and "recomputing it" in err and err.count("\n") == 1


@pytest.mark.parametrize("damage", [b"", b'{"digest": "ab', b"[1, 2]"])
def test_a_damaged_manifest_is_refused_in_one_line(whole, tmp_path, capsys, damage):
    path, _ = whole
    out = tmp_path / "out"
    shutil.copytree(path.parent / "out", out)
    (out / "manifest.json").write_bytes(damage)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "manifest.json is damaged" in err and err.count("\n") == 1
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize(
    "damage",
    ["results.npz", "chunks/chunk_00001.npz", "chunks"],
)
def test_a_folder_where_a_file_goes_is_refused_before_compute(whole, tmp_path, capsys, damage):
    path, _ = whole
    out = tmp_path / "out"
    shutil.copytree(path.parent / "out", out)
    target = out / damage
    if target.is_dir():  # chunks as a file
        shutil.rmtree(target)
        target.write_text("x")
    else:
        target.unlink()
        target.mkdir()
    before = sorted(str(p) for p in out.rglob("*"))
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("wmrjax: error: ") and err.count("\n") == 1
    assert damage.split("/")[-1] in err and ("is a folder" in err or "is a file" in err)
    assert sorted(str(p) for p in out.rglob("*")) == before


def test_the_digest_is_content_not_path_text(whole, tmp_path, monkeypatch):
    path, _ = whole
    d = sweep.load_sweep(path).digest()
    monkeypatch.chdir(path.parent)
    assert sweep.load_sweep("sweep.toml").digest() == d
    assert sweep.load_sweep(f"../{path.parent.name}/./sweep.toml").digest() == d
    moved = tmp_path / "elsewhere"
    shutil.copytree(path.parent, moved, ignore=shutil.ignore_patterns("out"))
    assert sweep.load_sweep(moved / "sweep.toml").digest() == d
    # a comment or a figure option changes no member: the same sweep
    text = (moved / "sweep.toml").read_text()
    (moved / "sweep.toml").write_text("# a comment\n" + text + "\n# profile below\n")
    assert sweep.load_sweep(moved / "sweep.toml").digest() == d


@pytest.mark.slow
def test_editing_a_file_an_axis_names_changes_the_digest(tmp_path):
    body = '[[axis]]\nkey = "reference"\nvalues = ["base.toml", "circle.toml"]\n'
    path = write_sweep(tmp_path, body)
    sw = sweep.load_sweep(path)
    sweep.run_sweep(sw, tmp_path / "out", quiet=True)
    circle = tmp_path / "circle.toml"
    circle.write_text(circle.read_text().replace("radius = 1.5", "radius = 2.5"))
    edited = sweep.load_sweep(path)
    assert edited.digest() != sw.digest()
    with pytest.raises(ConfigError, match="holds the results of a different sweep"):
        sweep.run_sweep(edited, tmp_path / "out", quiet=True)


def test_manifest_records_the_chunking(whole):
    path, _ = whole
    m = json.loads((path.parent / "out" / "manifest.json").read_text())
    assert (m["chunk"], m["members"], m["format"]) == (5, 12, 2)
    with np.load(path.parent / "out" / "chunks" / "chunk_00002.npz") as f:
        assert list(f["members"]) == [10, 11] and len(str(f["inputs"])) == 16


def test_a_second_sweep_into_a_folder_being_written_is_refused(whole, tmp_path):
    """While one process runs a sweep into a folder (its lock held), another is refused."""
    sw, out, _ = _copy_run(whole, tmp_path)
    hold = (
        "import sys, time; from filelock import FileLock; l = FileLock(sys.argv[1]); "
        "l.acquire(); print('held', flush=True); time.sleep(60)"
    )
    p = subprocess.Popen([sys.executable, "-c", hold, str(out / ".lock")], stdout=subprocess.PIPE)
    try:
        assert p.stdout.readline().strip() == b"held"
        with pytest.raises(ConfigError, match="another sweep is writing into it now"):
            sweep.run_sweep(sw, out, quiet=True)
    finally:
        p.kill()
        p.wait()
    assert sweep.run_sweep(sw, out, quiet=True) is not None  # released: it runs
