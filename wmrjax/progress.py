"""Progress of a long command: one tqdm bar on stderr, advanced on the host between jitted
pieces (a rollout, a vmapped batch of seeds, a sweep chunk, an Adam step), never by a callback
from inside a `lax.scan`, so the compiled programs are the same with or without it.

A stage that is about to run n pieces calls `expect(n)` first, so the total grows as the stages
start, and `step()` after each piece; at the end `done == total`, which the tests check.
`quiet` (the commands' `--quiet`) keeps the counts and draws nothing.
"""

from __future__ import annotations

import sys


class Bar:
    def __init__(self, desc: str = "", quiet: bool = True):
        self.done = 0
        self.total = 0
        self._bar = None
        if not quiet:
            from tqdm import tqdm

            self._bar = tqdm(total=0, desc=desc, unit="step", file=sys.stderr, dynamic_ncols=True)

    def expect(self, n: int) -> None:
        """n more pieces are about to run."""
        self.total += n
        if self._bar is not None:
            self._bar.total = self.total
            self._bar.refresh()

    def step(self, n: int = 1, **postfix) -> None:
        """n pieces have run; `postfix` (e.g. loss=…) is shown beside the bar."""
        self.done += n
        if self._bar is not None:
            if postfix:
                self._bar.set_postfix(postfix, refresh=False)
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
