"""N-body integrators behind one small interface (:mod:`.base`); AMUSE imported lazily.

May import: ``dcaf_sim.parameters``, ``dcaf_sim.registry``, ``dcaf_sim.timesteps``,
``dcaf_sim.amuse_env``."""

from .base import DEFAULT_INTEGRATOR, INTEGRATORS, Integrator, make_integrator

__all__ = ["INTEGRATORS", "DEFAULT_INTEGRATOR", "Integrator", "make_integrator"]
