"""The paper's Fig. 19 (psd): a thin entry to `wmrjax figures --only fig19`.

The figure is `wmrjax.studies.figures.FIGURES["fig19"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig19", *sys.argv[1:]]))
