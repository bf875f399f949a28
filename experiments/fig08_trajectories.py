"""The paper's Fig. 8 (trajectories): a thin entry to `wmrjax figures --only fig08`.

The figure is `wmrjax.studies.figures.FIGURES["fig08"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig08", *sys.argv[1:]]))
