"""The paper's Fig. 18 (trajectory error): a thin entry to `wmrjax figures --only fig18`.

The figure is `wmrjax.studies.figures.FIGURES["fig18"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig18", *sys.argv[1:]]))
