"""The paper's Fig. 13 (linear errors): a thin entry to `wmrjax figures --only fig13`.

The figure is `wmrjax.studies.figures.FIGURES["fig13"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig13", *sys.argv[1:]]))
