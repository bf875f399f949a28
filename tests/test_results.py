"""Every command's study is `run(spec, workdir) -> Result` and `report(Result) -> str`; a result
writes its record one way and reads it back one way, so that the report of what a command
wrote is what it printed (here for run; for identify in test_identify_firmware)."""

import dataclasses
import importlib
import inspect
import json
import typing

import pytest
from helpers import CONFIGS

from wmrjax.cli import COMMANDS, main
from wmrjax.config import ConfigError
from wmrjax.studies.result import Result, aside, optional
from wmrjax.studies.study import Study


@dataclasses.dataclass(frozen=True, kw_only=True)
class Planted(Result):
    FILE = "planted.json"
    numbers: list
    name: str
    extra: dict | None = optional()
    drawn: tuple = aside(())


def test_a_record_holds_its_fields_and_reads_back(tmp_path):
    r = Planted(workdir=tmp_path, numbers=[1.0, float("inf")], name="a", drawn=("x.png",))
    r.write()
    on_disk = json.loads((tmp_path / "planted.json").read_text())
    assert list(on_disk) == ["numbers", "name", "provenance"]  # no aside, no unset optional
    back = Planted.read(tmp_path)
    assert back.numbers == [1.0, None]  # strict JSON: a non-finite number is written as null
    assert (back.name, back.extra, back.drawn, back.workdir) == ("a", None, (), tmp_path)
    Planted(workdir=tmp_path, numbers=[], name="b", extra={"k": 1}).write()
    assert Planted.read(tmp_path).extra == {"k": 1}


def test_a_folder_without_the_record_is_refused_in_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"planted\.json: cannot read it"):
        Planted.read(tmp_path)
    (tmp_path / "planted.json").write_text('{"numbers": []}')
    with pytest.raises(ConfigError, match=r"planted\.json: no name \(expected the planted"):
        Planted.read(tmp_path)
    (tmp_path / "planted.json").write_text("[1, 2]")
    with pytest.raises(ConfigError, match=r"planted\.json: not a table of keys"):
        Planted.read(tmp_path)


def _classes(hint) -> tuple:
    return typing.get_args(hint) or (hint,)


@pytest.mark.parametrize("command", [c for c, cmd in COMMANDS.items() if cmd.module])
def test_every_study_runs_a_typed_spec_into_a_result_that_it_reports(command):
    """run(spec, workdir, ...) -> a Result; report(that Result) -> str; the spec a dataclass
    (figures and claims share `Study`, the cache of their runs)."""
    mod = importlib.import_module(f"wmrjax.studies.{COMMANDS[command].module}")
    first = next(iter(inspect.signature(mod.run).parameters))
    spec = typing.get_type_hints(mod.run)[first]
    assert dataclasses.is_dataclass(spec) or spec is Study, (command, spec)
    (arg,) = inspect.signature(mod.report).parameters
    results = _classes(typing.get_type_hints(mod.report)[arg])
    assert all(issubclass(r, Result) for r in results), (command, results)
    assert typing.get_type_hints(mod.report)["return"] is str


def test_what_run_printed_is_the_report_of_the_folder_it_wrote(tmp_path, capsys):
    from wmrjax.studies import run

    out = tmp_path / "r"
    assert main(["run", str(CONFIGS / "linear.toml"), "--out", str(out), "--no-figure",
                 "--set", "sim.duration=5"]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    again = run.RunResult.read(out)
    assert run.report(again) + "\n" == printed
    assert again.status == "ok" and again.log["s"].shape == (50, 5)
