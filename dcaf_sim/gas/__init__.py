"""The gas background's parts: radial profiles, time laws, their keys and registries.

A background (:class:`dcaf_sim.gas.background.Background`) is a radial profile
(:mod:`.profiles`: density, enclosed mass, potential, acceleration for a mass M
and scale radius a) combined with a time law (:mod:`.laws`, :mod:`.tabulated`:
M(t) and a(t)). Each is named in a registry (:data:`PROFILES`, :data:`LAWS`), and
every key a ``[gas]`` table may hold is declared once in :mod:`.schema`. Pure
numpy; no AMUSE.

May import: ``dcaf_sim.parameters``, ``dcaf_sim.registry``, ``dcaf_sim.timesteps``,
``dcaf_extract.models`` and ``dcaf_extract.tables`` (a gas table).
"""

from .registry import DEFAULT_PROFILE, LAWS, PROFILES
from .schema import GAS_PARAMETERS, Parameter

__all__ = ["PROFILES", "LAWS", "DEFAULT_PROFILE", "GAS_PARAMETERS", "Parameter"]
