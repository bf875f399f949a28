"""Every shipped run config still gives its recorded metrics (tests/golden/golden.json).

The full record (Table 1 with its η study, Jacobian statistics, claims, a sweep, tuning and the
robustness study) is compared by `python tests/golden/record.py`, bit for bit; this test checks
the shipped run configs in the default test run, to 1e-10 relative (XLA may reassociate a sum
on another CPU)."""

import json
import math

import pytest
from golden.record import GOLDEN, collect


@pytest.mark.parametrize("part", ["runs"])
def test_golden_runs(part):
    old = {k: v for k, v in json.loads(GOLDEN.read_text()).items() if k.startswith(part + ".")}
    new = collect((part,))
    assert set(new) == set(old)
    for k, a in old.items():
        b = new[k]
        if isinstance(a, float) and isinstance(b, float):
            assert math.isclose(a, b, rel_tol=1e-10, abs_tol=1e-14) or (
                math.isnan(a) and math.isnan(b)
            ), (k, a, b)
        else:
            assert a == b, (k, a, b)


@pytest.mark.slow
def test_golden_full():
    from golden.record import main

    assert main([]) == 0
