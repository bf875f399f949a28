"""Every shipped run config still gives its recorded metrics (tests/golden/golden.json), with
stock JAX and XLA.

The record is made as the `wmrjax` script runs, with the CPU tuning; `python
tests/golden/record.py` compares every command's outputs with it bit for bit.  This test runs
the shipped run configs in a fresh process with the library's default `setup()` (no XLA flag,
no lowering of its own) and checks that the tuning moves none of their metrics by more than
1e-9 relative: it changes how XLA orders and fuses sums, never the equations."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from golden.record import GOLDEN

ROOT = Path(__file__).resolve().parents[1]
RTOL = 1e-9


@pytest.mark.slow
def test_golden_runs_with_stock_xla():
    code = (
        "import json, sys, wmrjax; wmrjax.setup(); sys.path.insert(0, 'tests'); "
        "from golden.record import collect; print(json.dumps(collect(('runs',))))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=900
    )
    assert p.returncode == 0, p.stderr[-3000:]
    new = json.loads(p.stdout.strip().splitlines()[-1])
    old = {k: v for k, v in json.loads(GOLDEN.read_text()).items() if k.startswith("runs.")}
    assert set(new) == set(old)
    for k, a in old.items():
        b = new[k]
        if isinstance(a, float) and isinstance(b, float):
            assert math.isclose(a, b, rel_tol=RTOL, abs_tol=1e-14) or (
                math.isnan(a) and math.isnan(b)
            ), (k, a, b)
        else:
            assert a == b, (k, a, b)


@pytest.mark.slow
def test_golden_full():
    from golden.record import main

    assert main([]) == 0
