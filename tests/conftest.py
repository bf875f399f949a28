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


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop each test module's compiled programs when it ends: one process compiles hundreds
    of programs over the suite, and the memory they hold only grows otherwise."""
    yield
    import jax

    jax.clear_caches()
