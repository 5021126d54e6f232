"""Bootstrap intervals of the extraction's parameters (docs/method.md section 1.7).

- ``series``: the series driver and the intervals (re-exported here);
- ``resampling``: the resampling schemes; ``fits``: the batched fits, the point fits'
  own steps on many resamples; ``calibration``: coverage on synthetic series.

May import: ``models``, ``fits``, ``tables.schema``, ``constants`` (``calibration`` also
``synthetic`` and ``pipeline``).
"""

from .series import *  # noqa: F403
from .series import __all__  # noqa: F401
