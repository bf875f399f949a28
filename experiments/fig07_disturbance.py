"""The paper's Fig. 7 (disturbance): a thin entry to `wmrjax figures --only fig07`.

The figure is `wmrjax.studies.figures.FIGURES["fig07"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig07", *sys.argv[1:]]))
