"""The sweep and robustness files go through the one key-spec validator (`config.section`):
each bad value is one ConfigError naming the file, the table and the key."""

import pytest
from helpers import CONFIGS
from test_sweep import GRID, write_sweep

from wmrjax import ConfigError
from wmrjax.studies import robustness
from wmrjax.studies.sweep import load_sweep

ROBUSTNESS = (CONFIGS / "robustness.toml").read_text()


@pytest.mark.parametrize(
    "header,message",
    [
        ('[sweep]\nbase = "base.toml"\nchunk = 0\n', "[sweep] chunk: expected a positive"),
        ('[sweep]\nbase = "base.toml"\nmode = "spiral"\n', "[sweep] mode: expected one of"),
        ('[sweep]\nbase = "base.toml"\nfoo = 1\n', "[sweep] foo: unknown key"),
        ("[sweep]\nmode = 'grid'\n", "[sweep] base: missing"),
        ('[sweep]\nbase = "base.toml"\nmode = "random"\n', "[sweep] samples: missing"),
        ('[sweep]\nbase = "base.toml"\nheatmap = ["a"]\n', "[sweep] heatmap: expected two axis"),
        ('[sweep]\nbase = "base.toml"\nerror_bound = -1.0\n', "[sweep] error_bound: expected"),
    ],
)
def test_bad_sweep_tables(tmp_path, header, message):
    path = write_sweep(tmp_path, GRID, header=header)
    with pytest.raises(ConfigError) as e:
        load_sweep(path)
    assert message in str(e.value) and str(path) in str(e.value)


@pytest.mark.parametrize(
    "old,new,message",
    [
        ("samples = 600", "samples = 0", "[robustness] samples: expected a positive"),
        ("seed = 0\n", "seed = -1\n", "[robustness] seed: expected non-negative"),
        ("mass = [0.7, 1.3]", "mass = [1.3, 0.7]", "[uncertainty] mass: expected [low, high]"),
        ("torque_limit = [1.0, 6.0]", "torque_limit = [0.0, 6.0]", "positive low end"),
        ("delay_share = 0.5", "delay_share = 1.5", "[uncertainty] delay_share: expected a share"),
        ("delay_share = 0.5", "delay = 0.5", "[uncertainty] delay: unknown key"),
        ('base = "table1.toml"', "base = 1", "[robustness] base: expected a string"),
    ],
)
def test_bad_robustness_tables(tmp_path, old, new, message):
    assert old in ROBUSTNESS
    path = tmp_path / "robustness.toml"
    path.write_text(ROBUSTNESS.replace(old, new))
    (tmp_path / "table1.toml").write_text((CONFIGS / "table1.toml").read_text())
    with pytest.raises(ConfigError) as e:
        robustness.load(path)
    assert message in str(e.value) and str(path) in str(e.value)
