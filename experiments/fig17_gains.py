"""The paper's Fig. 17 (gains): a thin entry to `wmrjax figures --only fig17`.

The figure is `wmrjax.studies.figures.FIGURES["fig17"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig17", *sys.argv[1:]]))
