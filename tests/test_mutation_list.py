"""The mutation list (`tests/mutation/mutation.py`) stays applicable: every mutant's snippet
is found exactly once in its module, so that running the list mutates what it says."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "mutation"))

import mutation  # noqa: E402


def test_every_mutant_applies_once():
    stale = [
        (i, module, old)
        for i, (module, old, _, _) in enumerate(mutation.MUTANTS, 1)
        if (ROOT / "wmrjax" / f"{module}.py").read_text().count(old) != 1
    ]
    assert not stale, stale
    assert set(mutation.COVERS) >= {m for m, *_ in mutation.MUTANTS}
