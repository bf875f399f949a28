"""The paper's Fig. 16 (sinusoid velocities): a thin entry to `wmrjax figures --only fig16`.

The figure is `wmrjax.studies.figures.FIGURES["fig16"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig16", *sys.argv[1:]]))
