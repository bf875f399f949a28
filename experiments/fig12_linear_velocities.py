"""The paper's Fig. 12 (linear velocities): a thin entry to `wmrjax figures --only fig12`.

The figure is `wmrjax.studies.figures.FIGURES["fig12"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig12", *sys.argv[1:]]))
