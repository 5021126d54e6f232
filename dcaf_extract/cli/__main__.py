"""``python -m dcaf_extract.cli``: the command line, as its console script runs it."""

import sys

from .main import main

sys.exit(main())
