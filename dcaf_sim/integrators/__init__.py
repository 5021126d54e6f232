"""N-body integrators behind one small interface (:mod:`.base`); AMUSE imported lazily."""

from .base import INTEGRATORS, Integrator, make_integrator

__all__ = ["INTEGRATORS", "Integrator", "make_integrator"]
