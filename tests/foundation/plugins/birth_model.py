"""A birth model D-CAF does not have (test only): every star is born at once, at t_burst.

The stars trace the gas profile at its scale radius at t = 0 and start with isotropic
velocities in equilibrium in the potential of stars and gas (as the virial start), but
enter at ``t_burst`` (Myr, a key of its own); their masses follow ``mass_total``,
``n_stars`` and ``imf`` as for every birth model.
"""

import numpy as np

from dcaf_sim.formation import BirthModel, BirthPlan, draw_masses
from dcaf_sim.parameters import Parameter


class Burst(BirthModel):
    """``[stars] start = "test-burst"``: all the stars at ``t_burst``."""

    name = "test-burst"
    options = (Parameter("t_burst", "Myr", "when every star is born", minimum=0, default=0.0),)

    @classmethod
    def plan(cls, stars, setting, rng):
        m = draw_masses(rng, mass_total=stars.mass_total, n_stars=stars.n_stars, imf=stars.imf)
        a, profile = setting.gas_scale_radius0, setting.profile
        position = profile.sample_positions(m.size, a, rng)
        velocity = profile.equilibrium_velocities(position, m.sum() + setting.gas_mass0, a, rng)
        return BirthPlan(np.arange(m.size), np.full(m.size, stars.t_burst), m, position, velocity)
