"""The paper's Table 1: a thin entry to `wmrjax table1` (extra arguments are passed on)."""

import sys

from wmrjax.cli import main

sys.exit(main(["table1", *sys.argv[1:]]))
