"""The paper's Fig. 11 (linear tuning): a thin entry to `wmrjax figures --only fig11`.

The figure is `wmrjax.studies.figures.FIGURES["fig11"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig11", *sys.argv[1:]]))
