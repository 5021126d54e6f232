"""``python -m dcaf_sim.cli``: the command line, as its console script runs it."""

import sys

from .main import main

sys.exit(main())
