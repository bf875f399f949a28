import collections
import sys
from pathlib import Path

import pytest

import wmrjax

# as the `wmrjax` script runs: float64, a CPU device per core and the CPU tuning, with which the
# golden record is made.  Stock JAX and XLA (the library's default `setup()`) are tested in
# fresh processes: tests/test_boundary.py and tests/test_golden.py.
wmrjax.setup(cpu_tuning=True)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))


# the slowest test files first: each runs whole in one worker (`--dist loadscope`, in the order
# collected), so the two workers finish together instead of one running the last long file alone
FIRST = (
    "test_gradients.py", "test_members.py", "test_jacobians.py", "test_sweep.py",
    "test_equations.py", "test_study.py", "test_plant.py", "test_boundary.py",
    "test_adaptation.py", "test_closed_loop.py", "test_sweep_integrity.py", "test_tune.py",
)  # fmt: skip


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(Path(str(item.fspath)).name, len(rank)))


@pytest.fixture
def configs():
    return ROOT / "configs"


# `--compile-times N`: the N tests that spent longest in JAX's tracing, lowering and XLA's
# compiles (jax.monitoring's duration events), summed by pytest's main process over the workers
STAGES = {
    "jaxpr_trace_duration": "trace",
    "jaxpr_to_mlir_module_duration": "lower",
    "backend_compile_duration": "compile",
}
_spent = collections.Counter()  # this process's seconds per stage since the last report
_by_test = {}  # the main process's: test id -> seconds per stage


def _listen(event, seconds, **_):
    stage = STAGES.get(event.rsplit("/", 1)[-1])
    if stage:
        _spent[stage] += seconds


def pytest_addoption(parser):
    parser.addoption(
        "--compile-times",
        type=int,
        default=0,
        metavar="N",
        help="list the N tests that spent longest tracing, lowering and compiling (JAX's events)",
    )


def pytest_configure(config):
    if config.getoption("compile_times"):
        import jax

        jax.monitoring.register_event_duration_secs_listener(_listen)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    report = (yield).get_result()
    if item.config.getoption("compile_times"):
        report.user_properties.append(("compile_seconds", dict(_spent)))
        _spent.clear()


def pytest_runtest_logreport(report):
    for name, seconds in report.user_properties:
        if name == "compile_seconds":
            acc = _by_test.setdefault(report.nodeid, collections.Counter())
            acc.update(seconds)


def pytest_terminal_summary(terminalreporter, config):
    n = config.getoption("compile_times")
    if not n or not _by_test:
        return
    total = sum(_by_test.values(), collections.Counter())
    rows = sorted(_by_test.items(), key=lambda kv: -sum(kv[1].values()))[:n]
    write = terminalreporter.write_line
    write("")
    write("seconds in JAX's tracing, lowering and XLA's compiles (WMRJAX_CACHE=$(mktemp -d): cold)")
    write("   all  trace  lower compile")
    for test, s in [("every test, summed over the processes", total), *rows]:
        write(f"{sum(s.values()):6.1f} " + " ".join(f"{s[k]:6.1f}" for k in STAGES.values())
              + f"  {test}")  # fmt: skip
