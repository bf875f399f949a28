"""A study's result: what its `run(spec, workdir)` returns, `report(result)` prints and its
record file holds.

Each study declares one `Result` subclass.  Its fields are the top-level keys of the record
(`FILE` in `workdir`, JSON: numbers, strings, lists and the records below them, whose keys the
study's docstring names); a field made with `aside` is what the command prints or keeps in
memory but the file does not hold (the folder, the figures it drew).  There is one way to write
a record (`write`: the fields and the provenance, whole or not at all) and one way to read it
back (`read(folder)`), so that `report(Result.read(folder))` prints what the command printed.
A study whose files are its result (a run folder, a sweep's tables, a figure) says how it
reads them in its own `read`; one that writes no record has `FILE = None`.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import ClassVar

from .. import io
from ..config import ConfigError


def aside(default=None):
    """A field the record file does not hold (default `default`)."""
    return dataclasses.field(default=default, metadata={"file": False})


def optional():
    """A field the record holds only where it is not None."""
    return dataclasses.field(default=None, metadata={"optional": True})


@dataclasses.dataclass(frozen=True, kw_only=True)
class Result:
    """The base of every study's result: `workdir`, where it wrote (a folder, or the file of a
    command that writes one file)."""

    FILE: ClassVar[str | None] = None
    PROVENANCE: ClassVar[bool] = True  # False: the record is committed, so without the commit
    workdir: Path = aside()

    @property
    def failed(self) -> bool:
        """True where the command exits with its not-ok status (a run diverged, tuning
        stopped): a result with a `status` field that says so."""
        return getattr(self, "status", "ok") in ("diverged", "stopped")

    def record(self) -> dict:
        """The record the file holds: every field not set `aside`, in field order, an
        `optional` one only where it is set."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.metadata.get("file", True) and not (f.metadata.get("optional") and v is None):
                out[f.name] = v
        return out

    def write(self) -> Path:
        """Write the record and (unless PROVENANCE is False) the provenance to workdir/FILE,
        whole (a temporary, then a rename); the path."""
        path = Path(self.workdir) / self.FILE
        extra = dict(provenance=io.provenance()) if self.PROVENANCE else {}
        io.write_json(path, dict(self.record(), **extra))
        return path

    @classmethod
    def read(cls, folder):
        """The result a command wrote into `folder`, from its record; refused in one line
        (ConfigError) where the folder holds no such record."""
        if cls.FILE is None:
            raise TypeError(f"{cls.__name__} writes no record to read")
        path = Path(folder) / cls.FILE
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise ConfigError(f"{path}: cannot read it ({e.__class__.__name__}: {e})") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: not a table of keys (expected the {cls.FILE} it wrote)")
        names = {f.name for f in dataclasses.fields(cls) if f.metadata.get("file", True)}
        need = {f.name for f in dataclasses.fields(cls)
                if f.name in names and f.default is dataclasses.MISSING}  # fmt: skip
        if need - set(data):
            missing = sorted(need - set(data))[0]
            raise ConfigError(f"{path}: no {missing} (expected the {cls.FILE} a study wrote)")
        return cls(workdir=Path(folder), **{k: v for k, v in data.items() if k in names})  # the
        # provenance, and any key a newer version added, are left out
