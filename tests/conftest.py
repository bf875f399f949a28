import os
import sys
from pathlib import Path

import pytest

import wmrjax  # noqa: F401  (turns on float64)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture
def configs():
    return ROOT / "configs"


os.environ.setdefault("MPLBACKEND", "Agg")
