"""The paper's Fig. 15 (sinusoid errors): a thin entry to `wmrjax figures --only fig15`.

The figure is `wmrjax.studies.figures.FIGURES["fig15"]`;
extra arguments (--out, --set) are passed on.
"""

import sys

from wmrjax.cli import main

sys.exit(main(["figures", "--only", "fig15", *sys.argv[1:]]))
