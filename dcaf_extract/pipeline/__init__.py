"""The extraction of a series (docs/method.md sections 1.1-1.9; docs/design.md,
"Extraction").

- ``extraction``: ``run_extraction`` and ``ExtractOptions`` (re-exported here);
- ``passes``: the passes over the snapshots; ``snapshot_tasks``: each pass's work on
  one snapshot; ``center_check``: the centre used at t0 against the gas's own;
  ``cache``: the per-snapshot cache; ``series_fits``: the series-level fits;
  ``series_checks``: what the series shows beyond them (the gas budget, the phases,
  the mass budget, the flags); ``stars_table``: the simulation's stars measured at
  every snapshot; ``table_assembly``: the tables written all or none; ``workers``: the
  process pool; ``memory``: the memory bound, and which snapshots are read in chunks.

May import every stage before it: ``models``, ``snapshot``, ``formats``, ``analysis``,
``cluster``, ``fits``, ``bootstrap``, ``tables``.
"""

from .extraction import *  # noqa: F403
from .extraction import __all__  # noqa: F401
