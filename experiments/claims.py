"""The paper's claims, checked: a thin entry to `wmrjax claims` (extra arguments passed on)."""

import sys

from wmrjax.cli import main

sys.exit(main(["claims", *sys.argv[1:]]))
