import sys
from pathlib import Path

import pytest

import wmrjax

wmrjax.setup()  # float64 and one CPU device per core, as the CLI runs

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture
def configs():
    return ROOT / "configs"
