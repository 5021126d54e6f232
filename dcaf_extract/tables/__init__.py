"""The extraction's tables (docs/method.md section 1.6; docs/user_guide.md section 7).

- ``io``: the ECSV and HDF5 writers and readers, with provenance (re-exported here);
- ``schema``: the unit and meaning of every column; ``atomic_write``: outputs written
  whole or not at all.

May import: ``fits.quality`` (the flag columns), ``constants``.
"""

from .io import *  # noqa: F403
from .io import __all__  # noqa: F401
