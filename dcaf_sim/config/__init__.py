"""Run configs (docs/config.md): ``run_config``: ``RunConfig``, ``load_config``,
``config_from_extract`` (re-exported here); ``table``: the config tables; ``paths``:
paths relative to a config; ``parameters``: one declared key; ``bootstrap_draws``:
configs from an extraction's bootstrap.

May import: ``dcaf_sim.gas``, ``dcaf_sim.integrators``, ``dcaf_sim.formation`` (their
keys), ``dcaf_sim.registry``, ``dcaf_extract.tables``.
"""

from .run_config import *  # noqa: F403
from .run_config import __all__  # noqa: F401
