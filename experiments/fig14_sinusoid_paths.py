"""The paper's Fig. 14 (sinusoid paths): a thin entry to `wmrjax figures --only fig14`.

The figure is `wmrjax.studies.figures.FIGURES["fig14"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig14", *sys.argv[1:]]))
